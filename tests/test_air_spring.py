"""The air spring and the load case (fast tier): closed forms, independence, refusals.

Every expected value here is written from the physics (the polytropic gas, the lever rule,
the parallel-axis theorem), not taken from the module under test.
"""

import math

import numpy as np
import pytest

from halftruck_phys import kernel as K
from halftruck_phys import twin as T
from halftruck_phys.loading import loaded_vehicle
from halftruck_phys.model import HalfTruckModel, ModelError
from halftruck_phys.parameters import G, defaults
from halftruck_phys.statics import air_springs

from halftruck.model.reference import ReferenceModel
from halftruck.model.reference_air import reference_load_case
from halftruck.model.spectral import spectral_figures

P_ATM = 101325.0
AIR = {"gravity": True, "spring_f": 1, "spring_r": 1, "air_reservoir_f": 0.04,
       "air_reservoir_r": 0.03, "air_pipe_diameter_f": 0.006, "air_pipe_diameter_r": 0.005,
       "air_area_slope_f": 0.05, "c_sf": 8000.0, "c_sr": 7000.0}


def params(**extra):
    return {**defaults(), **AIR, **extra}


def lever_loads(p):
    """The springs' static loads from force and moment balance of the body [N]."""
    body = loaded_vehicle(p)
    w = body["m_s"] * G
    l = body["a1"] + body["a2"]
    return w * body["a2"] / l, w * body["a1"] / l


def initialised(p):
    m = HalfTruckModel()
    m.update(p)
    m.initialize(0.0, 1.0)
    return m


def test_a_levelled_truck_on_a_flat_road_stays_at_rest():
    m = initialised({**params(), "road": 1, "y_r": 0.0})
    m.advance(1.0)
    out = m.outputs()
    assert max(abs(out["y_s"]), abs(out["theta"]), abs(out["y_uf"])) < 1e-12
    for axle, w in zip("fr", lever_loads(m.params)):
        area = m.params[f"air_area_{axle}"]
        # The levelled bellows carries its share: p_gauge A = W.
        assert out[f"p_air_{axle}"] * area == pytest.approx(w, rel=1e-12)
        assert out[f"p_reservoir_{axle}"] == pytest.approx(out[f"p_air_{axle}"], rel=1e-12)


def closed_forms(p, axle):
    """k_high, k_low [N/m] of the levelled spring from the gas law: k = n p0 A^2 / V + (p0 -
    p_atm) A'."""
    w = lever_loads(p)["fr".index(axle)]
    area, slope = p[f"air_area_{axle}"], p[f"air_area_slope_{axle}"]
    p0 = P_ATM + w / area
    v0, vr = p[f"air_volume_{axle}"], p[f"air_reservoir_{axle}"]
    n = p["air_n"]
    return (n * p0 * area**2 / v0 + (p0 - P_ATM) * slope,
            n * p0 * area**2 / (v0 + vr) + (p0 - P_ATM) * slope)


def kernel_force(m, axle, d, xi):
    """The kernel's spring force [N] (pull convention) at deflection ``d``, moved air ``xi``."""
    o = K.P_AIR_F if axle == "f" else K.P_AIR_R
    return K.air_spring(d, xi, m._pvec, o)


@pytest.mark.parametrize("load", [1.0, 0.0])
@pytest.mark.parametrize("axle", ["f", "r"])
def test_the_static_and_the_high_frequency_stiffness_match_their_closed_forms(axle, load):
    p = params(load=load)
    m = initialised(p)
    k_high, k_low = closed_forms(p, axle)
    h = 1e-4
    # The pipe shut: the moved air held while the spring is compressed (d = -x).
    f_plus, _ = kernel_force(m, axle, -h, 0.0)
    f_minus, _ = kernel_force(m, axle, h, 0.0)
    assert -(f_plus - f_minus) / (2 * h) == pytest.approx(k_high, rel=1e-6)
    # Held at rest: both volumes at one pressure (the model's own rest state at a deviation).
    forces = []
    for x in (h, -h):
        wheel = "y_uf0" if axle == "f" else "y_ur0"
        rest = initialised({**p, wheel: x})  # the axle up by x: the spring compressed by x
        state = rest.state[K.S_GAS_F if axle == "f" else K.S_GAS_R]
        force, flow = kernel_force(rest, axle, -x, state)
        assert abs(flow) < 1e-12  # at rest no air moves
        forces.append(force)
    assert -(forces[0] - forces[1]) / (2 * h) == pytest.approx(k_low, rel=1e-6)
    assert m.outputs()[f"k_static_{axle}"] == pytest.approx(k_low, rel=1e-12)
    assert m.outputs()[f"k_dynamic_{axle}"] == pytest.approx(k_high, rel=1e-12)


