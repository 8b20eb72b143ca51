"""Hardening (fast tier): every input that shapes a result is in its identity, a checkpoint is
checked before anything rests on it, failures of the set-up stop a run, inputs are bounded.

Each test reproduces a case that gave a silently wrong result or a traceback before."""

import json
import math
import os
import pickle

import pytest

from analytic import AnalyticExecutor
from halftruck.fmu.runner import FmuRunError
from halftruck.optim.ga import GASettings
from halftruck.optim.problem import ProblemError, SuspensionProblem
from halftruck.storage.files import InputReadError, read_input_text, read_json_file
from halftruck.storage.run_folder import CHECKPOINT, RESULT, RunFolderError
from halftruck.studies.optimize import optimize
from halftruck.records.serial import clock_free


def cost(p):
    """Road damage rising with stiffness and damping away from a middle value."""
    rd = 1e13 * (1.0 + p["k1"] / 1e6 + p["k3"] / 1e6 + (p["c_sf"] - 2e4) ** 2 / 1e10
                 + (p["c_sr"] - 3e4) ** 2 / 1e10)
    return {"road_damage": rd, "ride_rms": 1.0, "max_defl_f": 0.01, "max_defl_r": 0.01}, ""


def _profile(path, amplitude):
    lines = [f"{0.05 * i:.2f},{amplitude * math.sin(0.05 * i):.6f}" for i in range(6000)]
    path.write_text("\n".join(lines) + "\n")
    return path


def _same(a, b):
    return clock_free(a.to_dict()) == clock_free(b.to_dict())


# -- 1. the run identity holds the content of every input file ---------------------------------
def test_a_profile_edited_between_interruption_and_resume_is_another_run(tmp_path):
    road = _profile(tmp_path / "road.csv", 0.01)
    settings = GASettings(generations=4, refine=False)
    prob = SuspensionProblem("linear", f"profile:{road}", 0.15, duration=2.0)
    with pytest.raises(KeyboardInterrupt):
        optimize(prob, AnalyticExecutor(cost), settings, out_dir=tmp_path / "run", stop_after=1)
    _profile(road, 0.02)  # same path, other road
    edited = SuspensionProblem("linear", f"profile:{road}", 0.15, duration=2.0)
    assert edited.describe()["road_file_sha256"] != prob.describe()["road_file_sha256"]
    ex = AnalyticExecutor(cost)
    with pytest.raises(RunFolderError, match="different run"):
        optimize(edited, ex, settings, out_dir=tmp_path / "run")
    assert ex.calls == 0


def test_a_record_whose_profile_changed_is_refused_when_read_back(tmp_path):
    road = _profile(tmp_path / "road.csv", 0.01)
    desc = SuspensionProblem("linear", f"profile:{road}", 0.15, duration=2.0).describe()
    desc = json.loads(json.dumps(desc, default=str))  # as a record holds it
    assert SuspensionProblem.from_description(desc).describe()["road_file_sha256"] == \
        desc["road_file_sha256"]
    _profile(road, 0.03)
    with pytest.raises(ProblemError, match="content changed since the run was recorded"):
        SuspensionProblem.from_description(desc)


# -- 2. a checkpoint is data: checked line by line, and the answer is simulated again -----------
def _interrupted(tmp_path, settings, prob):
    with pytest.raises(KeyboardInterrupt):
        optimize(prob, AnalyticExecutor(cost), settings, out_dir=tmp_path, stop_after=2)
    header, *lines = (tmp_path / CHECKPOINT).read_text().splitlines()
    return header, [json.loads(line) for line in lines]


def _write(tmp_path, header, log, raw=None):
    body = [json.dumps(o) for o in log] if raw is None else raw
    (tmp_path / CHECKPOINT).write_text("\n".join([header, *body]) + "\n")


@pytest.mark.parametrize("refine", [False, True])
def test_a_tampered_road_damage_never_becomes_the_answer(tmp_path, refine):
    prob = SuspensionProblem("linear", "sine", 0.15)
    settings = GASettings(generations=5, refine=refine, refine_evaluations=10)
    header, log = _interrupted(tmp_path, settings, prob)
    for o in log:  # every logged design now looks excellent
        o["indices"]["road_damage"] = 1.0
    _write(tmp_path, header, log)
    with pytest.raises(RunFolderError, match="road_damage: logged 1.0, simulated"):
        optimize(prob, AnalyticExecutor(cost), settings, out_dir=tmp_path)
    assert not (tmp_path / RESULT).exists()


