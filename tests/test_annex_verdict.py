"""The Annex II verdict judges only what its tests measured (Directive 96/53/EC Annex II,
sections 2-3): the logic on synthetic test lists, the linearised constraints, the reports."""

import math

import pytest

from halftruck.standards import road_friendly as RF
from halftruck.standards.road_friendly import DecayTest
from halftruck_phys.parameters import defaults

# The exact linear optimum on real tyres (case 1), and the heavily damped truck (3).
LINEAR_OPTIMUM = {"k1": 324886.3, "k2": 0.0, "k3": 263512.7, "k4": 0.0, "c_sf": 60000.0,
                  "c_sr": 46438.5, "k_tf": 1.75e6, "k_tr": 3.5e6}


def _tests(fitted, removed):
    """DecayTests from ``{method: (frequency, D, peaks)}`` per damper state, as the FMU's
    outputs give them (0 Hz, D = inf, zeta = 1 with fewer than two peaks)."""
    out = []
    for dampers, spec in (("fitted", fitted), ("removed", removed)):
        for method, (f, d, peaks) in spec.items():
            zeta = d / math.sqrt(1 + d * d) if math.isfinite(d) else 1.0
            out.append(DecayTest.from_outputs(method, dampers, {
                "decay_frequency": f, "decay_damping": d, "decay_damping_ratio": zeta,
                "decay_peaks": float(peaks)}))
    return out


UNDAMPED = {"step": (2.09, 0.0001, 25), "pull-down": (2.094, 0.0012, 26),
            "drop": (2.092, 0.0008, 25)}


def test_no_second_peak_with_the_dampers_fitted_is_not_measured_not_a_pass():
    """Case 1: every fitted test saw one compression peak (0 Hz, D = inf from the FMU)."""
    tests = _tests({m: (0.0, math.inf, 1) for m in RF.METHODS}, UNDAMPED)
    r = RF._verdict({**defaults(), **LINEAR_OPTIMUM}, tests)
    assert r.outcome == RF.NOT_MEASURED and r.passed is False
    assert r.frequency_hz is None and r.damping_mean is None
    assert r.frequency_removed_hz == pytest.approx(2.094)  # reported, not judged
    assert r.checks["frequency"]["passed"] is None and r.checks["damping"]["passed"] is None
    assert "step (dampers fitted) saw 1 compression peak" in r.checks["damping"]["reason"]
    line = r.summary()
    assert line.startswith("NOT MEASURED: frequency not measured, mean damping not measured")
    assert "0.000 Hz" not in line and "inf" not in line
    assert "dampers fitted: step 1, pull-down 1, drop 1 peaks" in line
    assert "undamped 2.094 Hz" in line


def test_the_mean_damping_is_over_the_tests_that_measured_it():
    """Case 2: step D = 0.101, pull-down 0.049, the drop saw no peak. The mean over the two
    that measured it, 0.075, is under 0.20: a measured violation, FAIL."""
    tests = _tests({"step": (1.6, 0.101, 4), "pull-down": (1.7, 0.049, 6),
                    "drop": (0.0, math.inf, 0)}, UNDAMPED)
    r = RF._verdict(defaults(), tests)
    assert r.damping_mean == pytest.approx(0.075)
    assert r.outcome == RF.FAIL and r.passed is False
    assert r.checks["damping"]["passed"] is False
    assert r.checks["damping"]["measured_by"] == ["step (dampers fitted)",
                                                  "pull-down (dampers fitted)"]
    assert r.frequency_hz == pytest.approx(1.7)
    assert "drop (dampers fitted) saw 0 compression peaks" in r.note


