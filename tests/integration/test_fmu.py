"""The built FMU through real importers: fmpy and libcosim (Open Simulation Platform)."""

import math
import sys
import zipfile

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from halftruck.fmu.runner import INDEX_NAMES, FmuRunError, FmuRunner
from halftruck_phys import OUTPUTS
from halftruck_phys.parameters import PARAMETERS, TABLE4_NONLINEAR

NAMES = ("m_s I_s m_uf m_ur a1 a2 k_tf k_tr c_tf c_tr k1 k2 k3 k4 c_sf c_sr rho gravity road y_r "
         "omega V bump_height bump_length road_sigma road_alpha road_seed").split()


def test_fmpy_validation_reports_no_problem(fmu_path):
    assert validate_fmu(str(fmu_path)) == []


def test_model_description_declares_the_interface(fmu_path, has_shim):
    md = read_model_description(str(fmu_path))
    by_name = {v.name: v for v in md.modelVariables}
    for name in NAMES:
        assert by_name[name].causality == "parameter", name
    for spec in PARAMETERS:
        if spec.unit:
            assert f"[{spec.unit}]" in by_name[spec.name].description
    for name in OUTPUTS:
        assert by_name[name].causality == "output"
    assert md.defaultExperiment.stopTime == "10.0"
    assert md.coSimulation.canGetAndSetFMUstate
    with zipfile.ZipFile(fmu_path) as z:
        names = z.namelist()
    hashed = [n for n in names if n.startswith("resources/halftruck_phys_")]
    assert hashed and "resources/halftruck_phys/__init__.py" not in names
    if sys.platform.startswith("linux") and has_shim:
        assert "binaries/linux64/pythonfmu-export.so" in names  # the shim's inner library


def test_shipped_physics_not_the_hosts(runner):
    runner.run({"road": 2}, 0.1)
    shipped = [m for name, m in sys.modules.items()
               if name.startswith("halftruck_phys_") and name.count(".") == 0]
    assert shipped, "the FMU's physics package was not imported under its hashed name"
    assert all(str(runner.unzip_dir) in m.__file__ for m in shipped)


@pytest.mark.parametrize("road,duration", [(1, 10.0), (2, 5.0), (3, 10.0)])
def test_indices_independent_of_communication_step(runner, road, duration):
    params = {**TABLE4_NONLINEAR, "road": road}
    fine = runner.run(params, duration, output_interval=1e-3)
    coarse = runner.run(params, duration)
    for name in INDEX_NAMES:
        assert coarse.indices[name] == pytest.approx(fine.indices[name], rel=1e-9), name
    for name in OUTPUTS:
        assert coarse.series[name][-1] == pytest.approx(fine.series[name][-1], rel=1e-9,
                                                        abs=1e-14), name


def test_reset_then_new_parameters_equals_a_fresh_instance(runner, fmu_path, cache_dir):
    a = {**TABLE4_NONLINEAR, "road": 3, "road_seed": 5}
    b = {"road": 2, "k1": 2.0e5, "k2": 0.0, "c_sf": 9000.0, "gravity": True}
    runner.run(a, 3.0)
    after_reset = runner.run(b, 3.0, output_interval=0.01)
    with FmuRunner(fmu_path, instance_name="fresh", cache_dir=cache_dir) as fresh:
        first = fresh.run(b, 3.0, output_interval=0.01)
    assert after_reset.indices == first.indices
    for name in OUTPUTS:
        assert np.array_equal(after_reset.series[name], first.series[name]), name


def _rss_bytes():
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * 4096


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_two_thousand_reset_cycles_do_not_grow_memory(runner):
    params = {"road": 2, "bump_start": 0.0}
    for _ in range(200):  # warm-up: allocator pools, numba, fmpy caches
        runner.run(params, 0.5)
    before = _rss_bytes()
    for i in range(1800):
        params["k1"] = 6.0e4 + i
        runner.run(params, 0.5)
    grown = _rss_bytes() - before
    assert grown < 8 * 2**20, f"RSS grew {grown / 2**20:.1f} MiB over 1800 reset cycles"


def _init(fmu, variables, params, stop):
    fmu.reset()
    fmu.setupExperiment(startTime=0.0, stopTime=stop)
    fmu.enterInitializationMode()
    for name, value in params.items():
        var = variables[name]
        setter = {"Real": fmu.setReal, "Integer": fmu.setInteger}[var.type]
        setter([var.valueReference], [value])
    fmu.exitInitializationMode()


def _step(fmu, t0, t1, n):
    times = np.linspace(t0, t1, n + 1)
    for a, b in zip(times[:-1], times[1:]):
        fmu.doStep(a, b - a)