def test_the_dynamic_stiffness_is_the_two_volume_standard_linear_solid():
    # A rig: the kernel's spring alone, driven by a harmonic compression of 10 nm (small enough
    # that the pipe's flow stays laminar: its turbulent loss is 1e-4 of the laminar), RK4 at
    # 400 steps a period; the force's fundamental against the closed form of the linearised
    # gas (tau from the pipe's Hagen-Poiseuille resistance).
    p = params()
    m = initialised(p)
    k_high, k_low = closed_forms(p, "f")
    w = lever_loads(p)[0]
    p0 = P_ATM + w / p["air_area_f"]
    rho0 = p0 / (287.05 * 293.15)
    r_lam = 128 * 1.81e-5 * p["air_pipe_length_f"] / (math.pi * p["air_pipe_diameter_f"] ** 4
                                                       * rho0)
    v0, vr = p["air_volume_f"], p["air_reservoir_f"]
    tau = r_lam * rho0 * v0 * vr / (p["air_n"] * p0 * (v0 + vr))
    for wt in (0.1, 1.0, 10.0):
        omega = wt / tau
        amp = 1e-8
        period = 2 * math.pi / omega
        n = 400
        h = period / n
        settle = math.ceil(12 * tau / period)
        xi = 0.0
        f_of = lambda t, xi: kernel_force(m, "f", -amp * math.sin(omega * t), xi)
        acc_c = acc_s = 0.0
        for i in range((settle + 1) * n):
            t = i * h
            f0, k1 = f_of(t, xi)
            _, k2 = f_of(t + h / 2, xi + h / 2 * k1)
            _, k3 = f_of(t + h / 2, xi + h / 2 * k2)
            _, k4 = f_of(t + h, xi + h * k3)
            if i >= settle * n:
                acc_s += -f0 * math.sin(omega * t)
                acc_c += -f0 * math.cos(omega * t)
            xi += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        measured = complex(acc_s, acc_c) * 2 / n / amp  # F = Re(K) x + Im(K) x' / omega
        iwt = 1j * wt
        expected = k_low + (k_high - k_low) * iwt / (1 + iwt)
        assert abs(measured - expected) <= 2e-4 * abs(expected), (wt, measured, expected)


def test_the_reference_derives_the_same_dynamic_stiffness_its_own_way():
    p = params()
    rm = ReferenceModel(p)
    springs = air_springs(p)
    omega = np.geomspace(0.01, 1e4, 50)
    for i, spring in rm.air.items():
        mine = np.array([springs[i].dynamic_stiffness(w) for w in omega])
        assert np.allclose(spring.complex_stiffness(omega), mine, rtol=1e-9)


def test_the_twin_and_the_reference_linearise_to_the_same_modes():
    p = params()
    m = initialised(p)
    a_rows, _, _ = T.linear_system(m.body, 0.0, 0.0, m.air)
    twin = np.linalg.eigvals(np.array(a_rows))
    ref = np.linalg.eigvals(ReferenceModel(p).linear_state_matrix())
    # The twin's other eigenvalues are the Wk filter's poles (and none of the motion's).
    for lam in ref:
        assert np.min(np.abs(twin - lam)) <= 1e-8 * abs(lam), lam


def test_an_air_spring_without_reservoir_linearises_to_a_steel_spring_of_its_stiffness():
    p = params(air_reservoir_f=0.0, air_reservoir_r=0.0, road=4, V=80 / 3.6)
    k_f, _ = closed_forms(p, "f")
    k_r, _ = closed_forms(p, "r")
    steel = {**p, "spring_f": 0, "spring_r": 0, "k1": k_f, "k2": 0.0, "k3": k_r, "k4": 0.0}
    air_fig, steel_fig = spectral_figures(p).figures, spectral_figures(steel).figures
    for name in ("dlc_f", "dlc_r", "ride_rms_w", "travel_rms_f", "road_damage"):
        assert air_fig[name] == pytest.approx(steel_fig[name], rel=1e-9), name


def test_a_levelled_air_truck_keeps_its_body_frequency_when_unladen_a_steel_one_does_not():
    def body_hz(p):
        from halftruck.model.spectral import modes
        return min(f for f, zeta, _ in modes(ReferenceModel(p)) if zeta < 1)

    air = params(air_reservoir_f=0.0, air_reservoir_r=0.0)
    w_f, w_r = lever_loads(air)
    steel = {**air, "spring_f": 0, "spring_r": 0, "k1": closed_forms(air, "f")[0], "k2": 0.0,
             "k3": closed_forms(air, "r")[0], "k4": 0.0}
    air_ratio = body_hz({**air, "load": 0.0}) / body_hz(air)
    steel_ratio = body_hz({**steel, "load": 0.0}) / body_hz(steel)
    # A levelled bellows has k / m = n g p0 A / (V0 (p0 - p_atm)): only the atmosphere's share
    # of the pressure changes it (the rear, which loses most of its load, rises most).
    p0 = lambda w: P_ATM + w / air["air_area_r"]
    laden, empty = lever_loads(air)[1], lever_loads({**air, "load": 0.0})[1]
    rear = math.sqrt(p0(empty) / (p0(empty) - P_ATM) / (p0(laden) / (p0(laden) - P_ATM)))
    assert air_ratio == pytest.approx(rear, rel=0.1)
    # A steel spring keeps its stiffness: the frequency rises as the square root of the load
    # it carries falls (the front, whose mode is the lowest).
    front = math.sqrt(lever_loads(air)[0] / lever_loads({**air, "load": 0.0})[0])
    assert steel_ratio == pytest.approx(front, rel=0.1)
    assert steel_ratio > air_ratio + 0.1


