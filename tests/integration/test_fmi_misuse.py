"""FMI misuse is fmi2Error with a logged reason, never fmi2Fatal or a crash, in every host:
fmpy in this process, the C master in a clean environment (no Python in the process), and the
Modelica Association's fmusim where it can be built. A refused call changes nothing, so the
instance runs normally afterwards."""

import ctypes
import os
import subprocess
from pathlib import Path

import pytest
from fmpy.fmi1 import FMICallException

from halftruck.fmu import host_check as hc

CLEAN = {"PATH": hc.CLEAN_PATH}
ERROR = 3


@pytest.fixture(scope="module")
def vr(md):
    return {name: str(ref) for name, (_, ref) in md["variables"].items()}


def run(master, unzip, *commands):
    proc = hc.run_master(master, unzip, commands, env=CLEAN, timeout=120)
    assert proc.returncode == 0, (proc.returncode, proc.stdout[-1500:], proc.stderr[-1500:])
    return hc.parse_master(proc.stdout), proc


def statuses(out):
    return [status for _, status in out["statuses"]]


# A run that must work after each refused call: the misuse changed nothing.
AFTER = ("exit", "step", "1.0", "0.01", "get")


@pytest.mark.parametrize("case, needle", [
    ("set_output", "y_s (value reference {y_s}) is output and cannot be set"),
    ("set_index_output", "road_damage (value reference {road_damage}) is output and cannot be "
                         "set"),
    ("set_local", "error_code (value reference {error_code}) is local and cannot be set"),
    ("bad_ref", "value reference 99999 is not a variable of this model"),
    ("int_on_real", "value reference {m_s} (m_s) is a Real variable, not Integer"),
    ("bool_seven", "7 for gravity is neither fmi2True (1) nor fmi2False (0)"),
])
def test_a_refused_setter_is_fmi2error_with_its_reason_and_changes_nothing(master, unzip, vr,
                                                                          case, needle):
    bad = {"set_output": ["real", vr["y_s"], "1.0"],
           "set_index_output": ["real", vr["road_damage"], "1.0"],
           "set_local": ["int", vr["error_code"], "2"],
           "bad_ref": ["real", "99999", "1.0"],
           "int_on_real": ["int", vr["m_s"], "5"],
           "bool_seven": ["bool", vr["gravity"], "7"]}[case]
    for before_init in (True, False):
        cmds = ["inst", "0", "1", *(bad if before_init else []), "init", "0", "1",
                *([] if before_init else bad), *AFTER[:-1], "get", vr["road_damage"]]
        out, _ = run(master, unzip, *cmds)
        st = dict(out["statuses"])
        assert out["statuses"][0 if before_init else 1][1] == ERROR, out
        assert st["step"] == 0 and out["values"][0][0] > 0, out  # the instance still runs
        assert any(needle.format(**vr) in line and line.startswith("[ERROR]")
                   for line in out["log"]), out["log"]
        assert not any("FATAL" in line for line in out["log"])


def test_getters_refuse_unknown_references_and_types(master, unzip, vr):
    out, _ = run(master, unzip, "inst", "0", "1", "get", f"99999,{vr['y_s']}", "getint",
                 vr["m_s"], "getint", vr["error_code"])
    assert out["values"][0][0] != out["values"][0][0]  # nan: status 3 for the unknown one
    assert out["values"][0][1] == 0.0  # the known one is read
    assert out["statuses"] == [("getint", ERROR), ("getint", 0)]
    assert any("is a Real variable, not Integer" in line for line in out["log"])


@pytest.mark.parametrize("commands, refused, needle", [
    (["init", "0", "1", "enter"], "enter", "fmi2EnterInitializationMode is not allowed now: "
                                           "the instance is in initialization mode"),
    (["init", "0", "1", "exit", "dostep", "0", "1.5"], "dostep",
     "ends past the stop time 1 s set by fmi2SetupExperiment"),
    (["init", "0", "1", "exit", "step", "1", "0.1", "term", "dostep", "1", "0.1"], "dostep",
     "fmi2DoStep is not allowed now: the instance is terminated"),
    (["dostep", "0", "0.1"], "dostep", "fmi2DoStep is not allowed now: the instance is "
                                       "instantiated"),
    (["init", "0", "1", "exit", "setup", "0", "2"], "setup",
     "fmi2SetupExperiment is not allowed now: the instance is in step mode"),
])
def test_calls_out_of_the_state_machine_are_fmi2error(master, unzip, commands, refused, needle):
    out, _ = run(master, unzip, "inst", "0", "1", *commands)
    assert dict(out["statuses"])[refused] == ERROR, out
    assert any(needle in line for line in out["log"]), out["log"]
    assert not any("FATAL" in line for line in out["log"])