def test_nothing_measured_anywhere_gives_no_passed_true_on_a_null():
    """Case 3: the JSON checks were {"value": null, "limit": null, "passed": true}."""
    tests = _tests({m: (0.0, math.inf, p) for m, p in zip(RF.METHODS, (1, 1, 0))},
                   {"step": (2.83, 0.109, 7), "pull-down": (0.0, math.inf, 1),
                    "drop": (0.0, math.inf, 0)})
    r = RF._verdict(defaults(), tests)
    d = r.to_dict()
    assert d["outcome"] == "NOT MEASURED" and d["passed"] is False
    for check in d["checks"].values():
        if check.get("value", check.get("value_hz")) is None or check.get(
                "limit", check.get("limit_hz")) is None:
            assert check["passed"] is None and check["reason"]
    assert d["damping_removed"] == pytest.approx(0.109)  # measured, its limit is not
    assert [t["measured"] for t in d["tests"]] == [False, False, False, True, False, False]
    assert "inf" not in r.summary()


def test_a_measured_pass_is_a_pass_and_only_then_passed():
    tests = _tests({"step": (1.5, 0.25, 3), "pull-down": (1.6, 0.30, 3),
                    "drop": (1.55, 0.27, 3)},
                   {"step": (1.9, 0.02, 20), "pull-down": (1.9, 0.03, 20),
                    "drop": (1.9, 0.025, 20)})
    r = RF._verdict(defaults(), tests)
    assert r.outcome == RF.PASS and r.passed is True
    assert r.damping_mean == pytest.approx(0.82 / 3)
    assert r.summary().startswith("PASS: frequency 1.600 Hz (<= 2), mean damping 27.3 %")


def test_outcome_fails_on_any_measured_violation_whatever_is_unknown():
    assert RF.outcome_of({"a": {"passed": False}, "b": {"passed": None}}) == RF.FAIL
    assert RF.outcome_of({"a": {"passed": True}, "b": {"passed": None}}) == RF.NOT_MEASURED
    assert RF.outcome_of({"a": {"passed": True}, "b": {"passed": True}}) == RF.PASS


def test_an_old_record_with_a_null_damping_is_not_read_as_a_pass():
    """A verdict written before outcomes: ``passed: true`` on a null (infinite) D."""
    old = {"passed": True, "frequency_hz": 1.736, "damping_mean": None,
           "checks": {"damping": {"value": None, "limit": 0.2, "passed": True}}}
    assert RF.verdict_label(old) == RF.NOT_MEASURED
    assert RF.verdict_label({"passed": False, "checks": {}}) == RF.FAIL
    assert RF.verdict_label(None) == "-"


def test_compare_reports_an_unmeasured_damping_as_not_measured_not_inf():
    """Case 4: compare-suspensions' table showed `air | unladen | PASS | 1.736 | inf`."""
    from types import SimpleNamespace

    from halftruck.reports.comparison import _annex

    tests = _tests({"step": (1.736, math.inf, 1), "pull-down": (0.0, math.inf, 1),
                    "drop": (0.0, math.inf, 1)}, UNDAMPED)
    tests[0] = DecayTest("step", "fitted", 1.736, 0.3, 0.29, 2)  # one that measured
    v = RF._verdict({**defaults(), "load": 0.0}, tests).verdict()
    old = {"passed": True, "frequency_hz": 1.736, "damping_mean": None, "damping_removed": 0.01,
           "checks": {"damping": {"value": None, "limit": 0.2, "passed": True}}}
    rows = "\n".join(_annex(SimpleNamespace(annex={"air": {"unladen": v, "laden": old}})))
    assert "| air | unladen | PASS |" in rows  # measured by the step: a pass off the Annex load
    assert "| air | laden | NOT MEASURED | 1.736 | not measured |" in rows
    assert "inf" not in rows
    assert v["annex_load"] is False and "not the Annex's verdict" in v["load_note"]


def test_a_verdict_at_another_load_says_it_is_not_the_annexs():
    """Fault b: `road-friendly --load unladen` gave a verdict without saying the Annex is
    defined at maximum load."""
    tests = _tests({m: (1.5, 0.3, 3) for m in RF.METHODS},
                   {m: (1.9, 0.02, 20) for m in RF.METHODS})
    laden = RF._verdict(defaults(), tests)
    empty = RF._verdict({**defaults(), "load": 0.0}, tests)
    assert laden.to_dict()["annex_load"] is True and "Annex's" not in laden.summary()
    assert empty.to_dict()["annex_load"] is False
    assert "at load = 0 (1 is laden), not the Annex's maximum load" in empty.summary()
    assert "not the Annex's verdict" in empty.verdict()["load_note"]


