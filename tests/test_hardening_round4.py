"""Hardening, fourth round (the driver's input probe), the fast tier: parameters that contradict
the optimised suspension, result files on another truck or with parameters out of range, bounds
and lags refused only after a long run, intervals of non-negative figures below zero, and the
small wording and lock faults. Each case failed on dc44070 (a design of the wrong spring, a
design judged on the wrong truck, a traceback, an exit 1 after the run, a negative bound)."""

from __future__ import annotations

import json
import math

import pytest

from cli_checks import one_line

from halftruck_phys.parameters import PARAM_BY_NAME, SPRING_AIR, defaults


# -- 1. a fixed parameter that contradicts the optimised suspension ----------------------------
@pytest.mark.parametrize("suspension, entry, needle", [
    # an air-sprung front axle in a "linear" result, and a steel spring's k1 reported for it
    ("linear", "spring_f = 1", "spring_f = 1 (air) contradicts the linear suspension"),
    ("nonlinear", "spring_r = 1", "spring_r = 1 (air) contradicts the nonlinear suspension"),
    # silently overridden to air
    ("air", "spring_f = 0", "spring_f = 0 (steel) contradicts the air suspension"),
    # a design variable given as fixed: accepted, then overwritten by the GA
    ("air", "air_area_f = 0.1", "an optimisation sets air_area_f itself; use --bounds"),
    ("air", "air_pipe_diameter_r = 0.004", "sets air_pipe_diameter_r itself"),
    # read only by the spring that is not fitted
    ("linear", "air_area_f = 0.1", "air_area_f = 0.1 is read only by an air spring"),
    ("air", "k1 = 2e5", "k1 = 200000 is read only by a steel spring"),
    ("linear", "k2 = 1e6", "the linear suspension has none (k2 = k4 = 0)"),
])
@pytest.mark.parametrize("command", ["optimize", "pareto"])
def test_a_fixed_parameter_that_contradicts_the_suspension_is_refused(
        tmp_path, capsys, command, suspension, entry, needle):
    params = tmp_path / "p.toml"
    params.write_text(entry + "\n")
    argv = [command, "--suspension", suspension, "--road", "iso:C", "--params", str(params),
            "--out", str(tmp_path / "o")]
    if suspension != "air":
        argv += ["--s", "0.15"]
    one_line(capsys, argv, needle)
    assert not (tmp_path / "o").exists()


def test_a_fixed_parameter_that_agrees_with_the_suspension_is_kept():
    from halftruck.cli.inputs import refuse_suspension_conflicts

    refuse_suspension_conflicts({"spring_f": 0, "spring_r": "steel", "k_tf": 1e6}, ["linear"],
                                "an optimisation")
    refuse_suspension_conflicts({"spring_f": 1, "air_n": 1.0, "air_pipe_length_f": 2.0},
                                ["air"], "an optimisation")


@pytest.mark.parametrize("argv, needle", [
    (["sweep", "--suspension", "linear,nonlinear"], "air_area_f = 0.1 is read only by an air"),
    (["semiactive"], "air_area_f = 0.1 is read only by an air spring"),
    (["compare-suspensions"], "--params/--set air_area_f: the comparison sets air_area_f "
                              "itself; use --design air=RESULT"),
])
def test_every_study_of_a_suspension_refuses_what_contradicts_it(tmp_path, capsys, argv,
                                                                  needle):
    params = tmp_path / "p.toml"
    params.write_text("air_area_f = 0.1\n")
    one_line(capsys, argv + ["--params", str(params), "--out", str(tmp_path / "o")], needle)


# -- 2, 3. a result file: its truck and its parameters -----------------------------------------
AIR_DESIGN = {"air_area_f": 0.08, "air_volume_f": 0.05, "air_reservoir_f": 0.02,
              "air_pipe_diameter_f": 0.004, "air_area_r": 0.12, "air_volume_r": 0.06,
              "air_reservoir_r": 0.03, "air_pipe_diameter_r": 0.005,
              "c_sf": 20e3, "c_sr": 25e3}


