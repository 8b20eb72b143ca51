"""Realisations of random roads, confidence intervals, modes and the rankings drawn from them."""

import math
import random

import numpy as np
import pytest

from analytic import AnalyticExecutor
from halftruck.core.modes import ModeError, mode_of, with_mode
from halftruck.model.realizations import (DEFAULT_REALIZATIONS, POOLING, against_exact, excluded,
                                          interval, realizations, run_realizations, seeds,
                                          separated, summarize)
from halftruck.model.road_spec import parse_roads
from halftruck.reports.speeds import report
from halftruck.studies.speeds import run_speed_study


def test_interval_is_the_student_t_interval_of_the_mean():
    values = [1.0, 2.0, 4.0, 7.0]
    got = interval(values)
    mean, s = np.mean(values), np.std(values, ddof=1)
    t3 = 3.182446305284263  # Student's t, 97.5 %, 3 degrees of freedom (tables)
    assert got["mean"] == pytest.approx(mean, rel=1e-15) and got["realizations"] == 4
    # A non-negative figure's interval is the t interval intersected with [0, inf) (the t
    # interval's lower end is -0.71 here; dc44070 kept it below zero).
    assert mean - t3 * s / 2 < 0.0
    assert got["ci95"] == pytest.approx([0.0, mean + t3 * s / 2], rel=1e-9)
    assert interval(values, signed=True)["ci95"] == pytest.approx(
        [mean - t3 * s / 2, mean + t3 * s / 2], rel=1e-9)
    assert interval([3.0]) == {"mean": 3.0, "ci95": None, "realizations": 1, "pooled": "mean"}


def test_the_interval_covers_the_true_mean_95_times_in_100():
    rng = random.Random(5)
    hits = sum(lo <= 0.0 <= hi for lo, hi in
               (interval([rng.gauss(0, 1) for _ in range(8)], signed=True)["ci95"]
                for _ in range(4000)))
    assert 0.94 < hits / 4000 < 0.96


def _short_records(rng, sigma, k, dof):
    """``k`` realisations' r.m.s. values of a Gaussian signal of standard deviation ``sigma``,
    each from a record with ``dof`` degrees of freedom (``B_e L`` of a short narrow-band
    record): its variance estimate is ``sigma^2 chi2(dof) / dof``."""
    return list(sigma * np.sqrt(rng.chisquare(dof, size=k) / dof))


def test_rms_figures_pool_their_variances_and_cover_the_true_value():
    # Six degrees of freedom per record: the Table 3 truck's 500 m at 80 km/h has B_e L = 1.2,
    # so the scatter of one realisation's variance is larger still than here.
    rng = np.random.default_rng(26)
    sigma, k, trials = 0.07, 64, 3000
    pooled_hits = naive_hits = 0
    for _ in range(trials):
        values = _short_records(rng, sigma, k, 6)
        got = interval(values, "rms")
        assert got["mean"] == pytest.approx(math.sqrt(np.mean(np.square(values))), rel=1e-12)
        pooled_hits += got["ci95"][0] <= sigma <= got["ci95"][1]
        naive = interval(values)  # the mean of standard deviations, as before
        naive_hits += naive["ci95"][0] <= sigma <= naive["ci95"][1]
    # Binomial standard error of a 95 % coverage over 3000 trials: 0.4 %.
    assert 0.935 <= pooled_hits / trials <= 0.965
    # The mean of standard deviations is biased low by Jensen's inequality (E sqrt(chi2_6 / 6)
    # = 0.959, 4 % low against a half-width of 7 %): its interval misses the truth one time in
    # five, and more often the more realisations it has.
    assert naive_hits / trials < 0.85


def test_every_kind_pools_by_its_own_power():
    values = [1.0, 2.0, 4.0]
    assert interval(values, "mean")["mean"] == pytest.approx(7.0 / 3.0)
    assert interval(values, "rms")["mean"] == pytest.approx(math.sqrt(21.0 / 3.0))
    assert interval(values, "dose")["mean"] == pytest.approx((273.0 / 3.0) ** 0.25)
    peak = interval(values, "max")
    assert peak["mean"] == pytest.approx(7.0 / 3.0) and peak["largest"] == 4.0
    lo, hi = interval(values, "rms")["ci95"]
    m2 = interval([v * v for v in values])["ci95"]
    assert [lo, hi] == pytest.approx([math.sqrt(max(m2[0], 0.0)), math.sqrt(m2[1])])
    assert POOLING["dlc_f"] == "rms" and POOLING["road_damage"] == "mean"
    assert POOLING["mtvv"] == "max" and POOLING["vdv_w"] == "dose"
    summary = summarize([({"dlc_f": 0.03, "mtvv": 1.0}, ""), ({"dlc_f": 0.04, "mtvv": 3.0}, "")])[0]
    assert summary["dlc_f"]["mean"] == pytest.approx(0.035355339, rel=1e-8)
    assert summary["mtvv"]["largest"] == 3.0


def test_the_exact_value_is_set_beside_the_estimate_and_an_excluding_interval_named():
    summary = {"dlc_f": {"mean": 0.05, "ci95": [0.048, 0.052]},
               "dlc_r": {"mean": 0.066, "ci95": [0.06, 0.07]},
               "mtvv": {"mean": 1.0, "ci95": [0.9, 1.1]}}
    got = against_exact(summary, {"dlc_f": 0.0618, "dlc_r": 0.0664, "mtvv": 1.0})
    assert set(got) == {"dlc_f", "dlc_r"}  # a maximum has no stationary exact value
    assert got["dlc_f"]["relative"] == pytest.approx(0.05 / 0.0618 - 1.0)
    assert excluded(got) == ["dlc_f"] and got["dlc_r"]["inside"]


