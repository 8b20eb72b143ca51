"""Fronts, their check and the sensitivity study on closed-form stand-ins for the FMU.

The two-objective stand-in has a known front: with a = (c_sf - 5e3) / 55e3 in [0, 1] and a
penalty P >= 0 that vanishes only at one value of every other variable,
road damage = 1e13 (1 + a^2 + P) and a_w = 1 + (1 - a)^2 + P, so every design has
sqrt(RD / 1e13 - 1) + sqrt(a_w - 1) >= 1, with equality exactly on the front.
"""

import math

import numpy as np
import pytest

from analytic import AnalyticExecutor
from halftruck.optim.front import (dominates, epsilon_gap, frozen_scale, hypervolume, knee_index,
                                   non_dominated)
from halftruck.studies.front_verify import check_front, verification_levels
from halftruck.optim.ga import GASettings
from halftruck.optim.objectives import OBJECTIVES, parse_objectives
from halftruck.optim.nsga import ParetoSettings, reference_partitions
from halftruck.records.front import ParetoResult
from halftruck.studies.pareto import pareto_front
from halftruck.optim.pareto_problem import ParetoProblem
from halftruck.reports.pareto_report import front_csv, report, tradeoffs
from halftruck.optim.problem import ProblemError, SuspensionProblem
from halftruck.storage.run_folder import CHECKPOINT
from halftruck.studies.sensitivity import (SensitivityError, check_ranges, default_ranges,
                                           gd_of_class, run_sensitivity)
from halftruck_phys.parameters import TABLE4_NONLINEAR, defaults
from halftruck.records.serial import clock_free

SMALL_SINGLE = GASettings(population=8, generations=4, refine=False)


def trade_off(p):
    a = (p["c_sf"] - 5e3) / 55e3
    pen = ((p["k1"] - 5e5) / 1e6) ** 2 + ((p["k3"] - 5e5) / 1e6) ** 2 + \
        ((p["c_sr"] - 3e4) / 55e3) ** 2
    return {"road_damage": 1e13 * (1 + a * a + pen), "ride_rms_w": 1 + (1 - a) ** 2 + pen,
            "max_defl_f": 0.01, "max_defl_r": 0.01}, ""


def distance_sum(objectives):
    return (math.sqrt(objectives["road_damage"] / 1e13 - 1)
            + math.sqrt(objectives["ride_rms_w"] - 1))


def problem(objectives=("road_damage", "ride_rms_w")):
    return ParetoProblem(SuspensionProblem("linear", "sine", 0.15), objectives)


@pytest.fixture(scope="module")
def front():
    return pareto_front(problem(), AnalyticExecutor(trade_off),
                        ParetoSettings(population=32, generations=60, seed=4),
                        single_settings=SMALL_SINGLE)


# -- objectives -------------------------------------------------------------------------------
def test_objectives_from_indices_follow_their_definitions():
    ind = {"road_damage": 2e13, "road_stress_f": 1.02, "road_stress_r": 1.05,
           "ride_rms_w": 0.3, "vdv_w": 0.9, "max_defl_f": 0.04, "max_defl_r": 0.07,
           "dlc_f": 0.08, "dlc_r": 0.06}
    got = {n: o.value(ind) for n, o in OBJECTIVES.items()}
    assert got == pytest.approx({"road_damage": 2e13, "road_stress": 0.05, "ride_rms_w": 0.3,
                                 "vdv_w": 0.9, "travel": 0.07, "dlc": 0.08})
    assert OBJECTIVES["road_damage"].scaled(1e13) == pytest.approx(13.0)
    assert math.isnan(OBJECTIVES["travel"].value({}))


@pytest.mark.parametrize("text,needle", [("road_damage", "1 given"), ("a,b", "'a' unknown"),
                                         ("dlc,dlc", "twice"),
                                         ("road_damage,dlc,travel,vdv_w", "4 given")])
def test_bad_objective_lists_name_what_is_allowed(text, needle):
    with pytest.raises(ValueError, match=needle):
        parse_objectives(text)
    with pytest.raises(ProblemError, match=needle):
        problem(text)


