"""Where an air spring stops being a spring, and indices of a window never reached (fast tier).

Faults of the probe (each test fails on dc44070): a levelled bellows with negative stiffness
ran silently; a 97-bar bellows was accepted; a bellows had no end of travel (its gauge pressure
went below vacuum, or the run stopped as "non-finite ... try a smaller solver_step"); a
window past the stop time gave zeros as results; a 1e-300 m pipe raised ZeroDivisionError.
Expected values come from the gas law and the lever rule written here, not from the module.
"""

import math

import pytest

from halftruck_phys import kernel as K
from halftruck_phys.model import DivergenceError, HalfTruckModel, ModelError
from halftruck_phys.parameters import G, defaults, validate

P_ATM = 101325.0
AIR = {"gravity": True, "spring_f": 1, "spring_r": 1, "road": 2}


def laden_front_load(p):
    """The front spring's static load [N] of the laden body by the lever rule."""
    return p["m_s"] * G * p["a2"] / (p["a1"] + p["a2"])


def model(**extra):
    m = HalfTruckModel()
    m.update({**AIR, **extra})
    return m


def test_a_levelled_bellows_with_no_positive_stiffness_is_refused_up_front():
    p = {**defaults(), **AIR}
    w = laden_front_load(p)
    a0, v0, n = p["air_area_f"], p["air_volume_f"], p["air_n"]
    p0 = P_ATM + w / a0
    # k_low = n p0 A0^2 / V0 + (p0 - p_atm) A' changes sign at this slope (no reservoir).
    threshold = -n * p0 * a0 * a0 / (v0 * (p0 - P_ATM))
    k_at_minus_one = n * p0 * a0 * a0 / v0 + (p0 - P_ATM) * -1.0
    assert k_at_minus_one < 0.0  # the probe's design: -359 kN/m
    problems = validate({**p, "air_area_slope_f": -1.0})
    assert len(problems) == 1 and "air_area_slope_f = -1" in problems[0]
    assert f"{k_at_minus_one / 1e3:.4g} kN/m" in problems[0]
    assert f"need air_area_slope_f > {threshold:.4g}" in problems[0]
    with pytest.raises(ModelError, match="no stable static equilibrium"):
        model(air_area_slope_f=-1.0).initialize(0.0, 1.0)
    assert validate({**p, "air_area_slope_f": threshold * 1.01})
    assert not validate({**p, "air_area_slope_f": threshold * 0.99})


def test_a_bellows_above_what_the_air_system_fills_is_refused_at_its_load_case():
    p = {**defaults(), **AIR}
    w = laden_front_load(p)
    # The probe's 0.005 m2: W / A0 = 97 bar.
    assert w / 0.005 == pytest.approx(97.47e5, rel=1e-3)
    (msg,) = validate({**p, "air_area_f": 0.005})
    assert "air_area_f = 0.005" in msg and "97.47 bar" in msg and "12.5 bar" in msg
    # 13 bar laden, but the unladen truck's lighter front load needs less than 12.5 bar.
    area = w / 13e5
    assert validate({**p, "air_area_f": area}) and "laden" in validate({**p, "air_area_f": area})[0]
    assert not validate({**p, "air_area_f": area, "load": 0.0})
    with pytest.raises(ModelError, match="air_area_f"):
        model(air_area_f=0.005).initialize(0.0, 1.0)


@pytest.mark.parametrize("name, value", [("air_pipe_diameter_f", 1e-300),
                                         ("air_pipe_diameter_r", 5e-324),
                                         ("air_area_f", 1e-300), ("air_volume_r", 1e-300),
                                         ("m_uf", 5e-324), ("m_s", 1e308), ("a1", 1e308),
                                         ("k2", 1e308)])
def test_a_value_whose_arithmetic_leaves_floating_point_is_refused_by_name(name, value):
    m = HalfTruckModel()
    with pytest.raises(ModelError, match=f"{name} = .* outside the allowed range"):
        m.set(name, value)


def test_the_narrowest_pipe_allowed_levels_with_a_finite_resistance():
    m = model(air_reservoir_f=0.04, air_pipe_diameter_f=1e-3)
    m.initialize(0.0, 0.01)
    m.advance(0.01)
    # Hagen-Poiseuille: tau = R rho0 V0 Vr / (n p0 (V0 + Vr)), R = 128 mu L / (pi d^4 rho0).
    p = m.params
    p0 = P_ATM + laden_front_load(p) / p["air_area_f"]
    r_rho = 128 * 1.81e-5 * p["air_pipe_length_f"] / (math.pi * 1e-12)
    tau = r_rho * 0.04 * 0.04 / (p["air_n"] * p0 * 0.08)
    assert m.air[0].time_constant() == pytest.approx(tau, rel=1e-9)
    assert all(math.isfinite(v) for v in m.outputs().values() if v != math.inf)


