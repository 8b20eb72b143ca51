"""The independent scipy reference against closed forms, and against the shipped model."""

import numpy as np
import pytest

from halftruck.model.reference import ReferenceModel, simulate_reference
from model_runs import outputs_of
from halftruck_phys import HalfTruckModel
from halftruck_phys.parameters import G, TABLE3_LINEAR, TABLE4_NONLINEAR, defaults
from halftruck_phys.statics import axle_loads, cubic_spring_deflection


def test_reference_static_equilibrium_matches_axle_load_solution():
    ref = ReferenceModel({**TABLE4_NONLINEAR, "gravity": True})
    d_f, d_r = ref.G @ ref.q_eq
    w_f, w_r = axle_loads(9000.0, 2.34, 2.885)
    assert -d_f == pytest.approx(cubic_spring_deflection(66824.4, 3098210.0, w_f), rel=1e-9)
    assert -d_r == pytest.approx(cubic_spring_deflection(66824.4, 2098120.0, w_r), rel=1e-9)
    # tyres carry the whole weight
    tyre = 101115.0 * (ref.q_eq[2] + ref.q_eq[3])
    assert -tyre == pytest.approx((9000.0 + 450.0 + 550.0) * G, rel=1e-9)


@pytest.mark.parametrize("springs", [
    {"k1": 0.0, "k2": 1e8, "k3": 0.0, "k4": 1e8},  # pure cubic: no stiffness at zero
    {"k1": 0.0, "k2": 2.3e6, "k3": 1e3, "k4": 5e7},
])
def test_reference_equilibrium_of_pure_cubic_springs(springs):
    # From q = 0 a pure cubic spring has no tangent stiffness: the solve must still find it.
    ref = ReferenceModel({**springs, "gravity": True})
    d_f, d_r = ref.G @ ref.q_eq
    w_f, w_r = axle_loads(9000.0, 2.34, 2.885)
    assert -d_f == pytest.approx(cubic_spring_deflection(springs["k1"], springs["k2"], w_f),
                                 rel=1e-9)
    assert -d_r == pytest.approx(cubic_spring_deflection(springs["k3"], springs["k4"], w_r),
                                 rel=1e-9)


def test_reference_linear_steady_state_matches_frequency_response():
    p = {**defaults(), **TABLE3_LINEAR, "c_sf": 2.0e4, "c_sr": 2.0e4, "c_tf": 700.0,
         "c_tr": 700.0}
    ref = ReferenceModel(p)
    w, yr = p["omega"], p["y_r"]
    td = (p["a1"] + p["a2"]) / p["V"]
    u_hat = yr * np.array([1.0, np.exp(-1j * w * td)])
    # The tyres push the wheels (DOFs 2, 3) by k_t y_r + c_t y_r'.
    force = np.zeros(4, dtype=complex)
    force[2:] = (np.array([p["k_tf"], p["k_tr"]]) + 1j * w * np.array([p["c_tf"], p["c_tr"]])) * u_hat
    q_hat = np.linalg.solve(-w**2 * ref.M + 1j * w * ref.C + ref.K, force)
    t_out = np.linspace(25.0, 26.0, 101)
    run = ref.simulate(26.0, t_out, dense_dt=1e-3)
    for j, name in enumerate(("y_s", "theta", "y_uf", "y_ur")):
        exact = np.imag(q_hat[j] * np.exp(1j * w * t_out))
        assert np.max(np.abs(run.series[name] - exact)) < 1e-6 * abs(q_hat[j]), name


@pytest.mark.parametrize("params,t_end", [({**TABLE4_NONLINEAR, "road": 2}, 5.0),
                                          ({**TABLE4_NONLINEAR, "road": 1, "gravity": True},
                                           3.0)])
def test_reference_agrees_with_shipped_model(params, t_end):
    m = HalfTruckModel()
    m.update(params)
    m.initialize(0.0, t_end)
    m.advance(t_end)
    ref = simulate_reference(params, t_end, [t_end])
    out = m.outputs()
    for name in ("road_damage", "ride_rms", "vdv"):
        assert out[name] == pytest.approx(ref.indices[name], rel=1e-4), name
    assert out["y_s"] == pytest.approx(ref.series["y_s"][-1], abs=1e-6 * 0.03)


# -- the load on the road and the unilateral tyre --------------------------------------------------