# -- pure front functions ---------------------------------------------------------------------
def test_non_dominated_and_dominates_on_a_known_set():
    pts = [[1, 5], [2, 2], [3, 3], [5, 1], [2, 2.5], [1, 5]]
    assert list(non_dominated(pts)) == [0, 1, 3, 5]
    assert dominates([2, 2], [3, 3]) and not dominates([1, 5], [5, 1])
    assert not dominates([1, 5], [1, 5])


def test_hypervolume_of_rectangles_in_closed_form():
    ideal, nadir = [0.0, 0.0], [1.0, 1.0]
    assert hypervolume([[0.5, 0.5]], ideal, nadir) == pytest.approx(0.6 * 0.6)
    # two points: union of two rectangles up to (1.1, 1.1)
    hv = hypervolume([[0.0, 1.0], [1.0, 0.0]], ideal, nadir)
    assert hv == pytest.approx(2 * 1.1 * 0.1 - 0.01)
    assert hypervolume([[2.0, 0.0]], ideal, nadir) == 0.0  # beyond the reference point
    ideal, nadir = frozen_scale([[1.0, 3.0], [1.0, 5.0]])
    assert ideal == [1.0, 3.0] and nadir == [2.0, 5.0]  # no spread: a span of 1


def test_knee_of_a_quarter_circle_is_at_45_degrees():
    t = np.linspace(0, math.pi / 2, 91)
    pts = np.c_[1 - np.cos(t), 1 - np.sin(t)]  # convex front, farthest from x + y = 1 at 45
    assert knee_index(pts) == 45
    # an L-shaped front: the corner is the knee
    assert knee_index([[0, 1], [0.5, 0.9], [0.1, 0.1], [1, 0]]) == 2


def test_knee_of_a_three_objective_simplex_corner():
    pts = [[1, 0, 0], [0, 1, 0], [0, 0, 1], [0.2, 0.2, 0.2], [0.5, 0.5, 0.1]]
    assert knee_index(pts) == 3


def test_epsilon_gap_is_the_worst_ratio_to_the_nearest_front_point():
    front = [[1.0, 4.0], [2.0, 2.0]]
    assert epsilon_gap([2.0, 2.0], front) == pytest.approx(0.0)
    assert epsilon_gap([1.9, 2.0], front) == pytest.approx(2.0 / 1.9 - 1)
    assert epsilon_gap([3.0, 3.0], front) == pytest.approx(2.0 / 3.0 - 1)  # front better


def test_reference_directions_never_outnumber_the_population():
    assert reference_partitions(64, 3) == 9  # 55 directions; 10 would give 66
    assert reference_partitions(15, 3) == 4  # exactly 15
    assert math.comb(reference_partitions(100, 2) + 1, 1) <= 100


# -- the search -------------------------------------------------------------------------------
def test_front_lies_on_the_known_front_and_spans_it(front):
    assert len(front.front) >= 20
    sums = [distance_sum(p.objectives) for p in front.front]
    assert min(sums) >= 1.0 - 1e-9  # nothing beats the true front
    assert max(sums) <= 1.03
    a = [math.sqrt(p.objectives["road_damage"] / 1e13 - 1) for p in front.front]
    assert min(a) < 0.02 and max(a) > 0.98  # both ends of the front reached
    assert all(p.design.feasible for p in front.front)
    hv = [h["hypervolume"] for h in front.history]
    assert all(b >= a_ for a_, b in zip(hv, hv[1:]))  # an archive's hypervolume never falls


def test_front_record_round_trips_and_marks_knee_and_extremes(front):
    again = ParetoResult.from_dict(front.to_dict())
    assert again.to_dict() == front.to_dict()
    v = front.values()
    assert front.extremes["road_damage"] == int(np.argmin(v[:, 0]))
    assert front.extremes["ride_rms_w"] == int(np.argmin(v[:, 1]))
    assert 0 <= front.knee < len(front.front)
    assert list(v[:, 0]) == sorted(v[:, 0])
    assert front.single_objective["design"] is not None
    csv = front_csv(front).splitlines()
    assert len(csv) == len(front.front) + 1 and csv[0].startswith("index,knee,x_k_sf")
    text = report(front)
    assert "knee" in text and f"{len(front.front)} front designs" in text


