"""The active limit against closed forms and the published quarter-car figures.

The quarter car is the study's front corner (the issue's reduction): 4969 kg on 450 kg, the
passive optimum's 324.9 kN/m spring, a 101.115 kN/m tyre without damping, ISO 8608 class C at
80 km/h. The closed form is the table integral of a fourth-order rational spectrum (James,
Nichols and Phillips 1947; Newland, *Random Vibrations*, appendix 1) under white road velocity:
independent of the Lyapunov and Riccati solvers the module uses.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from halftruck.model.road_spec import parse_road
from halftruck.model.spectral import spectral_figures
from halftruck.optim import active_limit as AL

M_S, M_U, K_S, K_T = 4969.0, 450.0, 324.9e3, 101115.0
W = (M_S + M_U) * 9.81
ROAD = {**parse_road("iso:C").params, "V": 80 / 3.6}


def table_integral(num, den, psd):
    """Variance of the output of ``num(s) / den(s)`` (ascending coefficients B0..B3, A0..A4)
    driven by white noise of one-sided PSD ``psd`` per Hz (two-sided per rad/s: psd / 4 pi)."""
    b0, b1, b2, b3 = (list(num) + [0.0] * 4)[:4]
    a0, a1, a2, a3, a4 = den
    top = (a0 * b3**2 * (a0 * a3 - a1 * a2) + a0 * a1 * a4 * (2 * b1 * b3 - b2**2)
           - a0 * a3 * a4 * (b1**2 - 2 * b0 * b2) + a4 * b0**2 * (a1 * a4 - a2 * a3))
    bottom = a0 * a4 * (a0 * a3**2 + a1**2 * a4 - a1 * a2 * a3)
    return math.pi * psd / (4 * math.pi) * top / bottom


def passive_closed_forms(c):
    """DLC, travel [m] and damper force [N] r.m.s. of the passive quarter car with damper
    ``c`` under white road velocity, from its transfer functions derived by hand:
    ``Delta = m_s m_u s^4 + (m_s + m_u) c s^3 + ((m_s + m_u) k + k_t m_s) s^2 + k_t c s + k_t k``,
    ``e / y_r' = -(m_s m_u s^3 + (m_s + m_u) c s^2 + (m_s + m_u) k s) / Delta``,
    ``d / y_r' = -m_s k_t s / Delta``."""
    psd = AL.road_velocity_psd(ROAD)
    den = [K_T * K_S, K_T * c, (M_S + M_U) * K_S + K_T * M_S, (M_S + M_U) * c, M_S * M_U]
    tyre = table_integral([0.0, -(M_S + M_U) * K_S, -(M_S + M_U) * c, -M_S * M_U], den, psd)
    travel = table_integral([0.0, -M_S * K_T], den, psd)
    force = table_integral([0.0, 0.0, -c * M_S * K_T], den, psd)
    return K_T * math.sqrt(tyre) / W, math.sqrt(travel), math.sqrt(force)


def closed_loop_cost(plant, gain, weights, budget, psd):
    """The LQR's Lagrangian for gain ``gain`` by the table integral of each output's transfer
    function (``scipy.signal.ss2tf`` of the closed loop): no Lyapunov, no Riccati."""
    a_cl = plant.A - plant.B @ gain
    if not np.all(np.linalg.eigvals(a_cl).real < 0):
        return math.inf
    rows = [(plant.load[0] / W, 1.0), (plant.travel[0] / budget.travel[0], weights[0]),
            (-gain[0] / budget.force[0], weights[1])]
    total = 0.0
    for row, weight in rows:
        num, den = signal.ss2tf(a_cl, plant.E, row[None, :], np.zeros((1, 1)))
        num = np.trim_zeros(num[0], "f")[::-1]  # ascending
        total += weight * table_integral(num, den[::-1] / den[0] * den[0], psd)
    return total


