"""The optimisation layer on cheap analytic objectives (no FMU): constraints, ranking, GA,
resume, run folders."""

import json
import math
import os
import pickle

import numpy as np
import pytest

from analytic import AnalyticExecutor
from halftruck.core import interrupt
from halftruck.records.design import Design
from halftruck.storage.files import FolderLock, OutputError
from halftruck.optim.ga import GASettings, fitness
from halftruck.studies.optimize import optimize
from halftruck.optim.problem import CONSTRAINTS, ProblemError, SuspensionProblem
from halftruck.storage.run_folder import CHECKPOINT, RESULT, RunFolderError
from halftruck_phys.parameters import G
from halftruck_phys.statics import cubic_spring_deflection
from halftruck.records.serial import clock_free


def stiffness_cost(p, scale=1.0):
    """Road damage rising with stiffness: the optimum sits on the static-deflection limit."""
    rd = 1e13 * (1.0 + p["k1"] / 1e6 + p["k3"] / 1e6 + (p["c_sf"] - 2e4) ** 2 / 1e10
                 + (p["c_sr"] - 3e4) ** 2 / 1e10)
    return {"road_damage": rd * scale, "ride_rms": 1.0, "max_defl_f": 0.01,
            "max_defl_r": 0.01}, ""


def _checkpoint_log(folder):
    """The evaluation lines of a checkpoint (JSON Lines after its header line)."""
    return [json.loads(line) for line in (folder / CHECKPOINT).read_text().splitlines()[1:]]


def _same(a, b):
    return clock_free(a.to_dict()) == clock_free(b.to_dict())


def test_static_constraint_uses_axle_loads_and_cubic_root():
    prob = SuspensionProblem("nonlinear", "sine", 0.1)
    w_f = 9000.0 * G * 2.885 / 5.225
    w_r = 9000.0 * G * 2.340 / 5.225
    x = [2e5, 3e7, 1.5e5, 2e7, 1e4, 1e4]
    d_f, d_r = prob.static_deflections(x)
    assert 2e5 * d_f + 3e7 * d_f**3 == pytest.approx(w_f, rel=1e-12)
    assert 1.5e5 * d_r + 2e7 * d_r**3 == pytest.approx(w_r, rel=1e-12)
    ev = prob.evaluate_outcome(x, {"road_damage": 1.0, "max_defl_f": 0.3, "max_defl_r": 0.1})
    assert tuple(ev.constraints) == CONSTRAINTS
    assert ev.constraints["static_front"] == pytest.approx((d_f - 0.1) / 0.1)
    assert ev.constraints["travel_front"] == pytest.approx(0.5)
    assert ev.constraints["travel_rear"] == pytest.approx(-0.5)
    expected = sum(max(0.0, v) for v in ev.constraints.values())
    assert ev.violation == pytest.approx(expected) and not ev.feasible
    assert ev.static_deflection == {"front": d_f, "rear": d_r}
    assert ev.params == dict(zip(("k1", "k2", "k3", "k4", "c_sf", "c_sr"), x))


def test_non_finite_indices_are_a_failed_run_not_a_design():
    prob = SuspensionProblem("linear", "sine", 0.2)
    ev = prob.evaluate_outcome([3e5, 3e5, 1e4, 1e4], {"road_damage": math.inf,
                                                      "max_defl_f": 0.0, "max_defl_r": 0.0})
    assert not ev.feasible and "non-finite road_damage" in ev.error


def test_linear_design_maps_to_k1_k3_with_zero_cubic_terms():
    prob = SuspensionProblem("linear", "bump", 0.2)
    assert prob.names == ("k_sf", "k_sr", "c_sf", "c_sr")
    p = prob.to_params([3e5, 4e5, 6e3, 7e3])
    assert (p["k1"], p["k2"], p["k3"], p["k4"]) == (3e5, 0.0, 4e5, 0.0)
    assert p["road"] == 2 and prob.duration == 5.0
    assert prob.to_x(prob.suspension_params([3e5, 4e5, 6e3, 7e3])) == [3e5, 4e5, 6e3, 7e3]