def test_tradeoffs_read_the_front(front):
    v = front.values()
    t = [r for r in tradeoffs(front) if r["budget"] == "road_damage" and r["relaxation"] == 0.5]
    lo = v[:, 0].min()
    best = v[v[:, 0] <= 1.5 * lo, 1].min()
    assert t[0]["target_best"] == pytest.approx(best)
    assert t[0]["target_at_budget_min"] == pytest.approx(v[np.argmin(v[:, 0]), 1])


def test_same_seed_same_front_other_seed_other_front():
    settings = ParetoSettings(population=12, generations=5, seed=2)
    a = pareto_front(problem(), AnalyticExecutor(trade_off), settings, single_settings=False)
    b = pareto_front(problem(), AnalyticExecutor(trade_off), settings, single_settings=False)
    c = pareto_front(problem(), AnalyticExecutor(trade_off),
                     ParetoSettings(population=12, generations=5, seed=3), single_settings=False)
    strip = lambda r: clock_free(r.to_dict())  # noqa: E731
    assert strip(a) == strip(b) and strip(a) != strip(c)


def test_resume_after_interruption_equals_the_uninterrupted_run(tmp_path):
    settings = ParetoSettings(population=12, generations=8, seed=6)
    whole = pareto_front(problem(), AnalyticExecutor(trade_off), settings,
                         out_dir=tmp_path / "a", single_settings=SMALL_SINGLE)
    ex = AnalyticExecutor(trade_off)
    with pytest.raises(KeyboardInterrupt):
        pareto_front(problem(), ex, settings, out_dir=tmp_path / "b", stop_after=3,
                     single_settings=SMALL_SINGLE)
    assert (tmp_path / "b" / CHECKPOINT).exists() and not (tmp_path / "b" / "front.json").exists()
    resumed = pareto_front(problem(), ex, settings, out_dir=tmp_path / "b",
                           single_settings=SMALL_SINGLE)
    assert clock_free(whole.to_dict()) == clock_free(resumed.to_dict())
    for name in ("front.csv", "report.md", "hypervolume.png", "front_road_damage_ride_rms_w.png"):
        assert (tmp_path / "b" / name).is_file()
    # the resumed part simulated exactly what the interrupted part had not
    assert ex.calls == whole.evaluations + _single_evaluations(tmp_path / "a")


def _single_evaluations(folder):
    import json

    d = json.loads((folder / "single_objective" / "result.json").read_text())
    return d["ga"]["evaluations"] + (d["refinement"] or {}).get("evaluations", 0)


def test_infeasible_designs_never_reach_the_front():
    # s = 0.05 m needs k_sf >= 790 kN/m: half the box violates the static limit
    prob = ParetoProblem(SuspensionProblem("linear", "sine", 0.05), "road_damage,ride_rms_w")
    res = pareto_front(prob, AnalyticExecutor(trade_off),
                       ParetoSettings(population=16, generations=10, seed=1),
                       single_settings=False)
    assert res.front and all(p.design.feasible for p in res.front)
    assert all(p.design.static_deflection["front"] <= 0.05 for p in res.front)


def test_failed_runs_are_infeasible_and_never_on_the_front():
    def sometimes_fails(p):
        if p["c_sr"] > 4e4:
            return None, "FMU error: boom"
        return trade_off(p)

    res = pareto_front(problem(), AnalyticExecutor(sometimes_fails),
                       ParetoSettings(population=16, generations=6, seed=1),
                       single_settings=False)
    assert res.front and all(not p.design.error for p in res.front)


