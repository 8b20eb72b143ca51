"""The optimisation layer on cheap analytic objectives (no FMU): constraints, ranking, GA, resume."""

import math

import numpy as np
import pytest

from halftruck.optimize import CHECKPOINT, GASettings, load_result, optimize
from halftruck.problem import Evaluation, ProblemError, SuspensionProblem
from halftruck_phys.parameters import G
from halftruck_phys.statics import cubic_spring_deflection


class AnalyticExecutor:
    """Stands in for the FMU: indices as closed-form functions of the suspension parameters."""

    workers = 1

    def __init__(self, fn):
        self.fn = fn
        self.calls = 0

    def map_runs(self, runs, stop_time):
        self.calls += len(runs)
        return [self.fn(p) for p in runs]

    def close(self):
        pass


def stiffness_cost(p):
    """Road damage rising with stiffness: the optimum sits on the static-deflection limit."""
    rd = 1e13 * (1.0 + p["k1"] / 1e6 + p["k3"] / 1e6 + (p["c_sf"] - 2e4) ** 2 / 1e10
                 + (p["c_sr"] - 3e4) ** 2 / 1e10)
    return {"road_damage": rd, "ride_rms": 1.0, "max_defl_f": 0.01, "max_defl_r": 0.01}, ""


def test_static_constraint_uses_axle_loads_and_cubic_root():
    prob = SuspensionProblem("nonlinear", "sine", 0.1)
    w_f = 9000.0 * G * 2.885 / 5.225
    w_r = 9000.0 * G * 2.340 / 5.225
    x = [2e5, 3e7, 1.5e5, 2e7, 1e4, 1e4]
    d_f, d_r = prob.static_deflections(x)
    assert 2e5 * d_f + 3e7 * d_f**3 == pytest.approx(w_f, rel=1e-12)
    assert 1.5e5 * d_r + 2e7 * d_r**3 == pytest.approx(w_r, rel=1e-12)
    ev = prob.evaluate_outcome(x, {"road_damage": 1.0, "max_defl_f": 0.3, "max_defl_r": 0.1})
    assert ev.constraints["static_front"] == pytest.approx((d_f - 0.1) / 0.1)
    assert ev.constraints["travel_front"] == pytest.approx(0.5)
    assert ev.constraints["travel_rear"] == pytest.approx(-0.5)
    expected = sum(max(0.0, v) for v in ev.constraints.values())
    assert ev.violation == pytest.approx(expected) and not ev.feasible


def test_linear_design_maps_to_k1_k3_with_zero_cubic_terms():
    prob = SuspensionProblem("linear", "bump", 0.2)
    assert prob.names == ("k_sf", "k_sr", "c_sf", "c_sr")
    p = prob.to_params([3e5, 4e5, 6e3, 7e3])
    assert (p["k1"], p["k2"], p["k3"], p["k4"]) == (3e5, 0.0, 4e5, 0.0)
    assert p["road"] == 2 and prob.duration == 5.0


def test_feasible_always_ranks_above_infeasible():
    good = Evaluation(x=[0], road_damage=1e30, constraints={}, violation=0.0)
    bad = Evaluation(x=[0], road_damage=1.0, constraints={}, violation=1e-12)
    worse = Evaluation(x=[0], road_damage=1.0, constraints={}, violation=2.0)
    assert good.fitness() > bad.fitness() > worse.fitness()
    assert good.rank_key() < bad.rank_key() < worse.rank_key()


@pytest.mark.parametrize("kw,needle", [
    (dict(suspension="soft", road="sine", s=0.1), "suspension 'soft' unknown"),
    (dict(suspension="linear", road="gravel", s=0.1), "road 'gravel' unknown"),
    (dict(suspension="linear", road="sine", s=0.0), "s = 0.0 must be"),
    (dict(suspension="linear", road="sine", s=0.1, bounds={"k_sf": (2e6, 1e6)}), "k_sf"),
    (dict(suspension="linear", road="sine", s=0.1, bounds={"k2": (0, 1)}), "not a linear"),
])
def test_bad_problem_definitions_name_the_field(kw, needle):
    with pytest.raises(ProblemError, match=needle):
        SuspensionProblem(**kw)


def test_unreachable_static_limit_is_reported_not_optimised(tmp_path):
    prob = SuspensionProblem("nonlinear", "sine", 0.05)
    d_f, d_r = prob.min_static_deflection()
    w_f = 9000.0 * G * 2.885 / 5.225
    assert d_f == pytest.approx(cubic_spring_deflection(500e3, 1e8, w_f), rel=1e-12)
    assert d_f > 0.05
    ex = AnalyticExecutor(stiffness_cost)
    res = optimize(prob, ex, GASettings(generations=3), out_dir=tmp_path)
    assert res.feasible is False and res.params is None and ex.calls == 0
    assert res.min_static_deflection["front"] == pytest.approx(d_f)
    assert "cannot be met" in res.message
    assert load_result(tmp_path).feasible is False