def test_feasible_always_ranks_above_infeasible():
    good = Design(x=[0], params={}, road_damage=1e30, violation=0.0)
    bad = Design(x=[0], params={}, road_damage=1.0, violation=1e-12)
    worse = Design(x=[0], params={}, road_damage=1.0, violation=2.0)
    failed = Design(x=[0], params={}, road_damage=math.nan, violation=1e9, error="x")
    assert fitness(good) > fitness(bad) > fitness(worse) > fitness(failed)
    assert good.rank_key() < bad.rank_key() < worse.rank_key() < failed.rank_key()


def test_fitness_separates_designs_at_any_scale_of_road_damage():
    # 1 / (1 + RD / 1e13) rounds both to 1.0; the fitness must still order them
    tiny = [Design(x=[0], params={}, road_damage=rd) for rd in (1e-5, 2e-5, 3e-20)]
    assert fitness(tiny[2]) > fitness(tiny[0]) > fitness(tiny[1])


@pytest.mark.parametrize("kw,needle", [
    (dict(suspension="soft", road="sine", s=0.1), "suspension 'soft' unknown"),
    (dict(suspension="linear", road="gravel", s=0.1), "road 'gravel' unknown"),
    (dict(suspension="linear", road="sine", s=0.0), "s = 0.0 must be"),
    (dict(suspension="linear", road="sine", s=True), "s = True must be"),
    (dict(suspension="linear", road="sine", s=0.1, bounds={"k_sf": (2e6, 1e6)}), "k_sf"),
    (dict(suspension="linear", road="sine", s=0.1, bounds={"k_sf": "12"}), "two numbers"),
    (dict(suspension="linear", road="sine", s=0.1, bounds={"k2": (0, 1)}), "not a linear"),
    (dict(suspension="linear", road="sine", s=0.1, base_params={"k1": True}), "k1 = True"),
    (dict(suspension="linear", road="sine", s=0.1, base_params={"rho": 1e300}), "rho"),
])
def test_bad_problem_definitions_name_the_field(kw, needle):
    with pytest.raises(ProblemError, match=needle.replace("(", r"\(").replace("[", r"\[")):
        SuspensionProblem(**kw)


def test_mutation_default_follows_the_number_of_variables():
    lin = SuspensionProblem("linear", "sine", 0.1)
    nl = SuspensionProblem("nonlinear", "sine", 0.1)
    assert GASettings().resolved("linear", lin.n_var).mutation == 1 / 4
    assert GASettings().resolved("nonlinear", nl.n_var).mutation == 1 / 6
    assert GASettings().resolved("linear", 3).mutation == 1 / 3


@pytest.mark.parametrize("field,value", [("tolerance", math.inf), ("tolerance", math.nan),
                                         ("population", True), ("seed", 1.5),
                                         ("crossover", math.nan), ("operators", "magic")])
def test_ga_settings_refuse_wrong_types_and_non_finite_values(field, value):
    with pytest.raises(ValueError, match=f"GA setting {field}"):
        GASettings(**{field: value}).check()


def test_unreachable_static_limit_is_reported_not_optimised(tmp_path):
    prob = SuspensionProblem("nonlinear", "sine", 0.05)
    d_f, d_r = prob.min_static_deflection()
    w_f = 9000.0 * G * 2.885 / 5.225
    assert d_f == pytest.approx(cubic_spring_deflection(500e3, 1e8, w_f), rel=1e-12)
    assert d_f > 0.05
    ex = AnalyticExecutor(stiffness_cost)
    res = optimize(prob, ex, GASettings(generations=3), out_dir=tmp_path)
    assert res.feasible is False and res.design is None and ex.calls == 0
    assert res.min_static_deflection["front"] == pytest.approx(d_f)
    assert "cannot be met" in res.message
    saved = json.loads((tmp_path / RESULT).read_text())
    assert saved["feasible"] is False and saved["road_damage"] is None


def test_unreachable_limit_does_not_overwrite_another_runs_folder(tmp_path):
    other = SuspensionProblem("linear", "sine", 0.15)
    with pytest.raises(KeyboardInterrupt):
        optimize(other, AnalyticExecutor(stiffness_cost), GASettings(generations=5),
                 out_dir=tmp_path, stop_after=2)
    before = (tmp_path / CHECKPOINT).read_bytes()
    with pytest.raises(RunFolderError, match="different run"):
        optimize(SuspensionProblem("nonlinear", "sine", 0.05), AnalyticExecutor(stiffness_cost),
                 GASettings(generations=3), out_dir=tmp_path)
    assert (tmp_path / CHECKPOINT).read_bytes() == before
    assert not (tmp_path / RESULT).exists()