def _result_file(path, design=None, truck=None, kind="air"):
    """A feasible ``optimize`` result record of ``kind`` with ``design`` (its design variables)
    optimised on ``truck`` (fixed parameters over the defaults)."""
    from halftruck.records.design import Design
    from halftruck.records.results import OptimizationResult

    design = dict(AIR_DESIGN if design is None else design)
    base = {**defaults(), "gravity": True, "road": 4, "V": 80 / 3.6, **(truck or {})}
    if kind == "air":
        base.update({"spring_f": SPRING_AIR, "spring_r": SPRING_AIR})
    record = OptimizationResult(
        suspension=kind, road="iso:C", s=None, message="feasible optimum",
        design=Design(x=list(design.values()), params=design, road_damage=1e15),
        problem={"suspension": kind, "base_params": base})
    path.write_text(json.dumps(record.to_dict()))
    return path


def test_a_design_on_another_truck_is_refused_naming_both_values(tmp_path, capsys):
    # optimised on tyres of 1e6 N/m, judged without a word on the 101 kN/m truck before
    path = _result_file(tmp_path / "air.json", truck={"k_tf": 1e6, "k_tr": 1e6})
    err = one_line(capsys, ["compare-suspensions", "--design", f"air={path}", "--out",
                            str(tmp_path / "o")], "optimised with k_tf = 1e+06")
    assert f"the comparison's truck has k_tf = {PARAM_BY_NAME['k_tf'].default:g}" in err
    assert "--set k_tf=1e+06" in err
    assert not (tmp_path / "o").exists()


def test_a_design_on_the_comparisons_truck_is_taken(tmp_path):
    from halftruck.studies.compare import design_from_result

    path = _result_file(tmp_path / "air.json", truck={"k_tf": 1e6, "k_tr": 1e6})
    choice = design_from_result("air", path, {"k_tf": 1e6, "k_tr": 1e6, "gravity": True})
    assert choice.params["air_area_f"] == AIR_DESIGN["air_area_f"]
    assert choice.params["spring_f"] == SPRING_AIR


@pytest.mark.parametrize("field, value, needle", [
    # a numpy LinAlgError in the judging before
    ("c_sf", math.nan, "design: c_sf = nan is outside the allowed range [0, inf) N.s/m"),
    # an FMU error after the plans before
    ("air_area_f", 5.0, "design: air_area_f = 5.0 is outside the allowed range [0.001, 1] m2"),
    ("air_volume_r", -0.1, "air_volume_r = -0.1 is outside the allowed range [0.001, 1] m3"),
])
@pytest.mark.parametrize("command", ["compare-suspensions", "road-friendly", "speeds",
                                     "sensitivity", "spectral"])
def test_a_result_files_parameters_are_checked_at_load(tmp_path, capsys, command, field,
                                                       value, needle):
    path = _result_file(tmp_path / "bad.json", design={**AIR_DESIGN, field: value})
    flag = ["--design", f"air={path}"] if command == "compare-suspensions" else ["--result",
                                                                                str(path)]
    where = f"--design air={path}" if command == "compare-suspensions" else f"--result {path}"
    err = one_line(capsys, [command, *flag, "--out", str(tmp_path / "o")], needle)
    assert err.startswith(f"halftruck: error: {where}: "), err
    assert not (tmp_path / "o").exists()


def test_a_result_files_fixed_parameters_are_checked_at_load(tmp_path, capsys):
    path = _result_file(tmp_path / "bad.json", truck={"m_s": -1.0})
    one_line(capsys, ["road-friendly", "--result", str(path), "--out", str(tmp_path / "o")],
             "problem.base_params: m_s = -1.0 is outside the allowed range (0, 1e+07] kg")


