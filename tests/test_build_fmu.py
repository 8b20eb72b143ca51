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


def test_a_lone_build_writes_the_truck_the_road_and_the_controller(tmp_path, requested):
    assert build.main(["--out", str(tmp_path / "HalfTruck.fmu")]) == 0
    assert requested == [{"HalfTruck": tmp_path / "HalfTruck.fmu", "Road": tmp_path / "Road.fmu",
                          "Controller": tmp_path / "Controller.fmu"}]
    assert set(build.COMPONENTS) == {"HalfTruck", "Road", "Controller"}


def test_one_component_is_built_only_when_asked_for(tmp_path, requested):
    assert build.main(["--out", str(tmp_path / "HalfTruck.fmu"), "--component", "HalfTruck"]) == 0
    assert requested == [{"HalfTruck": tmp_path / "HalfTruck.fmu"}]