def test_the_load_case_follows_the_parallel_axis_theorem():
    p = defaults()
    assert loaded_vehicle(p) == {k: p[k] for k in ("m_s", "I_s", "a1", "a2")}
    # Unladen by hand: tare 4000 kg at 0.625 m ahead of the laden CG.
    m_p, x_p, length = p["payload"], p["payload_x"], p["payload_length"]
    m_e = p["m_s"] - m_p
    x_e = -m_p * x_p / m_e
    i_e = p["I_s"] - m_p * length**2 / 12 - m_p * x_p**2 - m_e * x_e**2
    empty = loaded_vehicle({**p, "load": 0.0})
    assert empty["m_s"] == pytest.approx(4000.0)
    assert empty["a1"] == pytest.approx(p["a1"] - 0.625)
    assert empty["a2"] == pytest.approx(p["a2"] + 0.625)
    assert empty["I_s"] == pytest.approx(i_e, rel=1e-12)
    for load in (0.0, 0.3, 0.75, 1.0):
        mine = loaded_vehicle({**p, "load": load})
        theirs = reference_load_case({**p, "load": load})
        for k in mine:
            assert mine[k] == pytest.approx(theirs[k], rel=1e-12), (load, k)


@pytest.mark.parametrize("change, needle", [
    ({"gravity": False}, "spring_f = 1 (air) needs gravity = true"),
    ({"air_pipe_diameter_f": 0.03}, "air_pipe_diameter_f = 0.03 m"),
    ({"payload": 9000.0, "load": 0.0}, "payload = 9000 kg must be below m_s = 9000 kg"),
    ({"payload_length": 12.0, "load": 0.0}, "has more pitch inertia about the laden CG"),
])
def test_a_design_that_cannot_run_is_refused_naming_its_field(change, needle):
    m = HalfTruckModel()
    m.update({**AIR, **change})
    with pytest.raises(ModelError, match=needle.replace("(", r"\(").replace(")", r"\)")):
        m.initialize(0.0, 1.0)


def test_the_spring_parameters_take_their_names():
    m = HalfTruckModel()
    m.set("spring_r", "air")
    assert m.params["spring_r"] == 1
    with pytest.raises(ModelError, match="spring_f .* allowed 0 \\(steel\\) or 1 \\(air\\)"):
        m.set("spring_f", "rubber")


def test_an_air_problem_limits_softness_pressure_and_annex_ii():
    from halftruck.optim.problem import AIR_CONSTRAINTS, AIR_PRESSURE_LIMIT, SuspensionProblem

    free = SuspensionProblem("air", "bump", None, base_params={"gravity": True})
    assert free.s is None and "static_front" not in free.constraint_names
    problem = SuspensionProblem("air", "bump", 0.2, base_params={"gravity": True})
    assert problem.constraint_names[:2 + len(AIR_CONSTRAINTS)] == (
        "static_front", "static_rear", *AIR_CONSTRAINTS)
    assert "rf_frequency" in problem.constraint_names  # Annex II always on
    x = problem.xl + 0.5 * (problem.xu - problem.xl)
    p = problem.to_params(x)
    # The equivalent static deflection W / k_static, k_static from the gas law.
    for axle, d, w in zip("fr", problem.static_deflections(x), lever_loads(p)):
        k_low = closed_forms(p, axle)[1]
        assert d == pytest.approx(w / k_low, rel=1e-12)
    design = problem.evaluate_outcome(x, {"road_damage": 1.0, "max_defl_f": 0.0,
                                          "max_defl_r": 0.0})
    d_f = problem.static_deflections(x)[0]
    assert design.constraints["static_front"] == pytest.approx((d_f - 0.2) / 0.2)
    w_f = lever_loads(p)[0]
    assert design.constraints["pressure_front"] == pytest.approx(
        (w_f / p["air_area_f"] - AIR_PRESSURE_LIMIT) / AIR_PRESSURE_LIMIT)


def test_an_air_design_whose_pipe_is_too_fast_is_infeasible_unsimulated():
    from halftruck.optim.problem import SuspensionProblem

    problem = SuspensionProblem("air", "bump", None, base_params={"gravity": True},
                                bounds={"air_pipe_diameter_f": (0.03, 0.03)})
    why = problem.unrunnable(problem.xl)
    assert "air_pipe_diameter_f = 0.03 m" in why and "too stiff to integrate" in why
    # The default box is integrable everywhere: its fastest corner still takes 2 steps.
    default = SuspensionProblem("air", "bump", None, base_params={"gravity": True})
    fastest = [hi if "pipe" in n else lo for n, lo, hi in zip(default.names, default.xl,
                                                             default.xu)]
    assert default.unrunnable(fastest) == ""


def test_a_paper_mode_air_problem_is_refused():
    from halftruck.optim.problem import ProblemError, SuspensionProblem

    with pytest.raises(ProblemError, match="needs the preloaded mode"):
        SuspensionProblem("air", "bump", None)