def test_a_result_file_whose_parameters_contradict_each_other_is_refused(tmp_path, capsys):
    # a steel front axle without stiffness under gravity: validate's condition, at load
    design = {"k1": 0.0, "k2": 0.0, "k3": 3e5, "k4": 0.0, "c_sf": 2e4, "c_sr": 2e4}
    path = _result_file(tmp_path / "bad.json", design=design, kind="linear")
    one_line(capsys, ["compare-suspensions", "--design", f"linear={path}", "--out",
                      str(tmp_path / "o")], "k1 and k2 are both 0")


# -- 4. bounds and lags refused when read, not after the run -----------------------------------
@pytest.mark.parametrize("command", ["optimize", "pareto", "sweep"])
def test_a_bound_outside_its_parameters_range_is_refused_at_once(tmp_path, capsys, command):
    # exit 1 on fmi2SetReal after 20 s of GA before; the range is the table's, (0, 1] m2
    bounds = tmp_path / "b.toml"
    bounds.write_text("[air]\nair_area_f = [0.05, 2]\n")
    argv = [command, "--bounds", str(bounds), "--out", str(tmp_path / "o")]
    if command != "sweep":
        argv += ["--suspension", "air", "--road", "iso:C"]
    err = one_line(capsys, argv, "air_area_f = [0.05, 2]: its high end 2 is outside "
                                 "air_area_f's allowed range")
    assert PARAM_BY_NAME["air_area_f"].allowed() in err


def test_the_bounds_check_reads_the_parameter_tables_range(tmp_path, capsys, monkeypatch):
    """A range tightened in the table (as air_pipe_diameter's is being) is the bound's limit at
    once, before the driver divides by the bound (a ZeroDivisionError before)."""
    import dataclasses

    import halftruck_phys.parameters as parameters

    tight = dataclasses.replace(PARAM_BY_NAME["air_pipe_diameter_f"], lower=1e-3,
                                lower_open=False)
    monkeypatch.setitem(parameters.PARAM_BY_NAME, "air_pipe_diameter_f", tight)
    bounds = tmp_path / "b.toml"
    bounds.write_text("[air]\nair_pipe_diameter_f = [1e-300, 1e-299]\n")
    one_line(capsys, ["optimize", "--suspension", "air", "--road", "iso:C", "--bounds",
                      str(bounds), "--out", str(tmp_path / "o")],
             "its low end 1e-300 is outside air_pipe_diameter_f's allowed range [0.001, 0.1] m")


@pytest.mark.parametrize("argv, needle", [
    # "under 2 solver steps" after 27 s before, though --help said 0-50 ms
    (["--lags", "0,1"], "--lags 1 ms: damper_lag = 0.001 s is under 2 solver steps"),
    (["--lags", "3", "--set", "solver_step=0.002"], "--lags 3 ms: damper_lag = 0.003 s is "
                                                    "under 2 solver steps (0.002 s)"),
])
def test_a_lag_the_solver_cannot_integrate_is_refused_at_parse_time(tmp_path, capsys, argv,
                                                                   needle):
    one_line(capsys, ["semiactive", *argv, "--out", str(tmp_path / "o")], needle)
    assert not (tmp_path / "o").exists()