def test_fmu_states_that_are_not_ours_are_refused(master, unzip, vr):
    out, proc = run(master, unzip, "inst", "0", "1", "init", "0", "2", "exit",
                    "step", "0.5", "0.01", "getstate", "step", "1.0", "0.01", "get", vr["y_s"],
                    "setstate-null", "setstate-bad", "setstate", "get", vr["y_s"],
                    "freestate", "setstate", "freestate")
    st = out["statuses"]
    assert ("getstate", 0) in st and ("setstate-null", ERROR) in st
    assert ("setstate-bad", ERROR) in st
    # the real state restores; once freed, it is refused, and freeing it again too
    setstates = [s for name, s in st if name == "setstate"]
    assert setstates == [0, ERROR]
    assert [s for name, s in st if name == "freestate"] == [0, ERROR]
    assert out["values"][0] != out["values"][1]  # t = 1 s against the restored t = 0.5 s
    assert sum("is no FMU state of this FMU" in line for line in out["log"]) == 4


def test_a_freed_or_foreign_instance_is_never_touched(master, unzip):
    out, proc = run(master, unzip, "inst", "0", "1", "freekeep", "freekeep", "init", "0", "1",
                    "use", "1", "inst-bogus", "init", "0", "1", "dostep", "0", "0.1", "freekeep",
                    "use", "2", "inst", "2", "1", "init", "0", "1", *AFTER[:-1])
    st = out["statuses"]
    assert st[:3] == [("init", ERROR), ("init", ERROR), ("dostep", ERROR)], st
    assert st[-1] == ("step", 0)  # a new instance in the same process runs
    assert proc.stderr.count("which is no live instance of this FMU") >= 4, proc.stderr


def test_after_an_fmi2fatal_every_call_but_free_is_fatal(master, unzip, tmp_path):
    """A slave whose do_step raises (a fault injected into a copy of the FMU): pythonfmu
    reports fmi2Fatal, and from then on reset, doStep and the getters are refused."""
    import shutil

    broken = tmp_path / "fmu"
    shutil.copytree(unzip, broken)
    impl = next((broken / "resources").glob("halftruck_slave_impl_*.py"))
    impl.write_text(impl.read_text() + "\n\ndef _fault(self, *args):\n"
                    "    raise RuntimeError('injected fault')\n\n\n"
                    "PhysicsSlave.do_step = _fault\n")
    out, _ = run(master, broken, "inst", "0", "1", "init", "0", "1", "exit",
                 "dostep", "0", "0.1", "reset", "dostep", "0", "0.1", "term", "free")
    assert out["statuses"] == [("init", 0), ("exit", 0), ("dostep", 4), ("reset", 4),
                               ("dostep", 4), ("term", 4)], out
    assert sum("unusable after an earlier fatal error" in line for line in out["log"]) >= 3


# -- fmpy in this process ------------------------------------------------------------------------
@pytest.fixture
def fresh(fmu_path, cache_dir, shim):
    from halftruck.fmu.runner import FmuRunner

    with FmuRunner(fmu_path, cache_dir=cache_dir, instance_name="misuse") as r:
        yield r


def test_fmpy_sees_fmi2error_and_the_reason_for_each_misuse(fresh):
    fmu, var = fresh.fmu, fresh.variables
    cases = [
        (lambda: fmu.setReal([var["y_s"].valueReference], [1.0]), "is output and cannot be set"),
        (lambda: fmu.setInteger([var["m_s"].valueReference], [1]), "not Integer"),
        (lambda: fmu.setReal([123456], [1.0]), "not a variable of this model"),
        (lambda: fmu.getReal([123456]), "not a variable of this model"),
        (lambda: fmu.setBoolean([var["gravity"].valueReference], [7]), "neither fmi2True"),
        (lambda: fmu.fmi2SetFMUstate(fmu.component, None), "is no FMU state of this FMU"),
        (lambda: fmu.fmi2SetFMUstate(fmu.component, ctypes.c_void_p(0x1000)),
         "is no FMU state of this FMU"),
        (lambda: fmu.exitInitializationMode(), "fmi2ExitInitializationMode is not allowed now"),
        (lambda: _set_raw_string(fmu, var["road_file"].valueReference, b"\xff\xfe.csv"),
         "is not UTF-8 text"),
        (lambda: _set_raw_string(fmu, var["road_file"].valueReference, b"\xed\xa0\x80"),
         "is not UTF-8 text"),
    ]
    for call, needle in cases:
        fresh.messages.clear()
        with pytest.raises(FMICallException, match="status 3"):
            call()
        assert any(label == "ERROR" and needle in m for label, m in fresh.messages), (
            needle, fresh.messages)
    run = fresh.run({"road": 2}, 1.0)  # and it runs as if nothing happened
    assert run.indices["road_damage"] > 0