def test_seeds_are_consecutive_on_random_roads_and_fresh_ones_follow():
    iso = {"road": 4, "road_seed": 10}
    assert seeds(iso, 4) == [10, 11, 12, 13] and seeds(iso, 3, skip=4) == [14, 15, 16]
    assert seeds({"road": 2, "road_seed": 10}, 4) == [10]  # the bump: one realisation
    assert [p["road_seed"] for p in realizations({"road": 3}, 2)] == [1, 2]


def test_a_failed_realisation_fails_the_summary():
    ok = ({"dlc_f": 0.1}, "")
    assert summarize([ok, ok])[0]["dlc_f"]["mean"] == pytest.approx(0.1)
    assert summarize([ok, (None, "diverged")]) == (None, "diverged")


def test_separated_means_non_overlapping_intervals():
    a = {"mean": 1.0, "ci95": [0.9, 1.1]}
    assert separated(a, {"mean": 1.3, "ci95": [1.2, 1.4]})
    assert not separated(a, {"mean": 1.15, "ci95": [1.05, 1.25]})


def test_modes_have_one_home_and_contradictions_are_refused():
    assert mode_of({}) == "paper" and mode_of({"gravity": True}) == "preloaded"
    assert with_mode({}, None)["gravity"] is True  # the default is the loaded truck
    assert with_mode({"gravity": False}, None)["gravity"] is False  # a given gravity decides
    assert with_mode({"k1": 1.0}, "paper") == {"k1": 1.0, "gravity": False}
    with pytest.raises(ModeError, match="--mode paper contradicts gravity = true"):
        with_mode({"gravity": True}, "paper", explicit={"gravity": True})
    with pytest.raises(ModeError, match="unknown"):
        with_mode({}, "loaded")


def _seeded(p):
    """A speed study stand-in: DLC grows with speed plus a road term fixed by the seed."""
    noise = random.Random(p["road_seed"]).gauss(0.0, 1.0)
    ind = {n: 1.0 for n in ("road_damage", "road_stress_f", "liftoff_f", "liftoff_r",
                            "ride_rms_w", "vdv_w", "mtvv", "crest_factor_w", "max_defl_f",
                            "max_defl_r", "dlc_f", "dlc_r")}
    slope = p["_slope"]
    ind.update(road_stress_r=1.0 + slope * p["V"] + 0.01 * noise, ride_rms_w=0.2 + 0.01 * noise)
    return ind, ""


@pytest.mark.parametrize("slope,significant", [(1e-2, True), (1e-6, False)])
def test_the_speed_report_names_a_worst_speed_only_where_the_intervals_separate(slope,
                                                                                 significant):
    ex = AnalyticExecutor(_seeded)
    study = run_speed_study(ex, {"_slope": slope}, parse_roads("iso:C"), [40.0, 80.0],
                            length=100.0, realizations_per_point=16)
    assert ex.calls == 2 * 16
    worst = study.points[1].indices["road_stress_r"]
    assert worst["realizations"] == 16
    text = report(study)
    line = next(l for l in text.splitlines() if l.startswith("- iso:C"))
    if significant:
        assert "loads the road most at 80 km/h" in line
    else:
        assert "no speed stands out" in line and "not significantly higher" in line
    # Common random numbers: both speeds saw the same 16 seeds, so the comfort term (the seed's
    # noise only) is identical at both speeds.
    assert study.points[0].indices["ride_rms_w"] == study.points[1].indices["ride_rms_w"]


def test_an_optimum_on_a_random_road_is_judged_on_fresh_realisations():
    from halftruck.optim.ga import GASettings
    from halftruck.studies.optimize import optimize
    from halftruck.optim.problem import SuspensionProblem

    seen = set()

    def cost(p):
        seen.add(p["road_seed"])
        rd = 1e13 * (1 + p["k1"] / 1e6) * (1 + 0.1 * random.Random(p["road_seed"]).gauss(0, 1))
        return {"road_damage": rd, "ride_rms": 1.0, "max_defl_f": 0.01, "max_defl_r": 0.01}, ""

    prob = SuspensionProblem("linear", "iso:C", 0.2, realizations=4)
    res = optimize(prob, AnalyticExecutor(cost), GASettings(generations=3, refine=False))
    fresh = res.fresh_realizations["road_damage"]
    assert fresh["realizations"] == DEFAULT_REALIZATIONS
    assert seen == set(range(1, 5 + DEFAULT_REALIZATIONS))  # 1-4 to optimise, 5-132 fresh
    k1 = res.design.params["k1"]
    expected = np.mean([1e13 * (1 + k1 / 1e6) * (1 + 0.1 * random.Random(s).gauss(0, 1))
                        for s in range(5, 5 + DEFAULT_REALIZATIONS)])
    assert fresh["mean"] == pytest.approx(expected, rel=1e-12)
    # The design's own figure is the mean over its 4 common realisations.
    mean4 = np.mean([1e13 * (1 + k1 / 1e6) * (1 + 0.1 * random.Random(s).gauss(0, 1))
                     for s in range(1, 5)])
    assert res.design.road_damage == pytest.approx(mean4, rel=1e-12)
    assert res.to_dict()["problem"]["realizations"] == 4 and res.mode == "paper"


def test_run_realizations_batches_every_run_once():
    ex = AnalyticExecutor(lambda p: ({"x": float(p["road_seed"])}, ""))
    out = run_realizations(ex, [{"road": 4, "road_seed": 1}, {"road": 2}], 1.0, 3)
    assert ex.batches == 1 and ex.calls == 4
    assert out[0][0]["x"]["mean"] == 2.0 and out[1][0]["x"]["ci95"] is None
    assert math.isclose(out[0][0]["x"]["ci95"][1] - 2.0, 4.302652729911275 * 1 / math.sqrt(3))