def ends(p):
    """The front bellows' travel (A' = 0, pipe shut): compression V0 / A0 where its volume is
    gone; extension where p0 (V0 / V_b)^n = p_atm, V_b = V0 + A0 e."""
    w = laden_front_load(p)
    a0, v0, n = p["air_area_f"], p["air_volume_f"], p["air_n"]
    p0 = P_ATM + w / a0
    return v0 / a0, (v0 * (p0 / P_ATM) ** (1.0 / n) - v0) / a0


def test_the_kernel_spring_ends_at_the_bellows_stroke_from_the_gas_law():
    m = model()
    m.initialize(0.0, 1.0)
    compression, extension = ends(m.params)
    assert compression == pytest.approx(0.4444, abs=1e-4)  # the default bellows: 0.04 / 0.09
    for d, inside in ((-compression * 0.999, True), (-compression * 1.001, False),
                      (extension * 0.999, True), (extension * 1.001, False)):
        force, rate = K.air_spring(d, 0.0, m._pvec, K.P_AIR_F)
        assert math.isfinite(force) is inside, d
    assert m.air[0].compression_stroke() == pytest.approx(compression, rel=1e-12)
    assert m.air[0].extension_stroke() == pytest.approx(extension, rel=1e-12)


def test_a_run_beyond_the_stroke_stops_naming_axle_time_deflection_and_stroke():
    # The body held 0.5 m down at the front axle: beyond the 0.444-m stroke at the start.
    m = model(y_s0=-0.5 * 2.885 / 5.225, theta0=-0.5 / 5.225)
    m.initialize(0.0, 1.0)
    with pytest.raises(DivergenceError) as err:
        m.advance(1.0)
    msg = str(err.value)
    compression, _ = ends(m.params)
    assert "front air spring reached the end of its travel at t = 0 s" in msg
    assert "compression 0.5 m" in msg and f"stroke of {compression:.4g} m" in msg
    assert "no bump stop" in msg and "solver_step" not in msg
    assert type(err.value).error_code == DivergenceError.error_code  # a study: infeasible


def test_a_rough_road_ends_the_rear_bellows_in_extension_not_in_solver_advice():
    # The probe: air on ISO H at 80 km/h (with 1.0 s of it: the rear lifts off its lobe first).
    m = model(road=4, iso_class=8, V=80 / 3.6, y_s0=0.0)
    m.initialize(0.0, 6.0)
    with pytest.raises(DivergenceError, match="end of its travel") as err:
        m.advance(6.0)
    msg = str(err.value)
    assert "extension" in msg and "gauge pressure falls to zero" in msg
    assert "solver_step" not in msg
    # The last finite state is inside the travel, the bellows' gauge pressure still >= 0.
    assert m.signals()["p_air_r"] >= 0.0 and m.signals()["p_air_f"] >= 0.0


def test_the_reference_refuses_a_bellows_beyond_its_travel_itself():
    from halftruck.model.reference_air import ReferenceAirSpring, TravelEnd

    p = {**defaults(), **AIR}
    spring = ReferenceAirSpring(p, "f", laden_front_load(p))
    compression, extension = ends(p)
    p0 = spring.p0
    spring.rates(0.99 * compression, 0.0, [p0 * (1 / 0.01) ** p["air_n"]])
    with pytest.raises(TravelEnd, match="front air spring is compressed"):
        spring.rates(1.01 * compression, 0.0, [p0 * 1e3])
    with pytest.raises(TravelEnd, match="rebound stop"):
        spring.rates(-1.01 * extension, 0.0, [0.99 * P_ATM])


def test_a_window_that_starts_after_the_stop_time_is_refused_at_initialisation():
    m = HalfTruckModel()
    m.update({"road": 2, "lead_in": 1000.0})
    with pytest.raises(ModelError, match=r"lead_in = 1000 m .* at or after the stop time 2 s"):
        m.initialize(0.0, 2.0)
    # 1000 m at 50 km/h is 72 s: a run to 80 s reaches it.
    m.initialize(0.0, 80.0)


def test_indices_read_before_the_window_are_nan_with_a_warning_not_zeros():
    m = HalfTruckModel()
    m.update({"road": 2, "lead_in": 1000.0})
    m.initialize(0.0, None)  # no stop time: the host may step anywhere
    m.advance(2.0)
    ind = m.indices()
    assert all(math.isnan(v) for v in ind.values()), ind
    assert len(m.warnings) == 1 and "analysed window starts at t = 72" in m.warnings[0]
    assert math.isfinite(m.outputs()["a_s"])  # the signals are results all along
