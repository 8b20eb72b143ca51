"""``python build_fmu.py`` (``halftruck build-fmu``) builds every FMU the project ships unless
told otherwise: validate's co-simulated cases need Road.fmu and Controller.fmu beside the
truck's, and a lone build must leave nothing for them to miss."""

from pathlib import Path

import pytest

from halftruck.fmu import build


@pytest.fixture
def requested(monkeypatch):
    """The destinations each build asks for (the build itself is the integration tier's)."""
    asked = []

    def fake(outs, shim=True, quiet=False):
        asked.append({c: Path(p) for c, p in outs.items()})
        return {}

    monkeypatch.setattr(build, "build_components", fake)
    return asked


def test_a_lone_build_writes_the_truck_the_road_the_controller_and_the_vehicles(
        tmp_path, requested):
    assert build.main(["--out", str(tmp_path / "HalfTruck.fmu")]) == 0
    names = ("HalfTruck", "Road", "Controller", "Rigid2", "Rigid3", "Artic5")
    assert requested == [{name: tmp_path / f"{name}.fmu" for name in names}]
    assert build.COMPONENTS == names


def test_one_component_is_built_only_when_asked_for(tmp_path, requested):
    assert build.main(["--out", str(tmp_path / "HalfTruck.fmu"), "--component", "HalfTruck"]) == 0
    assert requested == [{"HalfTruck": tmp_path / "HalfTruck.fmu"}]


def test_every_jit_warm_up_run_is_one_the_model_accepts():
    """The warm-up compiles the kernels the FMU ships in its numba cache by running the model
    once per kernel variant; a run the model refuses (an air truck's twin whose lead-in of 20 m
    at 50 km/h starts its window at 1.44 s, after its 0.5-s stop) ended it, and every FMU then
    compiled at first use (~20 s per process). Run here with the JIT off: the same calls in
    plain Python, seconds instead of the compilation."""
    import os
    import subprocess
    import sys

    guard = "if not phys._jit.JIT_ENABLED:\n    raise SystemExit(0)\n"
    assert guard in build.WARM_UP
    src = Path(__file__).resolve().parents[1] / "fmu_src"
    env = {**os.environ, "HALFTRUCK_DISABLE_JIT": "1"}
    result = subprocess.run([sys.executable, "-c", build.WARM_UP.replace(guard, ""), str(src),
                             "halftruck_phys"], env=env, capture_output=True, text=True,
                            timeout=600)
    assert result.returncode == 0, result.stderr