def test_an_air_trucks_record_lists_its_air_springs_not_the_unused_steel_ones():
    """Fault a: the suspension record listed k1..k4 of an air truck and no air parameter."""
    from halftruck.records.suspension import fitted_suspension, suspension_text

    p = {**defaults(), "spring_f": 1, "spring_r": 1, "air_area_r": 0.05}
    s = fitted_suspension(p)
    assert not {"k1", "k2", "k3", "k4"} & set(s)
    assert s["air_area_r"] == 0.05 and s["air_volume_f"] == p["air_volume_f"]
    assert {"c_sf", "c_sr", "air_n"} <= set(s)
    mixed = fitted_suspension({**defaults(), "spring_r": 1})
    assert {"k1", "k2"} <= set(mixed) and "k3" not in mixed and "air_area_r" in mixed
    assert "air_area_r = 0.05" in suspension_text(p) and "k1 =" not in suspension_text(p)
    tests = _tests({m: (1.5, 0.3, 3) for m in RF.METHODS},
                   {m: (1.9, 0.02, 20) for m in RF.METHODS})
    assert RF._verdict(p, tests).to_dict()["suspension"] == s


# -- the linearised constraints -----------------------------------------------------------
def test_the_largest_measurable_damping_is_where_the_second_peak_meets_the_floor():
    from halftruck_phys.decay import PEAK_FLOOR

    d = RF._largest_measurable_damping()
    assert math.exp(-2 * math.pi * d) == pytest.approx(PEAK_FLOOR)
    assert d == pytest.approx(0.7329, abs=1e-4)


def test_a_design_the_test_sees_no_second_peak_of_does_not_pass_the_linearised_checks():
    """Case 1 linearised: the dominant rear mode has zeta 0.668 (D 0.90, second peak at
    exp(-2 pi 0.90) = 0.35 % of the first, under the 1 % floor): NOT MEASURED, and its
    rf_damping is positive (the optimiser sees it infeasible) and continuous."""
    v = RF.linear_verdict(LINEAR_OPTIMUM)
    zeta = RF.rear_body_mode(LINEAR_OPTIMUM)["damping_ratio"]
    assert zeta == pytest.approx(0.668, abs=0.01)
    assert v["outcome"] == RF.NOT_MEASURED and v["passed"] is False
    assert v["damping"] is None and v["frequency_hz"] is None
    assert v["frequency_removed_hz"] == pytest.approx(2.09, abs=0.01)
    g = v["checks"]["rf_damping"]
    zeta_max = 0.7329 / math.sqrt(1 + 0.7329 ** 2)
    zeta_min = 0.2 / math.sqrt(1.04)
    assert g == pytest.approx((zeta - zeta_max) / zeta_min, rel=1e-3) and g > 0
    assert math.isfinite(v["checks"]["rf_removed"])


@pytest.mark.parametrize("c", [2e4, 4e4, 6e4, 8e4, 1.2e5, 2e5])
def test_the_linearised_damping_constraint_is_a_continuous_band(c):
    """More damping first enters the band (g <= 0) and then leaves it; g stays finite and
    equals the band's distance in zeta, up to critical damping and past it."""
    p = {**LINEAR_OPTIMUM, "c_sf": c, "c_sr": c}
    g = RF.linear_checks(p)
    zeta = RF.rear_body_mode(p)["damping_ratio"]
    zmin, zmax = 0.2 / math.sqrt(1.04), 0.7329 / math.sqrt(1 + 0.7329 ** 2)
    assert math.isfinite(g["rf_damping"]) and math.isfinite(g["rf_removed"])
    assert g["rf_damping"] == pytest.approx(max(zmin - zeta, zeta - zmax) / zmin, abs=1e-3)
    assert (g["rf_damping"] <= 0) == (zmin <= zeta <= zmax)