def test_three_objectives_run_nsga3():
    def three(p):
        ind, _ = trade_off(p)
        ind["max_defl_f"] = ind["max_defl_r"] = 0.01 + (p["k1"] - 1e5) / 1e8
        return ind, ""

    prob = problem(("road_damage", "ride_rms_w", "travel"))
    res = pareto_front(prob, AnalyticExecutor(three), ParetoSettings(population=15,
                                                                     generations=4, seed=1),
                       single_settings=False)
    assert res.settings["algorithm"] == "nsga3" and res.front
    assert set(res.extremes) == {"road_damage", "ride_rms_w", "travel"}


# -- verify-front -----------------------------------------------------------------------------
def test_verification_levels_spread_and_skip_the_bounded_corner():
    t = np.linspace(0, 1, 50)
    pts = np.c_[t, 1 - t]
    lv = verification_levels(pts, 6)
    assert len(lv) == 6 and lv[0] == 0 and 49 not in lv  # row 49 minimises objective 1
    assert min(np.diff(lv)) >= 5


def test_verify_front_passes_a_sound_front_and_fails_a_short_one(front):
    kw = dict(levels=5, popsize=10, maxiter=30, log=lambda m: None)
    ok = check_front(front, AnalyticExecutor(trade_off), **kw)
    assert ok["passed"] and ok["largest_epsilon_pct"] <= 1.0
    # the same front with every road damage 5 % too high: DE must find it short
    worse = ParetoResult.from_dict(front.to_dict())
    for p in worse.front:
        p.objectives["road_damage"] *= 1.05
    bad = check_front(worse, AnalyticExecutor(trade_off), **kw)
    assert not bad["passed"] and bad["largest_epsilon_pct"] > 1.0


# -- sensitivity ------------------------------------------------------------------------------
def additive(p):
    """road damage additive in m_s and k_tf (coefficients 4 and 2 per unit of relative change)."""
    rd = 4.0 * p["m_s"] / 9000.0 + 2.0 * p["k_tf"] / 101115.0
    return {"road_damage": rd, "dlc_f": 0.1, "dlc_r": 0.1, "ride_rms_w": 0.2 + 0 * rd}, ""


def test_sobol_and_morris_recover_an_additive_model():
    ranges = {"m_s": (6750.0, 11250.0), "k_tf": (0.7 * 101115.0, 1.3 * 101115.0),
              "c_sf": (500.0, 1500.0)}
    res = run_sensitivity(AnalyticExecutor(additive), TABLE4_NONLINEAR, ranges=ranges,
                          outputs=("road_damage",), n=256, trajectories=20, duration=1.0,
                          seed=3)
    # Var of 4 u (u uniform on a width 0.5) and 2 u (width 0.6): 4.0 / 12 and 1.44 / 12
    exact = {"m_s": 4.0 / 5.44, "k_tf": 1.44 / 5.44, "c_sf": 0.0}
    s = res.sobol["2N"]["road_damage"]
    for f, v in exact.items():
        assert s[f]["S1"] == pytest.approx(v, abs=max(0.03, 2 * s[f]["S1_conf"]))
        assert s[f]["ST"] == pytest.approx(v, abs=max(0.03, 2 * s[f]["ST_conf"]))
    assert res.ranking["road_damage"] == ["m_s", "k_tf", "c_sf"]
    assert res.sobol["runs"] == 2 * 256 * (3 + 2) and "N" in res.sobol
    m = res.morris["road_damage"]  # elementary effects of a linear model: coefficient x width
    assert m["m_s"]["mu_star"] == pytest.approx(4.0 * 0.5, rel=1e-9)
    assert m["k_tf"]["mu_star"] == pytest.approx(2.0 * 0.6, rel=1e-9)
    assert m["c_sf"]["mu_star"] == pytest.approx(0.0, abs=1e-12)


def test_default_ranges_follow_the_design_and_the_road():
    p = {**defaults(), **TABLE4_NONLINEAR, "road": 4, "iso_class": 3, "V": 80 / 3.6}
    r = default_ranges(p)
    assert r["k1"] == pytest.approx((0.5 * 66824.4, 1.5 * 66824.4))
    assert r["V"] == pytest.approx((60 / 3.6, 100 / 3.6))
    assert r["iso_class"] == (2.0, 4.0)
    lin = default_ranges({**p, "k2": 0.0, "k4": 0.0, "road": 1})
    assert "k2" not in lin and "iso_class" not in lin  # nothing to scale; not an ISO road
    assert gd_of_class(3.0) == pytest.approx(256e-6)  # ISO 8608 Table 1, class C
    assert gd_of_class(2.5) == pytest.approx(math.sqrt(64e-6 * 256e-6))