def test_ga_finds_the_constrained_optimum_and_the_top_level_is_the_final_answer(tmp_path):
    s = 0.12
    prob = SuspensionProblem("linear", "sine", s)
    w_f, w_r = prob.loads
    res = optimize(prob, AnalyticExecutor(stiffness_cost), GASettings(seed=4),
                   out_dir=tmp_path)
    assert res.feasible
    # the cheapest feasible design: springs as soft as the static limit allows
    best = res.design.params
    assert best["k1"] == pytest.approx(w_f / s, rel=2e-3)
    assert best["k3"] == pytest.approx(w_r / s, rel=2e-3)
    assert best["c_sf"] == pytest.approx(2e4, rel=2e-2)
    optimum = stiffness_cost({"k1": w_f / s, "k3": w_r / s, "c_sf": 2e4, "c_sr": 3e4})[0]
    assert res.design.road_damage == pytest.approx(optimum["road_damage"], rel=1e-4)
    # the pure GA is kept below, no better than the refined design at the top
    assert res.refinement.accepted and res.chosen == "refinement"
    assert res.ga.design.road_damage > res.design.road_damage
    saved = json.loads((tmp_path / RESULT).read_text())
    assert saved["road_damage"] == res.refinement.design.road_damage
    assert saved["params"] == res.refinement.design.params
    assert saved["ga"]["design"]["road_damage"] == res.ga.design.road_damage
    assert saved["refinement"]["accepted"] is True


def test_same_seed_same_result_other_seed_other_path():
    prob = SuspensionProblem("nonlinear", "bump", 0.2)
    settings = GASettings(generations=15, refine=False, seed=9)
    a = optimize(prob, AnalyticExecutor(stiffness_cost), settings)
    b = optimize(prob, AnalyticExecutor(stiffness_cost), settings)
    c = optimize(prob, AnalyticExecutor(stiffness_cost), GASettings(generations=15,
                                                                    refine=False, seed=10))
    assert _same(a, b)
    assert a.design.params != c.design.params


def test_ranking_is_blind_to_the_scale_of_road_damage():
    # road damage scaled by 1e-30 (fitness 1/(1 + RD/1e13) would be 1.0 everywhere): the GA
    # must take exactly the same path and end at the same design
    prob = SuspensionProblem("linear", "sine", 0.12)
    settings = GASettings(generations=30, refine=False, seed=2)
    a = optimize(prob, AnalyticExecutor(stiffness_cost), settings)
    b = optimize(prob, AnalyticExecutor(lambda p: stiffness_cost(p, 1e-30)), settings)
    assert a.design.x == b.design.x
    assert b.design.road_damage == pytest.approx(a.design.road_damage * 1e-30, rel=1e-12)


def test_repeated_designs_are_not_simulated_twice():
    prob = SuspensionProblem("linear", "sine", 0.2)
    ex = AnalyticExecutor(stiffness_cost)
    res = optimize(prob, ex, GASettings(generations=20, refine=False))
    # 21 populations of 20 with 2 elites carried each time: at most 20 + 20 * 18 new designs
    assert ex.calls == res.ga.evaluations <= 20 + 20 * 18


def test_failed_simulations_are_infeasible_and_the_run_goes_on():
    def flaky(p):
        if p["c_sf"] > 4e4:
            return None, "fmi2DoStep failed with status 3 (error). Reason: non-finite state"
        return stiffness_cost(p)

    logs = []
    prob = SuspensionProblem("linear", "sine", 0.2)
    res = optimize(prob, AnalyticExecutor(flaky), GASettings(generations=10, refine=False),
                   log=logs.append)
    assert res.feasible and res.design.params["c_sf"] <= 4e4
    assert any("simulation failed" in m and "non-finite" in m for m in logs)


def test_resume_after_interruption_equals_the_uninterrupted_run(tmp_path):
    prob = SuspensionProblem("nonlinear", "sine", 0.15)
    settings = GASettings(generations=12, seed=5)
    whole = optimize(prob, AnalyticExecutor(stiffness_cost), settings, out_dir=tmp_path / "a")
    ex = AnalyticExecutor(stiffness_cost)
    with pytest.raises(KeyboardInterrupt):
        optimize(prob, ex, settings, out_dir=tmp_path / "b", stop_after=5)
    assert (tmp_path / "b" / CHECKPOINT).exists() and not (tmp_path / "b" / RESULT).exists()
    resumed = optimize(prob, ex, settings, out_dir=tmp_path / "b")
    assert not (tmp_path / "b" / CHECKPOINT).exists()
    assert _same(whole, resumed)
    # the resumed part simulated exactly what the interrupted part had not
    assert ex.calls == whole.evaluations