@pytest.mark.parametrize("value, needle", [
    ("NaN", "is not a finite number >= 0"), ("-Infinity", "is not a finite number >= 0"),
    ("-5.0", "is not a finite number >= 0"), ("true", "is not a finite number >= 0"),
])
def test_a_logged_index_out_of_range_refuses_the_folder(tmp_path, value, needle):
    prob = SuspensionProblem("linear", "sine", 0.15)
    settings = GASettings(generations=5, refine=False)
    header, log = _interrupted(tmp_path, settings, prob)
    raw = [json.dumps(o) for o in log]
    raw[3] = raw[3].replace(f'"road_damage": {json.dumps(log[3]["indices"]["road_damage"])}',
                            f'"road_damage": {value}')
    assert raw[3] != json.dumps(log[3])
    _write(tmp_path, header, log, raw)
    ex = AnalyticExecutor(cost)
    with pytest.raises(RunFolderError, match=f"line 5: index 'road_damage' = .* {needle}"):
        optimize(prob, ex, settings, out_dir=tmp_path)
    assert ex.calls == 0


@pytest.mark.parametrize("change, needle", [
    (lambda log: log.__setitem__(1, {}), "line 3 is not an evaluation"),
    (lambda log: log.append(dict(log[0])), "logged twice"),
    (lambda log: log[0]["x"].__setitem__(0, 1e12), "outside its bounds"),
    (lambda log: log[0].update(indices={}), "not a table of a successful run"),
    (lambda log: log[0].update(indices=None, error=""), "without its reason"),
    (lambda log: log[2]["indices"].pop("ride_rms"), "index names differ"),
])
def test_a_malformed_log_line_refuses_the_folder_with_one_line(tmp_path, change, needle):
    prob = SuspensionProblem("linear", "sine", 0.15)
    settings = GASettings(generations=5, refine=False)
    header, log = _interrupted(tmp_path, settings, prob)
    change(log)
    _write(tmp_path, header, log)
    with pytest.raises(RunFolderError, match=needle):
        optimize(prob, AnalyticExecutor(cost), settings, out_dir=tmp_path)


def test_an_untouched_resume_still_equals_the_uninterrupted_run(tmp_path):
    prob = SuspensionProblem("nonlinear", "sine", 0.15)
    settings = GASettings(generations=8, seed=4, refine_evaluations=20)
    whole = optimize(prob, AnalyticExecutor(cost), settings, out_dir=tmp_path / "a")
    _interrupted(tmp_path / "b", settings, prob)
    ex = AnalyticExecutor(cost)
    assert _same(optimize(prob, ex, settings, out_dir=tmp_path / "b"), whole)


# -- 3. a failure of the set-up stops the run; the checkpoint stays resumable -------------------
def test_a_run_whose_simulations_fail_for_the_set_up_stops_and_resumes(tmp_path):
    prob = SuspensionProblem("linear", "sine", 0.15)
    settings = GASettings(generations=6, refine=False)
    whole = optimize(prob, AnalyticExecutor(cost), settings)

    def broken(ex):
        if ex.batches == 3:  # as a worker that cannot read a file, or an FMU that cannot start
            raise FmuRunError("fmi2ExitInitializationMode failed. Reason: road_file cannot be "
                              "read")

    with pytest.raises(FmuRunError, match="road_file cannot be read"):
        optimize(prob, AnalyticExecutor(cost, on_call=broken), settings, out_dir=tmp_path)
    assert (tmp_path / CHECKPOINT).exists() and not (tmp_path / RESULT).exists()
    assert _same(optimize(prob, AnalyticExecutor(cost), settings, out_dir=tmp_path), whole)


class _Runner:
    def __init__(self, diverged):
        self.diverged = diverged

    def run(self, *args, **kwargs):
        raise FmuRunError("fmi2DoStep failed. Reason: ...", diverged=self.diverged)


def test_only_a_diverged_run_is_an_outcome_of_the_design():
    from halftruck.execution.executors import run_one, trace_one

    indices, error = run_one(_Runner(True), {}, 1.0)
    assert indices is None and "fmi2DoStep failed" in error
    assert trace_one(_Runner(True), {}, 1.0, 0.1, ())[0] is None
    for fn, args in ((run_one, ()), (trace_one, (0.1, ()))):
        with pytest.raises(FmuRunError):
            fn(_Runner(False), {}, 1.0, *args)
    back = pickle.loads(pickle.dumps(FmuRunError("x", diverged=True)))  # from a worker
    assert back.diverged and str(back) == "x"