@pytest.mark.parametrize("ranges,needle", [
    ({"k9": (1, 2)}, "'k9' is not a real FMU parameter"),
    ({"k1": (2.0, 1.0)}, "low < high"),
    ({"k1": "12"}, "two numbers"),
    ({"V": (10.0, 100.0)}, "V = 100.0 is outside"),
    ({"iso_class": (0.5, 3.0)}, "in \\[1, 8\\]"),
    ({}, "no factor"),
])
def test_bad_ranges_name_the_field(ranges, needle):
    with pytest.raises(SensitivityError, match=needle):
        check_ranges(ranges, {**defaults(), "road": 4})


def test_iso_class_varies_only_on_an_iso_road():
    with pytest.raises(SensitivityError, match="only on an ISO 8608 road"):
        check_ranges({"iso_class": (2.0, 4.0)}, {**defaults(), "road": 1})


def test_road_friendly_front_of_the_study_vehicle_is_empty_and_says_so():
    # the study's 101 kN/m tyres leave Annex II's damping out of reach (docs/model.md)
    base = SuspensionProblem("linear", "sine", 0.15, road_friendly=True)
    res = pareto_front(ParetoProblem(base, "road_damage,ride_rms_w"), AnalyticExecutor(trade_off),
                       ParetoSettings(population=8, generations=3, seed=1),
                       single_settings=False)
    assert res.front == [] and res.knee is None and "no feasible design" in res.message
    assert "there is no front" in report(res)
    assert res.history[-1]["hypervolume"] is None


def test_sensitivity_on_a_random_road_averages_common_realisations_and_reports_the_noise():
    # Output = the factor's effect + a road term that depends on the seed only: with K common
    # realisations every sample carries the same noise mean, so the indices are the factor's
    # and the reported noise share is var(noise) / K over the variance of the sample means.
    import random

    noise = {s: random.Random(s).gauss(0.0, 1.0) for s in range(1, 200)}

    def noisy(p):
        return {"road_damage": 1e13 * (10.0 + 4.0 * (p["m_s"] / 9000.0) + 0.5 * noise[
            p["road_seed"]]), "max_defl_f": 0.0, "max_defl_r": 0.0}, ""

    base = {**TABLE4_NONLINEAR, "road": 4, "iso_class": 3}
    res = run_sensitivity(AnalyticExecutor(noisy), base, ranges={"m_s": (9000.0, 13500.0),
                          "c_sf": (500.0, 1500.0)}, outputs=("road_damage",), n=64,
                          methods=("sobol",), duration=1.0, seed=2, realizations_per_sample=4)
    assert res.realizations == 4 and res.sobol["runs"] == 4 * 2 * 64 * 4
    s = res.sobol["2N"]["road_damage"]
    assert s["m_s"]["S1"] == pytest.approx(1.0, abs=0.05) and abs(s["c_sf"]["ST"]) < 0.02
    # Within-sample scatter of 0.5 x noise of seeds 1-4, over K = 4; samples vary by 4 x U(1, 1.5).
    within = np.var([0.5e13 * noise[i] for i in range(1, 5)], ddof=1) / 4
    between = (1e13 * 4.0 * 0.5) ** 2 / 12  # 4e13 x U(1, 1.5)
    assert res.noise_share["road_damage"] == pytest.approx(within / between, rel=0.2)
    d = res.design["road_damage"]
    assert d["realizations"] == 128 and d["ci95"][0] < d["mean"] < d["ci95"][1]
    expected = np.mean([1e13 * (14.0 + 0.5 * noise[s]) for s in range(1, 129)])
    assert d["mean"] == pytest.approx(expected, rel=1e-12)