def test_a_stop_request_during_a_generation_keeps_its_simulations(tmp_path):
    prob = SuspensionProblem("linear", "sine", 0.15)
    settings = GASettings(generations=8, seed=3, refine=False)
    whole = optimize(prob, AnalyticExecutor(stiffness_cost), settings)

    def stop_in_fourth_batch(ex):
        if ex.batches == 4:
            interrupt.STOP.set()  # as the SIGTERM handler does, while the batch simulates

    ex = AnalyticExecutor(stiffness_cost, on_call=stop_in_fourth_batch)
    try:
        with pytest.raises(KeyboardInterrupt):
            optimize(prob, ex, settings, out_dir=tmp_path)
    finally:
        interrupt.STOP.clear()
    log = _checkpoint_log(tmp_path)
    assert len(log) == ex.calls  # the fourth generation's batch is in the checkpoint
    again = AnalyticExecutor(stiffness_cost)
    resumed = optimize(prob, again, settings, out_dir=tmp_path)
    assert again.calls == whole.ga.evaluations - ex.calls
    assert resumed.design.x == whole.design.x and resumed.ga.history == whole.ga.history


def test_a_checkpoint_grows_by_appending_and_survives_a_torn_last_line(tmp_path):
    prob = SuspensionProblem("linear", "sine", 0.15)
    settings = GASettings(generations=6, seed=3, refine=False)
    whole = optimize(prob, AnalyticExecutor(stiffness_cost), settings)
    ex = AnalyticExecutor(stiffness_cost)
    with pytest.raises(KeyboardInterrupt):
        optimize(prob, ex, settings, out_dir=tmp_path, stop_after=3)
    assert len(_checkpoint_log(tmp_path)) == ex.calls  # every generation's lines, once each
    with open(tmp_path / CHECKPOINT, "a") as fh:
        fh.write('{"x": [1.0, 2')  # a crash in the middle of an append
    again = AnalyticExecutor(stiffness_cost)
    resumed = optimize(prob, again, settings, out_dir=tmp_path)
    assert again.calls == whole.ga.evaluations - ex.calls
    assert resumed.design.x == whole.design.x


def test_interrupted_progress_line_is_closed(tmp_path, capsys):
    prob = SuspensionProblem("linear", "sine", 0.15)
    with pytest.raises(KeyboardInterrupt):
        optimize(prob, AnalyticExecutor(stiffness_cost), GASettings(generations=5),
                 out_dir=tmp_path, progress=True, stop_after=2)
    err = capsys.readouterr().err
    assert "gen 2/5" in err and err.endswith("\n")


def test_a_finished_folder_is_returned_without_simulating(tmp_path):
    prob = SuspensionProblem("linear", "sine", 0.15)
    settings = GASettings(generations=4, refine_evaluations=10)
    first = optimize(prob, AnalyticExecutor(stiffness_cost), settings, out_dir=tmp_path)
    ex = AnalyticExecutor(stiffness_cost)
    again = optimize(prob, ex, settings, out_dir=tmp_path)
    assert ex.calls == 0 and again.to_dict() == first.to_dict()


def test_the_model_is_part_of_the_run_identity(tmp_path):
    prob = SuspensionProblem("linear", "sine", 0.15)
    settings = GASettings(generations=3, refine=False)
    optimize(prob, AnalyticExecutor(stiffness_cost, model_id="fmu-a"), settings,
             out_dir=tmp_path / "done")
    with pytest.raises(RunFolderError, match="FMU differ"):
        optimize(prob, AnalyticExecutor(stiffness_cost, model_id="fmu-b"), settings,
                 out_dir=tmp_path / "done")
    with pytest.raises(KeyboardInterrupt):
        optimize(prob, AnalyticExecutor(stiffness_cost, model_id="fmu-a"), settings,
                 out_dir=tmp_path / "cut", stop_after=1)
    with pytest.raises(RunFolderError, match="FMU differ"):
        optimize(prob, AnalyticExecutor(stiffness_cost, model_id="fmu-b"), settings,
                 out_dir=tmp_path / "cut")