# -- bounded, regular inputs ---------------------------------------------------------------------
def test_input_files_are_regular_bounded_and_free_of_recursion_bombs(tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    with pytest.raises(InputReadError, match="not a regular file"):
        read_input_text(fifo, "--params")  # returns at once instead of waiting for a writer
    with pytest.raises(InputReadError, match="not a regular file"):
        read_input_text("/dev/zero", "--params")
    big = tmp_path / "big.toml"
    big.write_bytes(b"#" * 2048)
    with pytest.raises(InputReadError, match="2048 bytes; at most 1024 are read"):
        read_input_text(big, "--params", max_bytes=1024)
    bomb = tmp_path / "bomb.json"
    bomb.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(InputReadError, match="nested too deeply"):
        read_json_file(bomb, "--result")
    bom = tmp_path / "bom.toml"
    bom.write_bytes("\ufeffm_s = 9000.0\n".encode())
    assert read_input_text(bom, "--params") == "m_s = 9000.0\n"


def test_a_parameter_file_is_typed_and_may_start_with_a_bom(tmp_path):
    from halftruck.model.param_files import InputFileError, read_params

    path = tmp_path / "p.toml"
    path.write_text('gravity = "true"\n')
    with pytest.raises(InputFileError, match="gravity = 'true' is text; write it as a TOML "
                                             "boolean"):
        read_params(path)
    path.write_bytes("\ufeffgravity = true\nm_s = 9000.0\n".encode())
    assert read_params(path) == {"gravity": True, "m_s": 9000.0}
    path.write_text("a = " + "[" * 50_000 + "]" * 50_000 + "\n")
    with pytest.raises(InputFileError, match="nested too deeply|cannot read"):
        read_params(path)


# -- 4. a folder records its command and honours the lock -------------------------------------
def test_one_commands_folder_is_not_anothers(tmp_path):
    from halftruck.storage.files import FolderLock, OutputError
    from halftruck.storage.output_folder import OWNER_FILE, OutputFolder

    with OutputFolder(tmp_path / "front", "pareto") as front:
        (front / "report.md").write_text("the front's report")
    with pytest.raises(OutputError, match="holds the results of `halftruck pareto`"):
        OutputFolder(front, "sensitivity").check()
    assert (front / "report.md").read_text() == "the front's report"
    with OutputFolder(tmp_path / "speeds", "speeds") as out:
        assert json.loads((out / OWNER_FILE).read_text())["command"] == "speeds"
    with pytest.raises(OutputError, match="holds the results of `halftruck speeds`"):
        OutputFolder(tmp_path / "speeds", "sweep").check()
    OutputFolder(tmp_path / "speeds", "speeds").check()  # its own command may write again
    with FolderLock(tmp_path / "speeds"):  # a run at work there
        with pytest.raises(OutputError, match="in use by another run"):
            OutputFolder(tmp_path / "speeds", "speeds").check()
    with pytest.raises(OutputError, match="an empty path"):
        OutputFolder("", "simulate")


def test_optimize_refuses_a_sweep_folder_and_a_sweep_an_optimize_folder(tmp_path):
    from halftruck.storage.files import OutputError
    from halftruck.studies.sweep import run_sweep, sweep_problems

    prob = SuspensionProblem("linear", "sine", 0.2)
    settings = GASettings(generations=2, refine=False)
    optimize(prob, AnalyticExecutor(cost), settings, out_dir=tmp_path / "opt")
    problems = sweep_problems(["linear"], ["sine"], [0.2])
    with pytest.raises(OutputError, match="holds the results of `halftruck optimize`"):
        run_sweep(tmp_path / "opt", AnalyticExecutor(cost), problems, settings,
                  log=lambda m: None)
    run_sweep(tmp_path / "sweep", AnalyticExecutor(cost), problems, settings, log=lambda m: None)
    with pytest.raises(OutputError, match="holds the results of `halftruck sweep`"):
        optimize(prob, AnalyticExecutor(cost), settings, out_dir=tmp_path / "sweep")


# -- 5. no symbolic link inside a run folder is followed --------------------------------------
@pytest.mark.parametrize("link", ["points", "points/paper_linear_sine_s0.2000"])
def test_a_link_planted_inside_a_sweep_folder_is_refused(tmp_path, link):
    from halftruck.storage.files import OutputError
    from halftruck.studies.sweep import run_sweep, sweep_problems

    from halftruck.storage.output_folder import OutputFolder

    out, elsewhere = tmp_path / "sweep", tmp_path / "elsewhere"
    elsewhere.mkdir()
    with OutputFolder(out, "sweep"):  # the sweep's own folder, then a link planted in it
        pass
    (out / link).parent.mkdir(parents=True, exist_ok=True)
    os.symlink(elsewhere, out / link)
    problems = sweep_problems(["linear"], ["sine"], [0.2], base_params={"gravity": False})
    with pytest.raises(OutputError, match="is a symbolic link"):
        run_sweep(out, AnalyticExecutor(cost), problems, GASettings(generations=2),
                  log=lambda m: None)
    assert list(elsewhere.iterdir()) == []


# -- 6. disk full: one line, and the record written last -----------------------------------------
def test_a_full_disk_is_one_line_and_a_finished_run_is_always_whole(tmp_path, monkeypatch):
    import errno

    from halftruck.storage import files
    from halftruck.storage.files import OutputError

    prob = SuspensionProblem("linear", "sine", 0.15)
    settings = GASettings(generations=3, refine=False)
    real = files.atomic_write

    def full_for_png(path, data):
        if str(path).endswith(".png"):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        return real(path, data)

    def fake_save_figure(fig, path, dpi=110):
        full_for_png(path, b"")

    monkeypatch.setattr("halftruck.storage.run_folder.save_figure", fake_save_figure)
    with pytest.raises(OSError, match="No space left on device"):
        optimize(prob, AnalyticExecutor(cost), settings, out_dir=tmp_path)
    assert not (tmp_path / RESULT).exists()  # the record never promises a missing figure
    assert (tmp_path / CHECKPOINT).exists()
    monkeypatch.undo()
    monkeypatch.setattr(os, "fsync", lambda fd: (_ for _ in ()).throw(
        OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))))
    with pytest.raises(OutputError, match=r"result.json: cannot be written \(No space left on "
                                          r"device\); nothing there was replaced"):
        files.write_json(tmp_path / RESULT, {"a": 1})
    assert not (tmp_path / RESULT).exists() and not list(tmp_path.glob(".result.json.*"))
    monkeypatch.undo()
    again = optimize(prob, AnalyticExecutor(cost), settings, out_dir=tmp_path)
    assert (tmp_path / RESULT).exists() and (tmp_path / "convergence.png").exists()
    assert again.design is not None