def test_fmu_state_restores_the_integrator_exactly(runner):
    fmu, var = runner.fmu, runner.variables
    refs = [var[n].valueReference for n in OUTPUTS]
    params = {**TABLE4_NONLINEAR, "road": 3, "road_seed": 9}
    _init(fmu, var, params, 6.0)
    _step(fmu, 0.0, 2.0, 20)
    state = fmu.getFMUstate()
    _step(fmu, 2.0, 6.0, 40)
    first = fmu.getReal(refs)
    fmu.setFMUstate(state)
    assert fmu.getReal([var["y_s"].valueReference]) != [first[0]]
    _step(fmu, 2.0, 6.0, 40)
    assert fmu.getReal(refs) == first
    # also into an instance that has been reset and run with other parameters
    _init(fmu, var, {"road": 1, "k1": 1e5}, 1.0)
    _step(fmu, 0.0, 1.0, 5)
    fmu.setFMUstate(state)
    _step(fmu, 2.0, 6.0, 40)
    assert fmu.getReal(refs) == first
    fmu.freeFMUstate(state)
    runner._needs_reset = True


@pytest.mark.parametrize("name,value", [("m_s", 0.0), ("I_s", -20439.0), ("m_uf", math.nan),
                                        ("k_tf", 0.0), ("k1", -1.0), ("V", math.inf),
                                        ("road", 7), ("bump_length", 0.0), ("road_alpha", 0.0),
                                        ("V", 1e-300), ("V", 1e300), ("solver_step", 1e-300),
                                        ("road_dx", 1e-9), ("rho", 1e300)])
def test_bad_parameter_is_fmi2error_with_logged_reason(shim, runner, name, value):
    with pytest.raises(FmuRunError) as info:
        runner.run({name: value}, 1.0)
    text = str(info.value)
    assert "status 3 (error)" in text and name in text and "allowed range" in text
    # the host lives on and the instance is usable after reset
    assert runner.run({"road": 2}, 1.0).indices["road_damage"] > 0


def _initialized(runner, stop_time=1.0):
    """The runner's instance reset, set up and initialised with the defaults."""
    fmu = runner.fmu
    fmu.reset()
    runner._needs_reset = True
    runner.messages.clear()
    fmu.setupExperiment(startTime=0.0, stopTime=stop_time)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    return fmu


def test_a_fixed_parameter_set_during_the_run_is_fmi2error(shim, runner):
    from fmpy.fmi1 import FMICallException

    fmu = _initialized(runner)
    k1 = runner.variables["k1"].valueReference
    used = fmu.getReal([k1])[0]
    with pytest.raises(FMICallException, match="status 3"):
        fmu.setReal([k1], [2 * used])
    assert any("k1 is a fixed parameter" in m for _, m in runner.messages)
    assert fmu.getReal([k1])[0] == used  # what is reported is what the run uses


@pytest.mark.parametrize("step", [math.nan, math.inf, -1e-3])
def test_a_non_finite_or_negative_step_is_named_as_such(shim, runner, step):
    from fmpy.fmi1 import FMICallException

    fmu = _initialized(runner)
    with pytest.raises(FMICallException, match="status 3"):
        fmu.doStep(0.0, step)
    text = " ".join(m for _, m in runner.messages)
    assert "communicationStepSize" in text and "model is at" not in text


def test_missing_static_equilibrium_is_fmi2error(shim, runner):
    with pytest.raises(FmuRunError, match=r"fmi2ExitInitializationMode failed with status 3.*k1 "
                                          r"and k2 are both 0"):
        runner.run({"gravity": True, "k1": 0.0, "k2": 0.0}, 1.0)


def test_non_finite_state_is_fmi2error_not_garbage(shim, runner):
    with pytest.raises(FmuRunError, match=r"fmi2DoStep failed with status 3.*non-finite state"):
        runner.run({"k2": 1e18, "y_r": 0.5}, 1.0)
    assert runner.run({"road": 1}, 1.0).indices["road_damage"] > 0