@pytest.mark.parametrize("c", [20e3, 60e3])
def test_the_passive_quarter_car_matches_its_closed_form(c):
    plant = AL.quarter_car_plant(M_S, M_U, K_S, K_T)
    closed = passive_closed_forms(c)
    model = AL.model_figures(plant, plant.passive_gain(np.array([c])),
                             AL.road_velocity_psd(ROAD))
    assert model["dlc"][0] == pytest.approx(closed[0], rel=1e-9)
    assert model["travel"][0] == pytest.approx(closed[1], rel=1e-9)
    assert model["force"][0] == pytest.approx(closed[2], rel=1e-9)
    # On the band-limited ISO road (0.011-2.83 cycle/m) the figures are a little lower.
    exact = AL.passive_point(plant, ROAD, np.array([c]))
    assert 0.99 < exact["dlc"][0] / closed[0] < 1.0


def test_the_passive_quarter_car_is_the_published_point():
    """The issue's figures of the passive optimum's damper, 60 kN s/m: DLC 0.060, 7.1 mm of
    r.m.s. travel, 1.85 kN of r.m.s. damper force."""
    plant = AL.quarter_car_plant(M_S, M_U, K_S, K_T)
    exact = AL.passive_point(plant, ROAD, np.array([60e3]))
    assert round(exact["dlc"][0], 3) == 0.060
    assert round(exact["travel"][0] * 1e3, 1) == 7.1
    assert round(exact["force"][0] / 1e3, 2) == 1.85


def test_the_lqr_gain_minimises_the_closed_form_lagrangian():
    """No static full-state gain near the Riccati one has a lower Lagrangian by the table
    integral: the LQR is the optimum of the weighted problem, checked without its solver."""
    plant = AL.quarter_car_plant(M_S, M_U, K_S, K_T)
    psd = AL.road_velocity_psd(ROAD)
    budget = AL.Budget(travel=np.array([7.1e-3]), force=np.array([1.85e3]))
    weights = np.array([2e-3, 2e-3])
    gain = AL.lqr_gain(plant, weights, budget)
    best = closed_loop_cost(plant, gain, weights, budget, psd)
    lyapunov = AL.model_figures(plant, gain, psd)
    assert best == pytest.approx(lyapunov["dlc"][0] ** 2
                                 + weights[0] * (lyapunov["travel"][0] / 7.1e-3) ** 2
                                 + weights[1] * (lyapunov["force"][0] / 1.85e3) ** 2, rel=1e-8)
    rng = np.random.default_rng(5)
    for _ in range(200):
        trial = gain * (1.0 + 0.05 * rng.standard_normal(gain.shape))
        assert closed_loop_cost(plant, trial, weights, budget, psd) >= best * (1 - 1e-12)


def test_the_quarter_car_limit_reproduces_the_published_lqr_points():
    """The issue's LQR figures (white road model, travel free): DLC 0.021 at 3.6 kN r.m.s.,
    0.012 at 6.1 kN, 0.002 with a negligible force weight (and 500 kN of force). Their forces
    are the white model's r.m.s.: on the band-limited road the same controllers need less."""
    plant = AL.quarter_car_plant(M_S, M_U, K_S, K_T)
    psd = AL.road_velocity_psd(ROAD)
    for force, published in ((3.6e3, 0.021), (6.1e3, 0.012)):
        _, gain = AL._dual(plant, AL.Budget(None, np.array([force])), psd, None)
        model = AL.model_figures(plant, gain, psd)
        assert model["force"][0] == pytest.approx(force, rel=1e-4)
        assert round(model["dlc"][0], 3) == published
    cheap = AL.lqr_gain(plant, np.array([0.0, AL._FORCE_FLOOR]), AL.Budget(None, np.array([W])))
    model = AL.model_figures(plant, cheap, psd)
    assert 400e3 < model["force"][0] < 600e3  # "only with 500 kN of r.m.s. force"
    assert round(model["dlc"][0], 3) == 0.002