def test_a_planted_pickle_is_never_loaded(tmp_path):
    marker = tmp_path / "pwned"

    class Evil:
        def __reduce__(self):
            return (os.system, (f"touch {marker}",))

    (tmp_path / "checkpoint.pkl").write_bytes(pickle.dumps(Evil()))
    from halftruck.storage.files import OutputError

    # A folder halftruck did not make is refused outright; in one it made, the pickle is
    # refused by name. Either way it is never loaded.
    with pytest.raises(OutputError, match="halftruck did not write"):
        optimize(SuspensionProblem("linear", "sine", 0.15), AnalyticExecutor(stiffness_cost),
                 GASettings(generations=3), out_dir=tmp_path)
    from halftruck.storage.output_folder import OWNER_FILE

    (tmp_path / OWNER_FILE).write_text('{"format": "halftruck-folder", "command": "optimize"}')
    with pytest.raises(RunFolderError, match="not loaded"):
        optimize(SuspensionProblem("linear", "sine", 0.15), AnalyticExecutor(stiffness_cost),
                 GASettings(generations=3), out_dir=tmp_path)
    assert not marker.exists()


def _made_by_optimize(folder):
    """Mark ``folder`` as one ``optimize`` made (its owner record): the checks of its content
    are what is tested, not the refusal of a folder the tool did not make."""
    from halftruck.storage.output_folder import OWNER_FILE

    (folder / OWNER_FILE).write_text('{"format": "halftruck-folder", "command": "optimize"}')


@pytest.mark.parametrize("content", [b"", b"\x80\x04garbage", b"[1, 2]",
                                     b'{"format": "halftruck-checkpoint", "version": 1}',
                                     b"{\"evaluations\": 3"])
def test_a_malformed_checkpoint_is_refused_with_one_line(tmp_path, content):
    _made_by_optimize(tmp_path)
    (tmp_path / CHECKPOINT).write_bytes(content)
    ex = AnalyticExecutor(stiffness_cost)
    with pytest.raises(RunFolderError, match="not a halftruck checkpoint|different run"):
        optimize(SuspensionProblem("linear", "sine", 0.15), ex, GASettings(generations=3),
                 out_dir=tmp_path)
    assert ex.calls == 0


def test_a_checkpoint_with_wrong_entries_is_refused(tmp_path):
    prob = SuspensionProblem("linear", "sine", 0.15)
    settings = GASettings(generations=5)
    with pytest.raises(KeyboardInterrupt):
        optimize(prob, AnalyticExecutor(stiffness_cost), settings, out_dir=tmp_path,
                 stop_after=1)
    header, *log = (tmp_path / CHECKPOINT).read_text().splitlines()
    first = json.loads(log[0])
    first["x"] = "rm -rf /"
    (tmp_path / CHECKPOINT).write_text("\n".join([header, json.dumps(first), *log[1:]]) + "\n")
    with pytest.raises(RunFolderError, match="line 2: x is not 4 finite numbers"):
        optimize(prob, AnalyticExecutor(stiffness_cost), settings, out_dir=tmp_path)


def test_result_json_that_is_a_folder_is_refused_before_any_work(tmp_path):
    _made_by_optimize(tmp_path)
    (tmp_path / RESULT).mkdir()
    ex = AnalyticExecutor(stiffness_cost)
    with pytest.raises(RunFolderError, match="not a regular file"):
        optimize(SuspensionProblem("linear", "sine", 0.15), ex, GASettings(generations=3),
                 out_dir=tmp_path)
    assert ex.calls == 0


def test_out_dir_that_is_a_file_or_read_only_is_refused_before_any_work(tmp_path):
    ex = AnalyticExecutor(stiffness_cost)
    prob = SuspensionProblem("linear", "sine", 0.15)
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputError, match="not a folder"):
        optimize(prob, ex, GASettings(generations=3), out_dir=tmp_path / "file")
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        if os.access(ro, os.W_OK):
            pytest.skip("running as root: permissions do not apply")
        with pytest.raises(OutputError, match="not writable"):
            optimize(prob, ex, GASettings(generations=3), out_dir=ro)
    finally:
        ro.chmod(0o700)
    assert ex.calls == 0