def test_the_lag_help_states_the_solver_rule(capsys):
    from halftruck.cli import main

    with pytest.raises(SystemExit):
        main(["semiactive", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "0 (no lag) or at least 2 solver steps (2 ms at the default solver_step" in text


def test_the_map_roads_take_a_road_as_the_road_flag_writes_it():
    from halftruck.studies.semiactive import SemiActiveSettings

    # refused as road 'iso:ISO:C' before
    assert SemiActiveSettings(map_roads="iso:C,D").map_road_list() == ["C", "D"]


def test_a_map_road_that_is_no_iso_class_is_refused_naming_the_flag(tmp_path, capsys):
    one_line(capsys, ["semiactive", "--map-roads", "iso:C,Q", "--out", str(tmp_path / "o")],
             "--map-roads 'iso:C,Q': iso:Q is no ISO 8608 road; classes A..H")


# -- 5. the small ones --------------------------------------------------------------------------
def test_an_interval_of_a_non_negative_figure_stays_at_or_above_zero():
    from halftruck.model.realizations import control_variate, interval, t_quantile

    # K = 2: t = 12.7, and the plain t interval of road damage reached below zero before
    found = interval([1.0, 0.0], "mean")
    half = t_quantile(1) * math.sqrt(0.5 / 2)
    assert found["ci95"] == [0.0, pytest.approx(0.5 + half)]
    assert found["mean"] == 0.5
    cv = control_variate([1.0, 0.2, 0.1], [1.1, 0.25, 0.05], 0.2, "mean")
    assert cv["ci95"][0] == 0.0 and cv["ci95"][1] > cv["mean"] > 0.0
    # an interval clear of zero is the t interval itself
    assert interval([10.0, 11.0, 12.0])["ci95"] == pytest.approx(
        [11.0 - t_quantile(2) / math.sqrt(3), 11.0 + t_quantile(2) / math.sqrt(3)])


def test_a_variance_the_control_variate_raised_is_said_to_be_more():
    from halftruck.model.realizations import estimator_sentence

    raised = {"dlc_f": {"estimator": "control variate", "variance_reduction": 0.566}}
    text = estimator_sentence(raised)
    assert "variance is 1.77 times more than plain means'" in text  # "0.566 times less" before
    assert "less" not in text
    both = {**raised, "dlc_r": {"estimator": "control variate", "variance_reduction": 3.0}}
    assert "1.77 times more to 3 times less" in estimator_sentence(both)


def _dead_pid() -> int:
    import subprocess
    import sys

    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


def _holder(tmp_path, record: str):
    """A process (a worker forked from a run, left behind) holding ``DIR/.lock`` with
    ``record`` in it; returns the process and the folder."""
    import subprocess
    import sys

    folder = tmp_path / "run"
    folder.mkdir()
    lock = folder / ".lock"
    lock.write_text(record)
    code = ("import fcntl, sys, time; f = open(sys.argv[1]); fcntl.flock(f, fcntl.LOCK_EX); "
            "print('held', flush=True); time.sleep(60)")
    proc = subprocess.Popen([sys.executable, "-c", code, str(lock)], stdout=subprocess.PIPE,
                            text=True)
    assert proc.stdout.readline().strip() == "held"
    return proc, folder


def test_a_lock_of_a_dead_run_is_taken_over_saying_so(tmp_path, capsys):
    import socket

    from halftruck.storage.files import FolderLock

    record = f"pid {_dead_pid()} on {socket.gethostname()} since 2025-01-01 00:00:00: halftruck"
    proc, folder = _holder(tmp_path, record)
    try:
        with FolderLock(folder) as lock:  # refused as "in use by another run" before
            assert lock.held
            assert "took over the stale lock" in capsys.readouterr().err
            assert (folder / ".lock").read_text().startswith(f"pid {__import__('os').getpid()} ")
        assert (folder / ".lock").read_text() == ""  # released: no record left behind
    finally:
        proc.kill()
        proc.wait()


def test_a_lock_of_a_live_run_is_still_refused(tmp_path):
    import os
    import socket

    from halftruck.storage.files import FolderLock, OutputError

    proc, folder = _holder(tmp_path, "")
    try:
        (folder / ".lock").write_text(f"pid {proc.pid} on {socket.gethostname()} since "
                                      f"2025-01-01 00:00:00: halftruck")
        with pytest.raises(OutputError, match=f"in use by another run \\(pid {proc.pid} "):
            FolderLock(folder).acquire()
        other = f"pid {_dead_pid()} on another-host.example since 2025-01-01 00:00:00: x"
        (folder / ".lock").write_text(other)  # another host's pid means nothing here
        with pytest.raises(OutputError, match="another-host.example"):
            FolderLock(folder).acquire()
        assert os.path.exists(folder / ".lock")
    finally:
        proc.kill()
        proc.wait()