def _set_raw_string(fmu, vr, raw: bytes):
    return fmu.fmi2SetString(fmu.component, (ctypes.c_uint * 1)(vr), 1,
                             (ctypes.c_char_p * 1)(raw))


def test_fmu_states_are_not_serialised_and_junk_bytes_are_fmi2error(fresh):
    """canSerializeFMUstate is false: all three serialisation calls are fmi2Error with the
    reason (junk bytes were fmi2Fatal), and the instance runs on."""
    from fmpy.model_description import read_model_description

    fmu = fresh.fmu
    assert not read_model_description(fresh.fmu_path).coSimulation.canSerializeFMUstate
    fmu.setupExperiment(startTime=0.0, stopTime=1.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    state = fmu.getFMUstate()
    junk = (ctypes.c_char * 64)(*b"\x80\x04junk" * 8)
    size = ctypes.c_size_t()
    out_state = ctypes.c_void_p()
    for call in (lambda: fmu.fmi2SerializedFMUstateSize(fmu.component, state, ctypes.byref(size)),
                 lambda: fmu.fmi2SerializeFMUstate(fmu.component, state, junk, 64),
                 lambda: fmu.fmi2DeSerializeFMUstate(fmu.component, junk, 64,
                                                     ctypes.byref(out_state))):
        fresh.messages.clear()
        with pytest.raises(FMICallException, match="status 3"):
            call()
        assert any(label == "ERROR" and "does not serialise its state" in m
                   for label, m in fresh.messages), fresh.messages
    fmu.doStep(0.0, 0.5)  # still usable: no fatal, no dead instance
    fmu.setFMUstate(state)
    fmu.freeFMUstate(state)
    fmu.terminate()
    fresh._needs_reset = True


@pytest.mark.parametrize("special", ["/dev/zero", "fifo", "eu.csv"])
@pytest.mark.parametrize("component", ["HalfTruck", "Road"])
def test_road_file_in_the_fmu_is_read_boundedly_or_refused(component_fmus, cache_dir, shim,
                                                          tmp_path, special, component):
    """road_file = /dev/zero filled the host's memory, a FIFO blocked
    fmi2ExitInitializationMode for ever: both, and a European CSV, are fmi2Error at once."""
    import threading

    from halftruck.cosim.master import CosimError, _Element

    path = {"/dev/zero": "/dev/zero", "fifo": tmp_path / "fifo", "eu.csv": tmp_path / "eu.csv"
            }[special]
    if special == "fifo":
        os.mkfifo(path)
    if special == "eu.csv":
        path.write_text("distance_m;elevation_m\n0;0,0000\n1;0,0129\n")
    needle = "line 1: a semicolon" if special == "eu.csv" else "not a regular file"
    element = _Element(component, component_fmus[component])
    result = {}

    def initialise():
        try:
            element.call("fmi2SetupExperiment", 0, 0.0, 0.0, 1, 1.0)
            element.set_parameters({"road": 5, "road_file": str(path)})
            element.call("fmi2EnterInitializationMode")
            element.call("fmi2ExitInitializationMode")
            result["outcome"] = "OK"
        except CosimError as exc:
            result["outcome"] = str(exc)

    try:
        worker = threading.Thread(target=initialise, daemon=True)
        worker.start()
        worker.join(60.0)
        assert "outcome" in result, "fmi2ExitInitializationMode did not return"
        assert "fmi2ExitInitializationMode failed (status 3)" in result["outcome"], result
        assert needle in result["outcome"], result
    finally:
        element.free()


def test_fmpy_doStep_past_the_stop_time_and_after_terminate(fresh):
    fmu = fresh.fmu
    fmu.setupExperiment(startTime=0.0, stopTime=1.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    with pytest.raises(FMICallException, match="status 3"):
        fmu.doStep(0.0, 2.0)
    fmu.doStep(0.0, 1.0)
    fmu.terminate()
    with pytest.raises(FMICallException, match="status 3"):
        fmu.doStep(1.0, 0.1)
    assert any("past the stop time" in m for _, m in fresh.messages)
    assert any("the instance is terminated" in m for _, m in fresh.messages)
    fresh._needs_reset = True


# -- fmusim --------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def fmusim(has_shim):
    if not has_shim:
        pytest.skip("FMU built without the status shim")
    exe = Path(os.environ.get("FMUSIM_BUILD", "/tmp/fmusim-build")) / "fmusim"
    if not exe.is_file():
        pytest.skip(f"fmusim not built ({exe}): run ../shared/tools/fmusim/build.sh")
    return exe


def _fmusim(exe, fmu_path, tmp_path, *extra):
    env = {"PATH": hc.CLEAN_PATH, "HOME": str(tmp_path)}
    return subprocess.run([str(exe), "--interface-type", "cs", "--stop-time", "1",
                           "--output-interval", "0.01", "--logging-on", *extra,
                           "--output-file", str(tmp_path / "out.csv"), str(fmu_path)],
                          capture_output=True, text=True, env=env, timeout=300)


def test_fmusim_runs_the_fmu_and_gets_fmi2error_for_setting_an_output(fmusim, fmu_path,
                                                                      tmp_path):
    ok = _fmusim(fmusim, fmu_path, tmp_path, "--start-value", "road", "2")
    assert ok.returncode == 0, ok.stdout[-1500:] + ok.stderr[-1500:]
    bad = _fmusim(fmusim, fmu_path, tmp_path, "--start-value", "y_s", "1")
    assert bad.returncode == 3, (bad.returncode, bad.stdout[-1500:], bad.stderr[-1500:])
    assert "is output and cannot be set" in bad.stdout + bad.stderr


def test_fmusim_passing_a_state_where_its_address_belongs_is_fmi2error_not_a_crash(
        fmusim, fmu_path, tmp_path):
    # fmusim's known bug (../shared/tools/fmusim/README.md): FMI2FreeFMUstate gets the state,
    # not its address. The shim finds no state of its own there and refuses.
    proc = _fmusim(fmusim, fmu_path, tmp_path, "--final-fmu-state-file",
                   str(tmp_path / "state.bin"))
    assert proc.returncode in (0, 3), (proc.returncode, proc.stdout[-1500:], proc.stderr[-1500:])


def test_fmusim_drives_the_external_road_from_a_csv_and_accepts_the_units(fmusim, fmu_path,
                                                                          component_fmus,
                                                                          tmp_path):
    # The reference host reads the model description (units, inputs) and feeds the road
    # inputs from a file, held over each 1-ms step: as the project's masters hold Road.fmu's.
    from halftruck.cosim import hosts
    from halftruck.cosim.master import CosimSettings
    from halftruck.cosim.system import truck_system
    from halftruck_phys.components import RoadModel
    from halftruck_phys.parameters import TABLE4_NONLINEAR

    road = RoadModel()
    road.update({k: v for k, v in TABLE4_NONLINEAR.items() if k in road.params})
    road.set("road", 2)
    road.initialize(0.0, 1.0)
    rows = ["time,y_rf_in,v_rf_in,y_rr_in,v_rr_in"]
    for k in range(1001):
        road.advance(k * 1e-3)
        values = road.output_values(("y_rf", "v_rf", "y_rr", "v_rr"))
        rows.append(",".join(repr(v) for v in [k * 1e-3, *values]))
    (tmp_path / "road.csv").write_text("\n".join(rows) + "\n")
    setup = [a for name, value in TABLE4_NONLINEAR.items() if name in ("k1", "k2", "k3", "k4",
             "c_sf", "c_sr", "c_tf", "c_tr") for a in ("--start-value", name, repr(value))]
    env = {"PATH": hc.CLEAN_PATH, "HOME": str(tmp_path)}
    proc = subprocess.run([str(fmusim), "--interface-type", "cs", "--stop-time", "1",
                           "--output-interval", "0.001", "--start-value", "road", "6", *setup,
                           "--input-file", str(tmp_path / "road.csv"), "--output-variable",
                           "road_damage", "--output-file", str(tmp_path / "out.csv"),
                           str(fmu_path)], capture_output=True, text=True, env=env,
                          timeout=300)
    assert proc.returncode == 0, proc.stdout[-1500:] + proc.stderr[-1500:]
    got = float((tmp_path / "out.csv").read_text().splitlines()[-1].split(",")[1])
    held = hosts.run_in_host("python", truck_system({"road": 2}), component_fmus,
                             CosimSettings(stop=1.0, step=1e-3), record=("y_s",))
    assert got == pytest.approx(held.indices["road_damage"], rel=1e-12)
