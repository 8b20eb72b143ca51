"""The record planner: lead-ins from the linearised design's slowest decay, records from the
spectral bandwidths, one plan over an optimiser's box, and the warning of a short lead-in."""

import math

import numpy as np
import pytest

from halftruck.core.modes import with_mode
from halftruck.model.record_plan import (LEAD_IN_STEP, LEAD_IN_TIME_CONSTANTS, MIN_LENGTH,
                                         POOLED_ERROR, RecordPlan, RecordPlanError,
                                         narrowest_bandwidth, plan_over, plan_record,
                                         slowest_decay)
from halftruck.model.spectral import spectral_figures
from halftruck.optim.problem import ProblemError, SuspensionProblem
from halftruck_phys import HalfTruckModel
from halftruck_phys.parameters import TABLE3_LINEAR, defaults

TABLE3 = {**TABLE3_LINEAR, "c_tf": 0.0, "c_tr": 0.0, "road": 4, "V": 80 / 3.6,
          "gravity": True}


def _free_decay_rate(params, t_end=120.0, skip=40.0):
    """The envelope decay rate [1/s] of the body's free vibration in the shipped model (a flat
    road, a pitch and bounce start), fitted to its late peaks, when only the slowest mode is
    left."""
    m = HalfTruckModel()
    m.update({**params, "road": 1, "y_r": 0.0, "y_s0": 0.01, "theta0": 0.004,
              "gravity": False})
    m.initialize(0.0, t_end)
    t = np.arange(0.0, t_end, 0.01)
    y = []
    for ti in t[1:]:
        m.advance(float(ti))
        y.append(m.signals()["y_s"] - 1.2 * m.signals()["theta"])
    y = np.abs(np.array(y))
    t = t[1:]
    peaks = [i for i in range(1, len(y) - 1) if y[i] >= y[i - 1] and y[i] > y[i + 1]
             and t[i] > skip]
    slope = np.polyfit(t[peaks], np.log(y[peaks]), 1)[0]
    return -slope


def test_the_slowest_decay_is_what_the_shipped_model_shows_in_free_vibration():
    tau, f_hz, zeta = slowest_decay(TABLE3)
    assert 0.4 < f_hz < 0.55 and zeta < 0.05  # the study's lightly damped body mode
    # 1 / T = zeta omega_n, the damped frequency being omega_n sqrt(1 - zeta^2)
    assert 1.0 / tau == pytest.approx(2 * math.pi * f_hz * zeta / math.sqrt(1 - zeta**2),
                                      rel=1e-9)
    # the decay of the kernel's own free vibration, long after the faster modes died out
    assert _free_decay_rate(TABLE3) == pytest.approx(1.0 / tau, rel=0.03)


def test_the_lead_in_is_four_decay_times_rounded_up_and_the_record_meets_its_target():
    plan = plan_record(TABLE3, 128, twin=False)  # plain means from rest (with the twin:
    # tests/test_control_variates.py)
    tau = slowest_decay(TABLE3)[0]
    need = LEAD_IN_TIME_CONSTANTS * tau * TABLE3["V"]
    assert need <= plan.lead_in_m < need + LEAD_IN_STEP
    assert plan.lead_in_m % LEAD_IN_STEP == 0
    assert plan.relative_error() <= POOLED_ERROR
    # the record is the shortest (to 100 m) that meets it: from 1 / (4 e^2 K B_e)
    b_e = narrowest_bandwidth(TABLE3)
    assert plan.length_m == pytest.approx(max(MIN_LENGTH, math.ceil(
        1.0 / (4 * POOLED_ERROR**2 * 128 * b_e) / 100) * 100))
    assert plan.duration == pytest.approx((plan.lead_in_m + plan.length_m) / TABLE3["V"])
    assert not plan.warning()
    # the planned bandwidth is the linear design's exact one (the planner's coarser grid of
    # 400 points per decade is within 0.2 % of the default 2000's)
    exact = spectral_figures(TABLE3).bandwidth
    assert b_e == pytest.approx(min(exact[n] for n in ("F_wf", "F_wr", "F_tf", "F_tr")),
                                rel=5e-3)


