"""A real semi-active damper: the valve's first-order lag and the force limit, in the model's
law and in the controller component, against their closed forms."""

from __future__ import annotations

import math

import pytest

from halftruck_phys import _jit
from halftruck_phys import kernel as K
from halftruck_phys.components import ControllerModel
from halftruck_phys.control import hybrid_coefficient
from halftruck_phys.model import HalfTruckModel, ModelError
from halftruck_phys.parameters import TABLE4_NONLINEAR

GAINS = {"G_sky_f": 8000.0, "G_sky_r": 6000.0, "G_gnd_f": 2000.0, "G_gnd_r": 1000.0,
         "c_min": 300.0, "c_max": 10000.0}


def _model(**extra):
    m = HalfTruckModel()
    m.update({**TABLE4_NONLINEAR, "road": 2, "damping": 2, **GAINS, **extra})
    m.initialize(0.0, 1.0)
    return m


def _moving_state(m):
    """A state with the body rising, the front wheel falling and the rear one rising a little
    slower than the body above it (extension on both axles)."""
    s = _jit.array(list(m.state))
    s[4], s[5], s[6], s[7] = 0.2, 0.01, -0.3, 0.15
    return s


def test_the_valve_follows_its_command_at_the_lag_and_saturates_at_the_force_limit():
    lag, limit = 0.02, 1500.0
    m = _model(damper_lag=lag, F_damper_max=limit)
    s = _moving_state(m)
    s[K.S_COEF_F], s[K.S_COEF_R] = 4000.0, 9000.0
    ds = _jit.zeros(K.N_STATE)
    road = _jit.zeros(4)
    K.derivatives(s, m._pvec, None, m._damper_vec, road, 0, ds)
    p = m.params
    v_sf, v_sr = s[4] + p["a1"] * s[5], s[4] - p["a2"] * s[5]
    commands = (hybrid_coefficient(p["G_sky_f"], p["G_gnd_f"], v_sf, s[6], 300.0, 1e4),
                hybrid_coefficient(p["G_sky_r"], p["G_gnd_r"], v_sr, s[7], 300.0, 1e4))
    # c' = (c_cmd - c) / lag, per axle
    assert ds[K.S_COEF_F] == pytest.approx((commands[0] - 4000.0) / lag, rel=1e-12)
    assert ds[K.S_COEF_R] == pytest.approx((commands[1] - 9000.0) / lag, rel=1e-12)
    # The force is the valve's coefficient (not the command) times the rate, within the limit:
    # front 4000 * 0.5234 = 2094 N clipped to 1500 N; rear 9000 * 0.02115 = 190 N.
    rate_f, rate_r = v_sf - s[6], v_sr - s[7]
    assert ds[K.S_FORCE_F] == pytest.approx(limit**2, rel=1e-12)
    assert ds[K.S_FORCE_R] == pytest.approx((9000.0 * rate_r) ** 2, rel=1e-12)
    assert 4000.0 * rate_f > limit > 9000.0 * rate_r


def test_without_a_lag_the_damper_takes_the_command_at_once():
    m = _model(damper_lag=0.0)
    s = _moving_state(m)
    s[K.S_COEF_F] = 1234.0  # ignored without a lag
    ds = _jit.zeros(K.N_STATE)
    K.derivatives(s, m._pvec, None, m._damper_vec, _jit.zeros(4), 0, ds)
    c_f, _ = K.commanded_coefficients(s, m._pvec)
    rate_f = s[4] + m.params["a1"] * s[5] - s[6]
    assert ds[K.S_COEF_F] == 0.0
    assert ds[K.S_FORCE_F] == pytest.approx((c_f * rate_f) ** 2, rel=1e-12)