# -- 9. the FMU's memory for one step is bounded ------------------------------------------------
@pytest.mark.parametrize("road", [{"road": 1}, {"road": 4, "iso_class": 4, "road_seed": 3},
                                  {"road": 2}])
def test_a_long_step_in_pieces_gives_the_same_numbers(monkeypatch, road):
    from halftruck_phys import model

    def run():
        m = model.HalfTruckModel()
        m.update(road)
        m.initialize(0.0, 10.0)
        m.advance(10.0)
        return m.indices(), list(m.state)

    whole = run()
    monkeypatch.setattr(model, "MAX_PLAN_STEPS", 777)  # 10 000 steps in 13 pieces
    model.clear_plan_cache()
    assert run() == whole


def test_one_long_step_holds_a_bounded_plan():
    import tracemalloc

    from halftruck_phys import model

    def peak(pieces):
        m = model.HalfTruckModel()
        m.initialize(0.0, None)
        m.advance(1.0)  # compile and warm up outside the measurement
        tracemalloc.start()
        m.advance(1.0 + pieces * model.MAX_PLAN_STEPS * 1e-3)
        out = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        return out

    one, sixteen, thirty_two = peak(1), peak(16), peak(32)
    # One step call holds one piece's plan plus what the plan cache keeps (at most
    # PLAN_CACHE_FLOATS), not a plan of the whole step: twice the step, the same memory.
    cache = 8 * model.PLAN_CACHE_FLOATS
    assert thirty_two < cache + 2 * one and thirty_two < 1.1 * sixteen, (one, sixteen,
                                                                         thirty_two)


# -- lines that said too much or too little -----------------------------------------------------
def test_a_road_file_error_names_the_line_not_its_content(tmp_path):
    from halftruck_phys.profile_file import load_profile

    secret = tmp_path / "id_rsa"
    secret.write_text("0,0\nSECRET-KEY-MATERIAL,zz\n")
    with pytest.raises(ValueError) as info:
        load_profile(str(secret))
    assert "line 2: a field is not a decimal number" in str(info.value)
    assert "SECRET" not in str(info.value)


def test_speeds_that_reports_would_show_alike_are_refused():
    from halftruck.model.road_spec import RoadSpecError, parse_speeds

    assert parse_speeds("50,50.001") == [50.0, 50.001]
    with pytest.raises(RoadSpecError, match="two are 50 km/h"):
        parse_speeds("50,50.0000001")


def test_a_record_is_checked_only_with_the_fmu_it_was_made_with(tmp_path):
    from halftruck.storage.run_folder import check_model

    check_model("a" * 64, "a" * 64, tmp_path / "sweep.json")
    with pytest.raises(RunFolderError, match="was made with the FMU of SHA-256 bbbbbbbb"):
        check_model("b" * 64, "a" * 64, tmp_path / "sweep.json")


def test_an_infeasible_limit_is_said_in_a_few_digits():
    prob = SuspensionProblem("nonlinear", "sine", 0.1, bounds={"k1": (0.0, 1e-300),
                                                                "k2": (0.0, 1e-300)})
    why = prob.static_infeasibility()
    assert why is not None and len(why) < 200, why