def test_given_lead_in_and_length_win_and_a_short_lead_in_is_said_in_one_line():
    plan = plan_record(TABLE3, 128, lead_in=100.0, length=500.0)
    assert plan.lead_in_m == 100.0 and plan.length_m == 500.0
    assert plan.lead_in_given and plan.length_given
    warning = plan.warning()
    assert "\n" not in warning and "--lead-in" in warning and "low" in warning
    # the bound: a response building up as 1 - exp(-2 t / T) over the record
    tau, t_l, t = plan.decay_time_s, 100.0 / TABLE3["V"], 500.0 / TABLE3["V"]
    assert plan.start_bias() == pytest.approx(
        tau / (2 * t) * (math.exp(-2 * t_l / tau) - math.exp(-2 * (t_l + t) / tau)))
    with pytest.raises(RecordPlanError, match="exclude"):
        plan_record(TABLE3, 128, length=500.0, duration=10.0)
    with pytest.raises(RecordPlanError, match="--lead-in"):
        plan_record(TABLE3, 128, lead_in=-1.0)


def test_the_study_random_road_has_a_fixed_record_and_no_bandwidth():
    plan = plan_record({**TABLE3, "road": 3}, 16)
    assert plan.bandwidth_per_m is None and plan.relative_error() is None
    assert plan.length_m == 2000.0


def test_a_plan_round_trips_through_json():
    plan = plan_record(TABLE3, 32)
    again = RecordPlan.from_dict(plan.to_dict())
    assert again.to_dict() == plan.to_dict()


def test_an_optimisers_record_covers_the_slowest_design_its_bounds_allow():
    prob = SuspensionProblem("linear", "iso:C", 0.15, base_params=with_mode({"V": 80 / 3.6},
                                                                           None))
    designs = prob.plan_designs()
    assert len(designs) == 16  # every corner of the four variables, stiffness lifted to s
    for d in designs:
        assert max(prob.static_deflections(prob.to_x(d))) <= 0.15 * (1 + 1e-9)
    slowest = max(slowest_decay(d)[0] for d in designs)
    assert prob.record_plan.decay_time_s == slowest
    assert prob.base_params["lead_in"] == prob.record_plan.lead_in_m
    assert prob.duration == pytest.approx(prob.record_plan.duration)
    # a random sample of designs in the box decays no slower than the planned corners
    rng = np.random.default_rng(3)
    for u in rng.random((20, 4)):
        x = prob.from_unit(u)
        if max(prob.static_deflections(x)) <= 0.15:
            assert slowest_decay(prob.to_params(x))[0] <= slowest * (1 + 1e-9)
    # the record is part of the problem's identity and is planned again from it
    again = SuspensionProblem.from_description(prob.describe())
    assert again.describe() == prob.describe()


def test_a_deterministic_road_keeps_the_studys_duration_and_takes_a_given_lead_in():
    prob = SuspensionProblem("linear", "bump", 0.15)
    assert prob.record_plan is None and prob.duration == 5.0
    assert prob.base_params["lead_in"] == 0.0
    lead = SuspensionProblem("linear", "sine", 0.15, lead_in=50.0)
    assert lead.duration == pytest.approx(50.0 / defaults()["V"] + 10.0)
    with pytest.raises(ProblemError, match="exclude"):
        SuspensionProblem("linear", "iso:C", 0.15, length=100.0, duration=1.0)


def test_designs_that_do_not_decay_are_left_out_of_a_plan_over_many():
    slow = {**TABLE3, "k1": 1e-6, "k3": 1e-6, "gravity": False}
    plan = plan_over([TABLE3, slow], 8)
    assert plan.decay_time_s == slowest_decay(TABLE3)[0] and plan.notes
    with pytest.raises(RecordPlanError):
        plan_record({**slow, "c_sf": 0.0, "c_sr": 0.0, "c_tf": 0.0, "c_tr": 0.0}, 8)


def test_the_sweeps_judging_plans_one_record_and_names_a_design_that_does_not_decay():
    from halftruck.reports.sweep_report import _lead_in_text
    from halftruck.studies.sweep import JUDGING_REALIZATIONS, judging_plan

    cubic = {**TABLE3, "k1": 0.0, "k2": 3e6, "k3": 0.0, "k4": 2e6, "gravity": False}
    damped = {**TABLE3, "c_sf": 10_000.0, "c_sr": 10_000.0}
    plan = judging_plan([TABLE3, cubic, damped])
    assert plan.realizations == JUDGING_REALIZATIONS
    assert plan.decay_time_s == slowest_decay(TABLE3)[0]  # the slowest of those that decay
    assert plan.length_m == plan_over([TABLE3, damped], JUDGING_REALIZATIONS).length_m
    text = _lead_in_text({"record": plan.to_dict()})
    assert f"{plan.lead_in_m:g} m of lead-in" in text
    assert "1 of the 3 designs planned over decay slower than 60 s" in text
    # JSON has no inf: a plan read back restores a mode that does not decay
    record = {**plan.to_dict(), "decay_time_s": None}
    assert RecordPlan.from_dict(record).decay_time_s == math.inf
