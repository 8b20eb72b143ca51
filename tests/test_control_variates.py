"""Control-variate estimates (halftruck.model.realizations.control_variate, summarize with the
linear twin) and the stationary start's plan (halftruck.model.record_plan)."""

import math

import numpy as np
import pytest

from halftruck.model.realizations import control_variate, realizations, summarize
from halftruck.model.record_plan import (ASSUMED_REDUCTION, LEAD_IN_STEP, MIN_LENGTH,
                                         OWN_TWIN_RECORD, SETTLE_TIME, plan_record,
                                         planned_lead_in, slowest_decay)
from halftruck.model.spectral import spectral_figures
from halftruck_phys.parameters import TABLE3_LINEAR, TABLE4_NONLINEAR
from model_runs import run_model

ISO_C_80 = {"road": 4, "iso_class": 3, "V": 80 / 3.6, "gravity": True}


@pytest.mark.parametrize("k,kind", [(8, "mean"), (32, "mean"), (8, "rms"), (4, "mean")])
def test_the_interval_covers_the_true_mean_95_times_in_100(k, kind):
    # x depends on the control y nonlinearly and with noise of its own; y is skewed with a
    # known mean. The truth E[x] (or sqrt(E[x^2]) for an r.m.s. figure) is known in closed form.
    rng = np.random.default_rng(11)
    trials, hits = 4000, 0
    estimates = []
    for _ in range(trials):
        y = rng.gamma(4.0, 0.5, size=k)  # E[y] = 2
        x = 1.0 + 0.9 * y + 0.05 * y**2 + rng.normal(0.0, 0.3, size=k)
        if kind == "rms":  # the figure is the r.m.s. sqrt(E[v]) of v = x and w = y as powers
            found = control_variate(list(np.sqrt(x.clip(0))), list(np.sqrt(y)), math.sqrt(2.0),
                                    "rms")
            truth = math.sqrt(1.0 + 0.9 * 2.0 + 0.05 * (4.0 * 0.25 + 4.0))
        else:
            found = control_variate(list(x), list(y), 2.0, "mean")
            truth = 1.0 + 0.9 * 2.0 + 0.05 * (4.0 * 0.25 + 4.0)  # E[y^2] = var + mean^2
        lo, hi = found["ci95"]
        hits += lo <= truth <= hi
        estimates.append(found["mean"])
    assert 0.935 <= hits / trials <= 0.965, hits / trials
    # Unbiased (to well inside the estimates' scatter over the trials).
    assert np.mean(estimates) == pytest.approx(truth, abs=4 * np.std(estimates) / math.sqrt(trials)
                                               + 0.002 * truth)


def test_the_control_variate_removes_the_controls_share_of_the_variance():
    # rho = 0.95: the residual variance is 1 - rho^2 ~ 0.1 of the plain mean's.
    rng = np.random.default_rng(3)
    y = rng.normal(5.0, 1.0, size=4000)
    x = 5.0 + 0.95 * (y - 5.0) + math.sqrt(1 - 0.95**2) * rng.normal(size=4000)
    found = control_variate(list(x), list(y), 5.0)
    assert found["variance_reduction"] == pytest.approx(1.0 / (1.0 - 0.95**2), rel=0.08)
    assert found["beta"] == pytest.approx(0.95, abs=0.02)
    assert found["plain"]["mean"] == pytest.approx(float(np.mean(x)))


def test_few_realisations_take_the_difference_estimator():
    found = control_variate([1.0, 2.0, 4.0], [1.5, 2.5, 4.0], 3.0)
    assert found["beta"] == 1.0
    assert found["mean"] == pytest.approx(3.0 + np.mean([-0.5, -0.5, 0.0]))


def _outcomes(params, k, t_end):
    runs = realizations(params, k)
    return [(run_model(p, t_end).indices() | run_model(p, t_end).twin(), "") for p in runs]


def test_a_linear_design_that_keeps_its_tyres_on_the_road_reports_its_exact_figures():
    design = {**TABLE3_LINEAR, **ISO_C_80, "c_sf": 8e3, "c_sr": 8e3, "twin": True}
    plan = plan_record(design, 4)
    assert plan.linear and plan.control_variate and plan.twin_lead_in_m > 0
    params = {**design, **plan.run_params()}
    summary, error = summarize(_outcomes(params, 4, plan.duration), params)
    exact = spectral_figures(design).figures
    assert not error
    for name in ("dlc_f", "dlc_r", "road_damage", "ride_rms_w", "travel_rms_r"):
        assert summary[name]["exact"]
        assert summary[name]["mean"] == pytest.approx(exact[name], rel=1e-5)
        # What the simulated runs measured is the exact value to the twin's sampling.
        assert abs(summary[name]["correction"]) < 1e-3, name
    assert "twin_dlc_f" not in summary