@pytest.mark.parametrize("gravity", [False, True])
def test_road_stress_uses_the_load_on_the_road_where_its_sign_matters(gravity):
    # On the bump the wheel load is skewed (the hump pushes, nothing pulls), so the sign of the
    # dynamic load decides the fourth-power factor. The reference derives the load on the road
    # from the tyre's own force (Newton's third law), not from the kernel's W - F_w.
    params = {**TABLE4_NONLINEAR, "road": 2, "gravity": gravity}
    out = outputs_of(params, 5.0)
    ref = simulate_reference(params, 5.0)
    w_f, w_r = ReferenceModel(params).wheel_loads
    for axle, w in (("f", w_f), ("r", w_r)):
        assert out[f"road_stress_{axle}"] - 1 == pytest.approx(
            ref.indices[f"road_stress_{axle}"] - 1, rel=1e-4)
        # The opposite sign, mean((W + F_w)^4) / W^4, is a different number here (by 500 times
        # the agreement above at least): a check that could not tell them apart proves nothing.
        wrong = np.mean((1.0 + ref.series[f"F_w{axle}"] / w) ** 4)
        assert abs(wrong - out[f"road_stress_{axle}"]) > 0.05 * abs(out[f"road_stress_{axle}"] - 1)
        # The series itself: the road carries W - F_w.
        np.testing.assert_allclose(ref.series[f"P_{axle}"], w - ref.series[f"F_w{axle}"],
                                   rtol=1e-12, atol=1e-9 * w)
    if not gravity:  # the study's bump in paper mode, the figure docs/model.md quotes
        assert out["road_stress_f"] == pytest.approx(1.0089, abs=5e-5)


def test_a_preloaded_tyre_leaves_the_road_and_never_pulls():
    # Class F at 90 km/h: both wheels fly now and then. The reference finds every lift-off and
    # touch-down as a solve_ivp event; the kernel clamps the load at the static one.
    params = {**TABLE4_NONLINEAR, "road": 4, "iso_class": 6, "road_seed": 7, "V": 25.0,
              "gravity": True}
    t_end = 4.0
    t = np.linspace(0.0, t_end, 4001)
    ref_model = ReferenceModel(params)
    ref = ref_model.simulate(t_end, t)
    flights = [c for c in ref_model.contact_changes if not c[2]]
    assert len(flights) >= 4 and {c[1] for c in flights} == {0, 1}
    m = HalfTruckModel()
    m.update(params)
    m.initialize(0.0, t_end)
    p_f, p_r = [], []
    for ti in t[1:]:
        m.advance(ti)
        p_f.append(m.output("P_f"))
        p_r.append(m.output("P_r"))
    assert min(p_f) == 0.0 and min(p_r) == 0.0  # a tyre that pulls would go negative
    assert min(ref.series["P_f"]) >= 0.0 and min(ref.series["P_r"]) >= 0.0
    out = m.outputs()
    for axle in "fr":
        assert ref.indices[f"liftoff_{axle}"] > 0.005
        assert out[f"liftoff_{axle}"] == pytest.approx(ref.indices[f"liftoff_{axle}"], rel=0.03)
        for name in ("dlc", "road_stress"):
            assert out[f"{name}_{axle}"] == pytest.approx(ref.indices[f"{name}_{axle}"],
                                                          rel=2e-4), name
    assert out["road_damage"] == pytest.approx(ref.indices["road_damage"], rel=2e-4)
    # Paper mode keeps the study's linear tyre: same road, no flight, a load that goes negative.
    paper = outputs_of({**params, "gravity": False}, t_end)
    assert paper["liftoff_f"] > 0.0  # the fraction of time it pulls
    paper_ref = simulate_reference({**params, "gravity": False}, t_end, t)
    assert min(paper_ref.series["P_f"]) < 0.0
    assert paper["liftoff_f"] == pytest.approx(paper_ref.indices["liftoff_f"], rel=0.03)


def test_the_cubic_spring_bump_optimum_is_28_times_worse_on_the_loaded_truck():
    # The nonlinear bump optimum at s = 0.11 m: no linear stiffness, only cubic terms.
    # About the unloaded point (paper mode) a cubic spring has no stiffness; under load it is
    # stiff. The shipped model and the independent reference must agree in both modes.
    design = {"k1": 0.0, "k2": 6.479e7, "k3": 0.0, "k4": 4.164e7, "c_sf": 5000.0,
              "c_sr": 5000.0, "road": 2}
    damage = {}
    for gravity in (False, True):
        params = {**design, "gravity": gravity}
        out = outputs_of(params, 5.0)
        ref = simulate_reference(params, 5.0, [5.0])
        assert out["road_damage"] == pytest.approx(ref.indices["road_damage"], rel=1e-5)
        damage[gravity] = out["road_damage"]
    assert damage[False] == pytest.approx(3.11e13, rel=5e-3)
    assert damage[True] == pytest.approx(8.82e14, rel=5e-3)
    assert 25 < damage[True] / damage[False] < 31
