"""The independent scipy reference against closed forms, and against the shipped model."""

import numpy as np
import pytest

from halftruck.reference import ReferenceModel, simulate_reference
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
    q_hat = np.linalg.solve(-w**2 * ref.M + 1j * w * ref.C + ref.K,
                            (ref.Bk + 1j * w * ref.Bc) @ u_hat)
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