def test_a_nonlinear_designs_estimate_agrees_with_a_long_plain_one():
    # Table 4's cubic springs, 20 kN s/m: 8 short stationary-started realisations with the twin
    # against the plain pooled mean of 48 long ones from rest (other seeds): the two 95 %
    # intervals overlap, and the control variate's is several times narrower.
    design = {**TABLE4_NONLINEAR, **ISO_C_80, "c_sf": 20e3, "c_sr": 20e3, "c_tf": 0.0,
              "c_tr": 0.0}
    plan = plan_record(design, 8, length=600.0)
    params = {**design, **plan.run_params()}
    cv, _ = summarize(_outcomes(params, 8, plan.duration), params)
    tau = slowest_decay(design)[0]
    long = {**design, "lead_in": planned_lead_in(tau, design["V"]), "road_seed": 1000}
    t_long = long["lead_in"] / design["V"] + 3000.0 / design["V"]
    plain, _ = summarize([(run_model(p, t_long).indices(), "") for p in realizations(long, 48)])
    for name in ("dlc_f", "dlc_r", "road_damage", "travel_rms_f"):
        a, b = cv[name]["ci95"], plain[name]["ci95"]
        assert a[0] <= b[1] and b[0] <= a[1], (name, a, b)
        assert cv[name]["variance_reduction"] > 3.0, name


def test_the_stationary_start_leaves_less_bias_than_the_plan_assumes():
    # The strongly nonlinear design of the issue (Table 4 springs, 5 kN s/m, a 70-s body mode
    # at 0.35 % damping): the same record of the same road after the plan's stationary start
    # (the twin 4 T, then the full model 1 T) and after the full model drove all 5 T from rest
    # (its start's share then exp(-10)): their paired difference is the start's bias.
    design = {**TABLE4_NONLINEAR, **ISO_C_80, "c_sf": 5e3, "c_sr": 5e3, "c_tf": 0.0,
              "c_tr": 0.0}
    plan = plan_record(design, 8, length=2000.0)
    assert plan.twin_lead_in_m == planned_lead_in(plan.decay_time_s, design["V"])
    started = {**design, **plan.run_params()}
    driven = {**design, "lead_in": plan.lead_in_m}
    rel = []
    for seed in range(1, 9):
        a = run_model({**started, "road_seed": seed}, plan.duration).indices()
        b = run_model({**driven, "road_seed": seed}, plan.duration).indices()
        rel.append([a[n] ** 2 / b[n] ** 2 - 1.0 for n in ("dlc_f", "dlc_r", "travel_rms_f")])
    rel = np.array(rel)
    bias = np.abs(rel.mean(axis=0))
    sem = rel.std(axis=0, ddof=1) / math.sqrt(len(rel))
    assert 0.0 < plan.start_bias() < 0.005
    assert np.all(bias <= plan.start_bias() + 2.0 * sem), (bias, sem, plan.start_bias())
    assert np.all(np.abs(rel) < 0.05)  # no realisation is far off either


def test_the_plan_hands_the_lead_in_to_the_twin():
    linear = {**TABLE3_LINEAR, **ISO_C_80}
    plain = plan_record(linear, 32, twin=False)
    twin = plan_record(linear, 32)
    assert twin.twin_lead_in_m == plain.lead_in_m  # the twin drives the planned lead-in
    assert twin.full_lead_in_m == math.ceil(SETTLE_TIME * linear["V"] / LEAD_IN_STEP) * LEAD_IN_STEP
    assert twin.linear and twin.start_bias() == 0.0
    assert twin.length_m == math.ceil(OWN_TWIN_RECORD * linear["V"] / 10.0) * 10.0  # 10 s
    assert twin.run_params() == {"lead_in": twin.lead_in_m, "twin_lead_in": twin.twin_lead_in_m,
                                 "twin": True}
    nonlinear = {**TABLE4_NONLINEAR, **ISO_C_80, "c_sf": 5e3, "c_sr": 5e3}
    p_plain = plan_record(nonlinear, 32, twin=False)
    p_twin = plan_record(nonlinear, 32)
    assert not p_twin.linear and p_twin.reduction == ASSUMED_REDUCTION
    assert p_twin.length_m == pytest.approx(max(MIN_LENGTH, p_plain.length_m / ASSUMED_REDUCTION),
                                            abs=100.0)
    assert p_twin.relative_error() == pytest.approx(p_plain.relative_error(), rel=0.1)
    # A given lead-in is the full model's own: no stationary start.
    given = plan_record(nonlinear, 32, lead_in=500.0)
    assert given.twin_lead_in_m == 0.0 and given.run_params()["lead_in"] == 500.0


@pytest.mark.parametrize("design", [
    {**TABLE3_LINEAR, "gravity": True},  # body mode 1.4 % damped
    {**TABLE4_NONLINEAR, "c_sf": 5e3, "c_sr": 5e3, "c_tf": 0.0, "c_tr": 0.0, "gravity": True},
    {"k1": 400e3, "k2": 0.0, "k3": 350e3, "k4": 0.0, "c_sf": 10e3, "c_sr": 10e3},
])
def test_the_twins_expectation_on_its_adapted_grid_is_the_default_grids(design):
    from halftruck.model.realizations import twin_expectations
    from halftruck.model.spectral import linearised_figures

    params = {**design, "road": 4, "iso_class": 3, "V": 80 / 3.6, "road_seed": 9}
    found = twin_expectations(params)
    default = linearised_figures(params).figures
    for name, value in found.items():
        assert value == pytest.approx(default[name], rel=1e-5, abs=1e-12), name