def test_the_limit_lies_below_the_passive_point_and_falls_with_force():
    plant = AL.quarter_car_plant(M_S, M_U, K_S, K_T)
    passive = AL.passive_point(plant, ROAD, np.array([60e3]))
    travel = np.array(passive["travel"])
    dlcs = []
    for multiple in (1.0, 2.0, 4.0):
        point = AL.limit_point(plant, ROAD, np.array(passive["force"]) * multiple, travel)
        # The exact figures meet the budgets (the road model's error corrected).
        assert point.figures["travel"][0] <= travel[0] * (1 + AL.BUDGET_TOLERANCE)
        assert point.figures["force"][0] <= passive["force"][0] * multiple * (1 + 1e-4)
        dlcs.append(point.figures["dlc"][0])
    assert dlcs[0] < passive["dlc"][0]
    assert dlcs[0] > dlcs[1] >= dlcs[2]


def test_the_half_truck_plant_gives_the_spectral_figures_of_a_passive_design():
    """Two independent paths to the same numbers: the state space with the dampers as feedback
    and the reference's second-order matrices with the rear road delayed (spectral)."""
    p = {**ROAD, "k1": 324.9e3, "k3": 300e3, "k2": 0.0, "k4": 0.0, "c_sf": 60e3, "c_sr": 40e3}
    plant = AL.half_truck_plant(p)
    mine = AL.passive_point(plant, p, np.array([60e3, 40e3]))
    theirs = spectral_figures(p).figures
    for name in ("dlc_f", "dlc_r", "road_damage", "road_stress_f", "ride_rms_w",
                 "travel_rms_f", "travel_rms_r"):
        assert mine[name] == pytest.approx(theirs[name], rel=1e-9), name


def test_the_half_truck_limit_is_refused_for_what_it_does_not_model():
    with pytest.raises(AL.ActiveLimitError, match="k2 = 0.5"):
        AL.half_truck_plant({**ROAD, "k2": 0.5})
    with pytest.raises(AL.ActiveLimitError, match="road_waviness = 2.5"):
        AL.road_velocity_psd({**ROAD, "road_waviness": 2.5})
    with pytest.raises(AL.ActiveLimitError, match="road = 1"):
        AL.road_velocity_psd({"road": 1})


def test_the_hamiltonian_riccati_solution_solves_the_equation_as_well_as_scipys():
    """The Hamiltonian-eigenvector solution on the half truck, at weightings from even to the
    force floor: it satisfies the Riccati equation at least as closely as scipy's Schur
    solver (which at the floor leaves a residual of 1e-7), stabilises the loop, and its
    controller has scipy's figures."""
    from scipy.linalg import solve_continuous_are

    plant = AL.half_truck_plant({**ROAD, "k1": 324.9e3, "k3": 300e3, "k2": 0.0, "k4": 0.0})
    psd = AL.road_velocity_psd(ROAD)
    budget = AL.Budget(travel=np.array([7e-3, 8e-3]), force=np.array([2e3, 2e3]))
    for weights in ([1e-3, 1e-3, 1e-3, 1e-3], [0.0, 0.0, AL._FORCE_FLOOR, 1e-2],
                    [1e1, 1e-5, 1e2, 1e2]):
        q, r = AL.lqr_weights(plant, np.array(weights), budget)
        g = plant.B @ np.linalg.solve(r, plant.B.T)

        def residual(p):
            res = plant.A.T @ p + p @ plant.A - p @ g @ p + q
            return np.abs(res).max() / (np.abs(q).max() + np.abs(p @ g @ p).max())

        mine = AL.riccati(plant.A, plant.B, q, r)
        theirs = solve_continuous_are(plant.A, plant.B, q, r)
        assert residual(mine) <= max(1e-12, residual(theirs))
        assert np.all(np.linalg.eigvals(plant.A - g @ mine).real < 0)
        figures = [AL.model_figures(plant, np.linalg.solve(r, plant.B.T @ p), psd)
                   for p in (mine, theirs)]
        for name in ("dlc", "travel", "force"):
            np.testing.assert_allclose(figures[0][name], figures[1][name], rtol=1e-5)