def test_libcosim_runs_it_with_identical_outputs(fmu_path, runner):
    libcosim = pytest.importorskip("libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    assert libcosim
    log_output_level(CosimLogLevel.ERROR)
    params = {**TABLE4_NONLINEAR, "road": 2, "bump_height": 0.06}
    md = read_model_description(str(fmu_path))
    var = {v.name: v for v in md.modelVariables}
    ex = CosimExecution.from_step_size(step_size=int(1e6))  # 1 ms in ns
    idx = ex.add_local_slave(CosimLocalSlave(fmu_path=str(fmu_path), instance_name="truck"))
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    for name, value in params.items():
        if var[name].type == "Real":
            ex.real_initial_value(idx, var[name].valueReference, float(value))
        else:
            ex.integer_initial_value(idx, var[name].valueReference, int(value))
    assert ex.simulate_until(target_time=int(3e9))
    names = list(OUTPUTS)
    got = obs.last_real_values(idx, [var[n].valueReference for n in names])
    ref = runner.run(params, 3.0, output_interval=1e-3)
    for name, value in zip(names, got):
        assert value == pytest.approx(ref.series[name][-1], rel=1e-12, abs=1e-15), name


def test_rebuild_if_changed_keeps_an_fmu_of_the_same_sources(fmu_path, has_shim, tmp_path):
    import hashlib

    from halftruck.fmu import build as build_fmu

    before = hashlib.sha256(fmu_path.read_bytes()).hexdigest()
    assert build_fmu.up_to_date(fmu_path, shim=has_shim)
    assert not build_fmu.up_to_date(fmu_path, shim=not has_shim)  # asked otherwise: rebuild
    assert build_fmu.main(["--out", str(fmu_path), "--if-changed"]
                          + ([] if has_shim else ["--no-shim"])) == 0
    assert hashlib.sha256(fmu_path.read_bytes()).hexdigest() == before
    other = tmp_path / "other.fmu"  # another source tree's package name
    with zipfile.ZipFile(other, "w") as z:
        z.writestr("resources/halftruck_phys_000000000000/__init__.py", "")
    assert not build_fmu.up_to_date(other, shim=False)
    (tmp_path / "junk.fmu").write_bytes(b"not a zip")
    assert not build_fmu.up_to_date(tmp_path / "junk.fmu", shim=False)
    assert not build_fmu.up_to_date(tmp_path / "missing.fmu", shim=False)


def test_build_fmu_into_a_folder_and_over_its_own_fmus_only(component_fmus, tmp_path):
    """An existing folder gets HalfTruck.fmu (with Road.fmu, Controller.fmu and the vehicles')
    inside it (it failed, leaving a .part file), and the FMUs this tool built are recognised as
    its own, so a rebuild may replace them."""
    from halftruck.fmu import build as build_fmu

    for component, path in component_fmus.items():
        assert build_fmu.is_own_fmu(path, component), component
        other = next(c for c in component_fmus if c != component)
        assert not build_fmu.is_own_fmu(path, other)
    folder = tmp_path / "bdir"
    folder.mkdir()
    assert build_fmu.main(["--out", str(folder)]) == 0  # every FMU the project ships
    assert sorted(p.name for p in folder.iterdir()) == sorted(
        f"{c}.fmu" for c in build_fmu.COMPONENTS)
    assert len(build_fmu.COMPONENTS) == 6  # the truck, its road and controller, 3 vehicles
    for component in component_fmus:
        assert build_fmu.is_own_fmu(folder / f"{component}.fmu", component)
    (tmp_path / "mine.fmu").write_text("not yours")
    assert build_fmu.main(["--out", str(tmp_path / "mine.fmu")]) == 2
    assert (tmp_path / "mine.fmu").read_text() == "not yours"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bdir", "mine.fmu"]


def test_the_fmus_numba_cache_serves_every_kernel_variant_without_compiling(fmu_path,
                                                                            tmp_path):
    """The warm-up's two processes (steel, air) leave a complete cache in the FMU: a fresh
    process that runs every variant the warm-up runs loads each kernel and compiles none
    (numba's cache-miss counters all zero). A lost index entry would show as a miss."""
    import subprocess

    from halftruck.fmu import build as build_fmu

    with zipfile.ZipFile(fmu_path) as z:
        z.extractall(tmp_path)
    resources = tmp_path / "resources"
    package = next(p.name for p in resources.iterdir() if p.name.startswith("halftruck_phys_"))
    script = build_fmu.WARM_UP + """
from numba.core.registry import CPUDispatcher
misses = hits = 0
for name, module in list(sys.modules.items()):
    if not name.startswith(sys.argv[2]):
        continue
    for value in vars(module).values():
        if isinstance(value, CPUDispatcher):
            misses += sum(value.stats.cache_misses.values())
            hits += sum(value.stats.cache_hits.values())
print(hits, misses)
"""
    out = subprocess.run([sys.executable, "-c", script, str(resources), package, "all"],
                         capture_output=True, text=True, check=True, timeout=300).stdout
    hits, misses = map(int, out.split()[-2:])
    assert hits > 10 and misses == 0, (hits, misses)