def test_ga_finds_the_constrained_optimum_of_a_known_problem():
    s = 0.12
    prob = SuspensionProblem("linear", "sine", s)
    w_f, w_r = prob.loads
    res = optimize(prob, AnalyticExecutor(stiffness_cost), GASettings(seed=4))
    assert res.feasible
    # the cheapest feasible design: springs as soft as the static limit allows
    best = res.best_params()
    assert best["k1"] == pytest.approx(w_f / s, rel=2e-3)
    assert best["k3"] == pytest.approx(w_r / s, rel=2e-3)
    assert best["c_sf"] == pytest.approx(2e4, rel=2e-2)
    optimum = stiffness_cost({"k1": w_f / s, "k3": w_r / s, "c_sf": 2e4, "c_sr": 3e4})[0]
    assert res.best_road_damage() == pytest.approx(optimum["road_damage"], rel=1e-4)
    # the pure GA is reported separately and is no better than the refined design
    assert res.road_damage >= res.best_road_damage()
    assert res.refined["accepted"] and res.refined["evaluations"] > 0


def test_same_seed_same_result_other_seed_other_path():
    prob = SuspensionProblem("nonlinear", "bump", 0.2)
    settings = GASettings(generations=15, refine=False, seed=9)
    a = optimize(prob, AnalyticExecutor(stiffness_cost), settings)
    b = optimize(prob, AnalyticExecutor(stiffness_cost), settings)
    c = optimize(prob, AnalyticExecutor(stiffness_cost), GASettings(generations=15,
                                                                    refine=False, seed=10))
    assert a.to_dict() | {"wall_time_s": 0} == b.to_dict() | {"wall_time_s": 0}
    assert a.params != c.params


def test_repeated_designs_are_not_simulated_twice():
    prob = SuspensionProblem("linear", "sine", 0.2)
    ex = AnalyticExecutor(stiffness_cost)
    res = optimize(prob, ex, GASettings(generations=20, refine=False))
    # 21 populations of 20 with 2 elites carried each time: at most 20 + 20 * 18 new designs
    assert ex.calls == res.evaluations <= 20 + 20 * 18


def test_failed_simulations_are_infeasible_and_the_run_goes_on():
    def flaky(p):
        if p["c_sf"] > 4e4:
            return None, "fmi2DoStep failed with status 3 (error). Reason: non-finite state"
        return stiffness_cost(p)

    logs = []
    prob = SuspensionProblem("linear", "sine", 0.2)
    res = optimize(prob, AnalyticExecutor(flaky), GASettings(generations=10, refine=False),
                   log=logs.append)
    assert res.feasible and res.params["c_sf"] <= 4e4
    assert any("simulation failed" in m and "non-finite" in m for m in logs)


def test_resume_after_interruption_equals_the_uninterrupted_run(tmp_path):
    prob = SuspensionProblem("nonlinear", "sine", 0.15)
    settings = GASettings(generations=12, seed=5)
    whole = optimize(prob, AnalyticExecutor(stiffness_cost), settings, out_dir=tmp_path / "a")
    ex = AnalyticExecutor(stiffness_cost)
    with pytest.raises(KeyboardInterrupt):
        optimize(prob, ex, settings, out_dir=tmp_path / "b", stop_after=5)
    assert (tmp_path / "b" / CHECKPOINT).exists() and not (tmp_path / "b" / "result.json").exists()
    first_calls = ex.calls
    resumed = optimize(prob, ex, settings, out_dir=tmp_path / "b")
    assert not (tmp_path / "b" / CHECKPOINT).exists()
    a, b = whole.to_dict(), resumed.to_dict()
    a.pop("wall_time_s"), b.pop("wall_time_s")
    assert a == b
    # the resumed part simulated only what the interrupted part had not
    assert ex.calls - first_calls < whole.evaluations + whole.refined["evaluations"]


def test_checkpoint_of_another_run_is_refused(tmp_path):
    prob = SuspensionProblem("linear", "sine", 0.15)
    with pytest.raises(KeyboardInterrupt):
        optimize(prob, AnalyticExecutor(stiffness_cost), GASettings(generations=5),
                 out_dir=tmp_path, stop_after=2)
    other = SuspensionProblem("linear", "sine", 0.16)
    with pytest.raises(ValueError, match="different run"):
        optimize(other, AnalyticExecutor(stiffness_cost), GASettings(generations=5),
                 out_dir=tmp_path)


def test_stall_stops_early():
    prob = SuspensionProblem("linear", "sine", 0.2)
    flat = AnalyticExecutor(lambda p: ({"road_damage": 5e12, "ride_rms": 1, "max_defl_f": 0,
                                        "max_defl_r": 0}, ""))
    res = optimize(prob, flat, GASettings(generations=100, stall_generations=5, refine=False))
    assert res.generations_run == 6 and "stalled" in res.message
    assert math.isclose(res.road_damage, 5e12)


def test_s_grid_parsing():
    from halftruck.sweep import parse_s_grid

    assert parse_s_grid("0.05:0.23:0.02") == pytest.approx(np.arange(0.05, 0.2301, 0.02))
    assert len(parse_s_grid("0.05:0.23:0.02")) == 10
    assert parse_s_grid("0.1, 0.2") == [0.1, 0.2]
    for bad in ("0.1:0.2:0", "-0.1", "a:b:c", ""):
        with pytest.raises(ValueError):
            parse_s_grid(bad)