def test_a_passive_damper_has_no_force_limit():
    m = HalfTruckModel()
    m.update({**TABLE4_NONLINEAR, "road": 2, "c_sf": 50e3, "F_damper_max": 100.0})
    m.initialize(0.0, 1.0)
    s = _moving_state(m)
    ds = _jit.zeros(K.N_STATE)
    K.derivatives(s, m._pvec, None, m._damper_vec, _jit.zeros(4), 0, ds)
    rate_f = s[4] + m.params["a1"] * s[5] - s[6]
    assert ds[K.S_FORCE_F] == pytest.approx((50e3 * rate_f) ** 2, rel=1e-12)


def test_passive_dampers_take_the_pruned_path_and_move_as_an_unsaturated_external_damper():
    """A passive truck's steps are compiled without the law, the valve's lag and the force limit
    (the kernel gets None for its damper vector); the same truck with external dampers held at
    its c_sf, c_sr, within c_min..c_max and far under the force limit, takes the general path:
    the same force c d' at every stage, so the same motion and indices, bit for bit."""
    base = {**TABLE4_NONLINEAR, "road": 1, "c_sf": 4000.0, "c_sr": 6000.0}
    passive = HalfTruckModel()
    passive.update(base)
    passive.initialize(0.0, 3.0)
    external = HalfTruckModel()
    external.update({**base, "damping": 1, "c_min": 300.0, "c_max": 1e4,
                     "F_damper_max": 1e7})
    external.initialize(0.0, 3.0)
    external.set_input("c_sf_in", 4000.0)
    external.set_input("c_sr_in", 6000.0)
    assert passive._damper_vec is None and external._damper_vec is external._pvec
    passive.advance(3.0)
    external.advance(3.0)
    assert passive.indices() == external.indices()
    assert list(passive.state)[:K.S_COEF_F] == list(external.state)[:K.S_COEF_F]
    assert passive.indices()["damper_force_rms_f"] > 0.0  # the dampers did work


def test_the_integrated_valve_decays_to_its_command_as_the_exponential():
    """With zero gains the law commands c_min whatever the motion: a valve opened to 5000 N s/m
    then closes as c_min + (5000 - c_min) exp(-t / lag), integrated by the model's RK4."""
    lag = 0.015
    m = _model(damper_lag=lag, G_sky_f=0.0, G_sky_r=0.0, G_gnd_f=0.0, G_gnd_r=0.0)
    m.state[K.S_COEF_F] = 5000.0
    for t in (0.004, 0.02, 0.06):
        m.advance(t)
        exact = 300.0 + 4700.0 * math.exp(-t / lag)
        assert m.output("c_f") == pytest.approx(exact, rel=1e-6)
        assert m.output("c_r") == 300.0


def test_the_controller_valve_is_exactly_the_first_order_lag_of_the_held_command():
    lag = 0.02
    c = ControllerModel()
    c.update({**GAINS, "damper_lag": lag})
    c.initialize(0.0, 1.0)
    assert c.output("c_sf") == 300.0  # at rest: c_min
    c.set_input("v_sf", 0.2)
    c.set_input("v_uf", -0.3)
    command = hybrid_coefficient(8000.0, 2000.0, 0.2, -0.3, 300.0, 1e4)
    assert command == pytest.approx((8000 * 0.2 + 2000 * 0.3) / 0.5)
    for t in (0.005, 0.013, 0.05):
        c.advance(t)
        assert c.output("c_sf") == pytest.approx(command + (300.0 - command)
                                                 * math.exp(-t / lag), rel=1e-12)
    snap = c.get_snapshot()
    d = ControllerModel()
    d.set_snapshot(snap)
    assert d.output("c_sf") == c.output("c_sf")


def test_a_lag_under_two_solver_steps_is_refused_naming_the_field():
    with pytest.raises(ModelError, match=r"damper_lag = 0.001 s is under 2 solver steps"):
        _model(damper_lag=0.001)
    _model(damper_lag=0.002)  # two steps of the default 1 ms
    with pytest.raises(ModelError, match=r"damper_lag.*\[0, 0.05\]"):
        _model(damper_lag=0.06)
