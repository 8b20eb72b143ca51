"""The linear twin inside the model (halftruck_phys.twin): its exact discretisation, its
figures against the full model where the two are the same system, and the stationary start."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm as scipy_expm

from halftruck_phys import HalfTruckModel, ModelError
from halftruck_phys import twin as T
from halftruck_phys.statics import static_suspension_deflections
from model_runs import run_model

ISO_C_80 = {"road": 4, "iso_class": 3, "V": 80 / 3.6, "gravity": True}
#: A linear design: its twin is the full model itself while no tyre leaves the road.
LINEAR = {**ISO_C_80, "k1": 400e3, "k2": 0.0, "k3": 350e3, "k4": 0.0, "c_sf": 10e3,
          "c_sr": 10e3, "c_tf": 700.0, "c_tr": 700.0}
FIGURES = ("road_damage", "ride_rms", "ride_rms_w", "dlc_f", "dlc_r", "road_stress_f",
           "road_stress_r", "travel_rms_f", "travel_rms_r")


def run(params, t_end, steps=None):
    return run_model(params, t_end, steps)


def test_the_exponential_is_the_matrix_exponential():
    rng = np.random.default_rng(1)
    a = rng.normal(size=(6, 6)) * 40.0  # a large norm: many squarings
    assert np.allclose(T.expm(a.tolist()), scipy_expm(a), rtol=1e-10, atol=1e-12)


def test_a_step_is_exact_for_a_road_that_is_a_quintic():
    # z' = A z + B u with a quintic road under both wheels: the step's matrices against a
    # tight numerical integration of the same ODE (nothing of the twin's algebra reused).
    p = {**HalfTruckModel().params, **LINEAR}
    d0f, d0r = (-d for d in static_suspension_deflections(p))
    a_rows, b_rows, _ = T.linear_system(p, d0f, d0r)
    a, b = np.array(a_rows), np.array(b_rows)
    h = 0.01
    cf = [0.003, -0.2, 4.0, 130.0, -9e3, 4e5]  # y_rf(s) = sum c_k s^k
    cr = [-0.001, 0.5, -7.0, 60.0, 2e3, -1e5]

    def road(s):
        y = lambda c: sum(ck * s**k for k, ck in enumerate(c))
        v = lambda c: sum(k * ck * s ** (k - 1) for k, ck in enumerate(c) if k)
        return np.array([y(cf), v(cf), y(cr), v(cr)])

    z0 = np.random.default_rng(2).normal(size=len(a_rows)) * 1e-3
    exact = solve_ivp(lambda s, z: a @ z + b @ road(s), (0.0, h), z0, rtol=1e-12,
                      atol=1e-15, method="DOP853").y[:, -1]
    phi, g = T.discretise(a_rows, b_rows, h)
    table = np.concatenate([road(0.0), road(h / 2), road(h)])
    stepped = np.array(phi) @ z0 + np.array(g) @ table
    assert np.allclose(stepped, exact, rtol=1e-7, atol=1e-9 * np.abs(exact).max())


@pytest.mark.parametrize("numpy_backend", [True, False])
def test_the_virtual_step_from_the_power_is_the_exponential_of_the_longer_step(numpy_backend,
                                                                              monkeypatch):
    """The virtual lead-in's 40-ms matrices are the 10-ms step's augmented exponential to the
    fourth power, rescaled (one exponential for both): they must be the exact discretisation
    over 40 ms, which a direct exponential gives, to round-off (3 steps too: an odd power)."""
    from halftruck_phys import _jit

    p = {**HalfTruckModel().params, **LINEAR}
    d0f, d0r = (-d for d in static_suspension_deflections(p))
    a_rows, b_rows, _ = T.linear_system(p, d0f, d0r)
    if not numpy_backend:
        monkeypatch.setattr(_jit, "_np", None)
    for ratio in (3, T.VIRTUAL_STEPS):
        (phi_h, g_h), (phi, g) = T.discretise_steps(a_rows, b_rows, 0.01, ratio)
        phi_direct, g_direct = T.discretise(a_rows, b_rows, ratio * 0.01)
        assert (phi_h, g_h) == T.discretise(a_rows, b_rows, 0.01)
        assert np.allclose(phi, phi_direct, rtol=0, atol=1e-11 * np.abs(phi_direct).max())
        assert np.allclose(g, g_direct, rtol=0, atol=1e-11 * np.abs(g_direct).max())


def test_the_twin_of_a_linear_design_is_the_full_model():
    m = run({**LINEAR, "road_seed": 3, "twin": True}, 200.0)
    out = m.outputs()
    assert out["liftoff_f"] == 0.0 and out["liftoff_r"] == 0.0
    for name in FIGURES:
        # Sampled every 10 ms against the full model's RK4 integrals: the same system.
        assert out[f"twin_{name}"] == pytest.approx(out[name], rel=2e-4), name


def test_the_twin_of_a_nonlinear_design_is_the_full_model_of_its_linearisation():
    nonlinear = {**ISO_C_80, "k1": 66824.4, "k2": 3098210.0, "k3": 66824.4, "k4": 2098120.0,
                 "c_sf": 5e3, "c_sr": 5e3, "c_tf": 0.0, "c_tr": 0.0, "road_seed": 5}
    c_f, c_r = static_suspension_deflections({**HalfTruckModel().params, **nonlinear})
    tangent = {**nonlinear, "k1": nonlinear["k1"] + 3 * nonlinear["k2"] * c_f**2, "k2": 0.0,
               "k3": nonlinear["k3"] + 3 * nonlinear["k4"] * c_r**2, "k4": 0.0}
    twin = run({**nonlinear, "twin": True}, 100.0).outputs()
    linear = run(tangent, 100.0).outputs()
    assert linear["liftoff_f"] == 0.0
    for name in FIGURES:
        assert twin[f"twin_{name}"] == pytest.approx(linear[name], rel=3e-4), name
    # ... and differs from the nonlinear design itself: the twin is not the model.
    assert abs(twin["twin_dlc_f"] / twin["dlc_f"] - 1.0) > 0.01


def test_the_twin_counts_only_the_analysed_window_however_the_host_steps():
    params = {**LINEAR, "road_seed": 4, "twin": True, "lead_in": 400.0}
    one = run(params, 40.0).outputs()
    many = run(params, 40.0, steps=37).outputs()  # communication points off the twin's grid
    for name in T.TWIN_NAMES:
        assert many[name] == pytest.approx(one[name], rel=1e-12), name
    # The stationary start too: a host stepping 8 ms (on the solver's grid) through the 40-ms
    # virtual steps hands over the same state as one long step.
    started = {**params, "twin_lead_in": 300.0}
    assert run(started, 40.0, steps=5000).outputs() == run(started, 40.0).outputs()
    # Inside the 18-s lead-in nothing is counted yet: NaN, not zeros posing as results (was
    # 0 and a unit stress factor; a run that stops at 10 s is now refused at initialise).
    m = HalfTruckModel()
    m.update(params)
    m.initialize(0.0, 40.0)
    m.advance(10.0)
    before = m.outputs()
    assert math.isnan(before["twin_dlc_f"]) and math.isnan(before["twin_road_stress_f"])


def test_a_stationary_start_is_the_same_as_driving_the_lead_in():
    # A linear design: the full model started in the twin's state after 1850 m of the road
    # and driving the last 150 m itself (the planner's 5 s, in which the wheels' fast motion
    # the twin's 40-ms virtual steps misfollow dies out) is the full model that drove all
    # 2 km itself.
    record = {**LINEAR, "road_seed": 6, "lead_in": 2000.0}
    t_end = (2000.0 + 500.0) / LINEAR["V"]
    driven = run(record, t_end).outputs()
    started = run({**record, "twin_lead_in": 1850.0}, t_end).outputs()
    cold = run({**record, "lead_in": 2000.0 - 1500.0}, t_end - 1500.0 / LINEAR["V"]).outputs()
    for name in FIGURES:
        # 7e-4 at most (road damage); with 40-ms steps replaced by the 10-ms ones, 2e-5.
        assert started[name] == pytest.approx(driven[name], rel=1e-3), name
    # From rest with a short lead-in the same record is visibly different.
    assert abs(cold["dlc_f"] / driven["dlc_f"] - 1.0) > 5e-3


def test_a_snapshot_keeps_the_twin():
    params = {**LINEAR, "road_seed": 2, "twin": True, "lead_in": 300.0, "twin_lead_in": 200.0}
    whole = run(params, 30.0).outputs()
    m = run(params, 30.0)  # same run, cut at 12.3 s and resumed in another instance
    half = HalfTruckModel()
    half.update(params)
    half.initialize(0.0, 30.0)
    half.advance(12.3)
    other = HalfTruckModel()
    other.set_snapshot(half.get_snapshot())
    other.advance(30.0)
    assert other.outputs() == whole == m.outputs()


@pytest.mark.parametrize("params,needle", [
    ({"road": 1, "twin": True}, "twin and twin_lead_in need a sampled road"),
    ({"road": 4, "twin_lead_in": 100.0, "lead_in": 50.0}, "twin_lead_in = 100 m must not exceed"),
])
def test_a_twin_the_model_cannot_run_is_refused_by_name(params, needle):
    m = HalfTruckModel()
    m.update(params)
    with pytest.raises(ModelError, match=needle):
        m.initialize(0.0, 1.0)


def test_without_a_twin_its_outputs_are_neutral():
    out = run({**LINEAR, "road_seed": 1}, 2.0).outputs()
    assert out["twin_dlc_f"] == 0.0 and out["twin_road_stress_r"] == 1.0
    assert math.isfinite(out["dlc_f"])


def test_the_twin_runs_without_numpy_and_agrees_with_the_compiled_one():
    # Plain Python (no site-packages: no numpy, no numba) against numba: the propagation is the
    # same source; only the matrix exponential's products differ in rounding (numpy's BLAS).
    import json
    import subprocess
    import sys
    from pathlib import Path

    pytest.importorskip("numba", reason="numba is not installed: only one backend to compare")
    code = ("import json, sys; sys.path.insert(0, sys.argv[1]);"
            "from halftruck_phys import HalfTruckModel, _jit;"
            "m = HalfTruckModel(); m.update(json.loads(sys.argv[2])); m.initialize(0, 20.0);"
            "m.advance(20.0); o = m.outputs();"
            "print(json.dumps({'backend': _jit.BACKEND, 'numpy': 'numpy' in sys.modules,"
            " 'out': {k: v for k, v in o.items() if k.startswith('twin_')}}))")
    src = str(Path(__file__).resolve().parents[1] / "fmu_src")
    params = json.dumps({**LINEAR, "road_seed": 8, "twin": True, "lead_in": 200.0,
                         "twin_lead_in": 100.0})
    found = [json.loads(subprocess.run([sys.executable, *flags, "-c", code, src, params],
                                       capture_output=True, text=True, check=True).stdout)
             for flags in ([], ["-I", "-S"])]
    assert found[0]["backend"] == "numba"
    assert found[1]["backend"] == "python" and found[1]["numpy"] is False
    for name, value in found[0]["out"].items():
        assert found[1]["out"][name] == pytest.approx(value, rel=1e-10), name
    assert found[0]["out"]["twin_dlc_f"] > 0.0