def test_a_second_run_into_a_locked_folder_says_who_holds_it(tmp_path):
    ex = AnalyticExecutor(stiffness_cost)
    with FolderLock(tmp_path):
        with pytest.raises(OutputError, match=f"in use by another run \\(pid {os.getpid()}"):
            optimize(SuspensionProblem("linear", "sine", 0.15), ex, GASettings(generations=3),
                     out_dir=tmp_path)
    assert ex.calls == 0


def test_writes_do_not_follow_planted_links(tmp_path):
    victim = tmp_path / "victim"
    victim.write_text("precious")
    from halftruck.storage.output_folder import OutputFolder

    out = tmp_path / "out"
    with OutputFolder(out, "optimize"):  # a folder of the tool's own, then links planted
        pass
    for name in ("convergence.png", RESULT + ".tmp", CHECKPOINT + ".tmp", ".result.json.tmp"):
        (out / name).symlink_to(victim)
    (out / CHECKPOINT).symlink_to(tmp_path / "nowhere")
    with pytest.raises(RunFolderError):  # a link as checkpoint is not a checkpoint
        optimize(SuspensionProblem("linear", "sine", 0.15), AnalyticExecutor(stiffness_cost),
                 GASettings(generations=3, refine=False), out_dir=out)
    (out / CHECKPOINT).unlink()
    optimize(SuspensionProblem("linear", "sine", 0.15), AnalyticExecutor(stiffness_cost),
             GASettings(generations=3, refine=False), out_dir=out)
    assert victim.read_text() == "precious"
    assert not (out / "convergence.png").is_symlink()
    assert (out / "convergence.png").read_bytes()[:4] == b"\x89PNG"


def test_stall_stops_early():
    prob = SuspensionProblem("linear", "sine", 0.2)
    flat = AnalyticExecutor(lambda p: ({"road_damage": 5e12, "ride_rms": 1, "max_defl_f": 0,
                                        "max_defl_r": 0}, ""))
    res = optimize(prob, flat, GASettings(generations=100, stall_generations=5, refine=False))
    assert res.ga.generations_run == 6 and "stalled" in res.message and res.ga.stalled
    assert math.isclose(res.design.road_damage, 5e12)


def test_s_grid_parsing():
    from halftruck.studies.sweep import parse_s_grid

    assert parse_s_grid("0.05:0.23:0.02") == pytest.approx(np.arange(0.05, 0.2301, 0.02))
    assert len(parse_s_grid("0.05:0.23:0.02")) == 10
    assert parse_s_grid("0.1, 0.2") == [0.1, 0.2]
    for bad in ("0.1:0.2:0", "-0.1", "a:b:c", "", "0.1:inf:0.1", "nan"):
        with pytest.raises(ValueError):
            parse_s_grid(bad)


@pytest.mark.parametrize("text,needle", [("0.10001,0.10002", "same point to 0.1 mm"),
                                         ("0.1,0.1", "same point"),
                                         ("0.01:1e7:1e-3", "at most 2000"),
                                         ("20", "(0, 10] m")])
def test_s_grids_that_collide_or_explode_are_refused_at_once(text, needle):
    from halftruck.studies.sweep import parse_s_grid

    with pytest.raises(ValueError, match=needle.replace("(", r"\(").replace("]", r"\]")):
        parse_s_grid(text)


def test_the_sweep_report_takes_its_numbers_from_the_run(tmp_path):
    """Changed bounds, vehicle and GA settings must change the report's explanations."""
    from halftruck.studies.sweep import run_sweep, sweep_problems

    def report(bounds, params, settings, out):
        problems = sweep_problems(["linear", "nonlinear"], ["sine"], [0.2], bounds, params)
        run_sweep(out, AnalyticExecutor(stiffness_cost), problems, settings, log=lambda m: None)
        return (out / "report.md").read_text()

    default = report({}, {}, GASettings(refine=False), tmp_path / "a")
    assert "the study's Table 2 settings" in default
    assert "population of 20" in default and "48.7 kN" in default
    changed = report({"nonlinear": {"k1": (0.0, 400e3)}}, {"m_s": 12000.0},
                     GASettings(population=6, generations=3, refine=False), tmp_path / "b")
    prob = SuspensionProblem("nonlinear", "sine", 0.2, bounds={"k1": (0.0, 400e3)},
                             base_params={"m_s": 12000.0})
    w_f = 12000.0 * G * 2.885 / 5.225
    stiff_f = cubic_spring_deflection(400e3, 1e8, w_f)
    assert prob.min_static_deflection()[0] == pytest.approx(stiff_f, rel=1e-12)
    assert f"W_f = m_s g a2/l = {w_f / 1e3:.1f} kN" in changed
    assert f"deflect {stiff_f:.4f} m (front)" in changed and "k1 <= 400 kN/m" in changed
    assert "population of 6" in changed and "Table 2 settings" not in changed


def test_checkpoints_are_written_first_then_by_time_and_always_when_forced():
    from types import SimpleNamespace

    from halftruck.storage.run_folder import Checkpointer

    calls = []
    folder = SimpleNamespace(write_checkpoint=lambda o: calls.append(("write", len(o))),
                             append_checkpoint=lambda o: calls.append(("append", len(o))))
    ev = SimpleNamespace(fresh=[], log_for_checkpoint=lambda: list(ev.fresh))
    slow = Checkpointer(folder, ev, seconds=3600.0)
    ev.fresh += [1, 2]
    slow.save()  # the first save writes the whole log at once
    ev.fresh += [3]
    slow.save()  # within the interval: nothing
    slow.save()
    ev.fresh += [4]
    slow.save(force=True)  # a stop: everything not yet written
    slow.save(force=True)  # nothing new: no write
    assert calls == [("write", 2), ("append", 2)]
    calls.clear()
    eager = Checkpointer(folder, SimpleNamespace(fresh=[0], log_for_checkpoint=lambda: [0]),
                         seconds=0.0)
    eager.save()
    eager.evaluator.fresh.append(1)
    eager.save()
    assert calls == [("write", 1), ("append", 1)]


def test_a_sweep_in_both_modes_says_which_conclusions_survive_the_load(tmp_path):
    """The cubic term 'helps' only about the unloaded point: the report must say so in numbers
    taken from this run, not from the study."""
    from halftruck.core.modes import mode_of
    from halftruck.studies.sweep import run_sweep, sweep_problems

    def cost(p):
        # Paper mode: the cubic term lowers road damage; preloaded: no design is better than
        # another (the stand-in for "the same optimum for both suspensions").
        indices, err = stiffness_cost(p)
        if p["gravity"]:
            return {**indices, "road_damage": 1e13}, err
        return {**indices, "road_damage": indices["road_damage"]
                * (1.0 - 0.25 * (p["k2"] + p["k4"]) / 1e8)}, err

    problems = [q for mode in ("paper", "preloaded") for q in sweep_problems(
        ["linear", "nonlinear"], ["bump"], [0.2], {}, {"gravity": mode == "preloaded"})]
    assert [mode_of(q.base_params) for q in problems] == ["paper"] * 2 + ["preloaded"] * 2
    out = tmp_path / "both"
    results = run_sweep(out, AnalyticExecutor(cost), problems, GASettings(refine=False,
                        generations=20), log=lambda m: None)
    data = json.loads((out / "sweep.json").read_text())
    assert data["modes"] == ["paper", "preloaded"]
    assert {p["mode"] for p in data["points"]} == {"paper", "preloaded"}
    best = {(r.mode, r.suspension): r.design.road_damage for r in results}
    row = next(c for c in data["conclusions"] if c["comparison"].startswith("nonlinear vs"))
    for mode in ("paper", "preloaded"):
        lin, nl = best[(mode, "linear")], best[(mode, "nonlinear")]
        assert row[f"{mode}_less_pct"] == pytest.approx(100 * (lin - nl) / lin, rel=1e-12)
    assert row["paper_less_pct"] > 1.0 and row["preloaded_less_pct"] <= 1.0
    assert row["holds_preloaded"].startswith("no")
    report = (out / "report.md").read_text()
    assert "Which of the study's conclusions hold for the loaded truck" in report
    assert f"| {row['paper_less_pct']:.4g} |" in report
    assert (out / "table_paper_nonlinear_bump.csv").is_file()
    assert (out / "table_preloaded_nonlinear_bump.csv").is_file()
    # One mode only: no conclusions section to draw.
    single = run_sweep(tmp_path / "one", AnalyticExecutor(cost), problems[:2],
                       GASettings(refine=False, generations=3), log=lambda m: None)
    assert single and "conclusions hold" not in (tmp_path / "one" / "report.md").read_text()
