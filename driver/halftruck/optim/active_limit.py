"""The active limit: the best any linear controller of the suspension force can do on an ISO road.

The half truck's linear motion about its equilibrium, with an ideal actuator in place of each
damper (its force ``u`` along the suspension, pulling body and wheel together when positive,
as a damper's ``c d'``), is ``x' = A x + B u + E w`` with the eight states

    x = (d_f, d_r, e_f, e_r, y_s', theta', y_uf', y_ur'),

``d`` the suspension extensions, ``e = y_u - y_r`` the tyre extensions and ``w = (y_rf',
y_rr')`` the road's vertical velocities under the wheels. ISO 8608's road of waviness 2 has
``Gd(n) ~ n^-2``: its velocity is white, with the one-sided PSD ``(2 pi n0)^2 Gd(n0) V``
[(m/s)^2/Hz] at speed ``V``. That is the state-space road model, exact for one wheel.

**The controller** is the H2-optimal full-state feedback without road preview (Hrovat 1997,
"Survey of advanced suspension developments and related optimal control applications",
*Automatica* 33 (10), 1781-1817, sections 3-4: the LQG/H2 problem of a quarter car and its
half- and full-car extensions). With the states measured, LQG is LQR: ``u = -K x`` minimises

    J = sum_axles [ sigma(F_w)^2 / W^2 + l_T sigma(d)^2 / T^2 + l_F sigma(u)^2 / F^2 ],

``F_w`` the dynamic wheel load (DLC = sigma(F_w) / W), ``T`` and ``F`` the travel and force
budgets. The weights are the multipliers of "least DLC with the r.m.s. travel at most ``T``
and the r.m.s. force at most ``F`` per axle": the problem is convex in the closed loop's
covariance, so the Lagrange dual (maximised over the multipliers, each dual value one
Riccati solve) reaches the constrained optimum. Sweeping ``F`` at a fixed ``T`` traces the
limit's curve; its surface is the curves over ``T``.

**The model's error, stated**: the LQR sees the two wheels' road velocities as independent
white noises. The rear wheel in truth meets the front's road ``tau = (a1 + a2) / V`` later, and
the road is band-limited (``road_n_min`` .. ``road_n_max``). Every figure this module reports
is therefore the controller's *exact* figure on the true road: the closed loop's frequency
response with the rear input ``exp(-i w tau)`` of the front, integrated over the ISO band as
:mod:`halftruck.model.spectral` does for a passive design, including the tyre damper's force
``c_t (y_u' - y_r')`` the LQR cost leaves out (its road part no controller can act on).
:attr:`LimitPoint.model_figures` are the LQR's own (white, independent) figures; their
difference is the road model's error. A controller that knew the wheelbase delay (preview of
the rear road from the front wheel) could do better still: that is not this limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.integrate import simpson
from scipy.linalg import solve_continuous_are, solve_continuous_lyapunov
from scipy.optimize import minimize

from halftruck_phys.parameters import ISO_N0, ROAD_ISO, defaults, iso_gd_n0
from halftruck_phys.statics import has_air

from halftruck.core.errors import HalftruckError
from halftruck.model.spectral import (POINTS_PER_DECADE, batched_solve, band_grid,
                                      gaussian_figures, reference_model, wk_response)
from halftruck.records.serial import Record

#: The curve's force budgets, as multiples of the passive design's r.m.s. damper force.
FORCE_MULTIPLES = (0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 3.0, 4.0, 6.0)
#: The travel budgets of the surface, as multiples of the passive design's r.m.s. travel.
TRAVEL_MULTIPLES = (0.75, 1.0, 1.25, 1.5)
#: Largest multiplier the dual search may give, in units of a DLC squared (about 3e-3 here: a
#: budget then weighs 3e4 times the objective); a budget it cannot meet shows as not reached.
_MULTIPLIER_MAX = 1e2
#: Least weight of the force squared over the static wheel load squared (in units of a DLC
#: squared): a tenth of it makes the Riccati equation's closed loop come out unstable on the
#: quarter car (measured); this one needs about 500 kN r.m.s. of the white road model's force.
_FORCE_FLOOR = 1e-8


class ActiveLimitError(HalftruckError, ValueError):
    """A design or road the active limit cannot take; the message names the field."""


@dataclass
class LinearPlant:
    """``x' = A x + B u + E w`` and the outputs the limit weighs and reports.

    Attributes
    ----------
    A, B, E : ndarray
        State (n x n), actuator (n x m) and road-velocity (n x m) matrices; ``m`` axles.
    load : ndarray
        Dynamic wheel load per axle, ``F_w = load_x x + load_w w`` [N]: rows (m x n) and the
        road-velocity feedthrough (m x m, the tyre dampers).
    load_w : ndarray
    tyre : ndarray
        The tyre springs' force ``k_t e`` per axle (m x n) [N] (road damage's ``F_t``).
    travel : ndarray
        Suspension extension per axle (m x n) [m].
    accel : ndarray
        Body CG acceleration row (n) [m/s^2 per state]: ``a_s = accel x + accel_u u``.
    accel_u : ndarray
    wheel_loads : ndarray
        Static wheel loads W per axle [N].
    delay : float
        Time [s] the second axle meets the first one's road (0 for one axle).
    """

    A: np.ndarray
    B: np.ndarray
    E: np.ndarray
    load: np.ndarray
    load_w: np.ndarray
    tyre: np.ndarray
    travel: np.ndarray
    accel: np.ndarray
    accel_u: np.ndarray
    wheel_loads: np.ndarray
    delay: float = 0.0

    @property
    def axles(self) -> int:
        return self.B.shape[1]

    def passive_gain(self, c: np.ndarray) -> np.ndarray:
        """The feedback ``K`` (``u = -K x``) of passive dampers ``c`` [N s/m] per axle: the
        damper's force ``c d'`` as an actuator's."""
        rate = self.travel @ self.A  # d' = travel A x (no actuator or road term: d' = G v)
        return -np.asarray(c, dtype=float)[:, None] * rate


def half_truck_plant(params: dict) -> LinearPlant:
    """The half truck of ``params`` (the load case's body, the reference's matrices, linear
    steel springs ``k1``, ``k3``) with actuators in place of its dampers."""
    p = {**defaults(), **params}
    for name in ("k2", "k4"):
        if p[name] != 0.0:
            raise ActiveLimitError(f"{name} = {p[name]:g} N/m^3: the active limit is of a "
                                   f"linear suspension (k2 = k4 = 0)")
    if has_air(p):
        raise ActiveLimitError("spring_f / spring_r = air: the active limit is of a truck "
                               "with linear steel springs")
    rm = reference_model({**p, "gravity": False})
    g = rm.G  # (2, 4): d = G q
    k_s = np.array([p["k1"], p["k3"]])
    k_t, c_t = rm.k_tyre, rm.c_tyre
    m_inv = np.linalg.inv(rm.M)
    n = 8
    # States: d (0:2), e (2:4), v = q' (4:8). The generalised forces: -G' (k_s d + u) on the
    # suspension and -k_t e - c_t (v_u - w) on each wheel.
    a = np.zeros((n, n))
    a[0:2, 4:8] = g
    a[2:4, 6:8] = np.eye(2)
    force_d = -g.T * k_s  # (4, 2)
    force_e = np.zeros((4, 2))
    force_e[2:4] = -np.diag(k_t)
    force_v = np.zeros((4, 4))
    force_v[2:4, 2:4] = -np.diag(c_t)
    a[4:8, 0:2] = m_inv @ force_d
    a[4:8, 2:4] = m_inv @ force_e
    a[4:8, 4:8] = m_inv @ force_v
    b = np.zeros((n, 2))
    b[4:8] = m_inv @ (-g.T)
    e = np.zeros((n, 2))
    e[2:4] = -np.eye(2)
    force_w = np.zeros((4, 2))
    force_w[2:4] = np.diag(c_t)
    e[4:8] = m_inv @ force_w
    load = np.zeros((2, n))
    load[:, 2:4] = np.diag(k_t)
    load[:, 6:8] = np.diag(c_t)
    tyre = np.zeros((2, n))
    tyre[:, 2:4] = np.diag(k_t)
    travel = np.zeros((2, n))
    travel[:, 0:2] = np.eye(2)
    return LinearPlant(A=a, B=b, E=e, load=load, load_w=-np.diag(c_t), tyre=tyre,
                       travel=travel, accel=a[4].copy(), accel_u=b[4].copy(),
                       wheel_loads=np.asarray(rm.wheel_loads, dtype=float),
                       delay=(p["a1"] + p["a2"]) / p["V"])


def quarter_car_plant(m_s: float, m_u: float, k: float, k_t: float, c_t: float = 0.0,
                      g: float = 9.81) -> LinearPlant:
    """A quarter car (sprung and unsprung mass [kg], spring and tyre [N/m], tyre damper
    [N s/m]) with an actuator in place of its damper: states ``(d, e, y_s', y_u')``."""
    a = np.array([[0.0, 0.0, 1.0, -1.0],
                  [0.0, 0.0, 0.0, 1.0],
                  [-k / m_s, 0.0, 0.0, 0.0],
                  [k / m_u, -k_t / m_u, 0.0, -c_t / m_u]])
    b = np.array([[0.0], [0.0], [-1.0 / m_s], [1.0 / m_u]])
    e = np.array([[0.0], [-1.0], [0.0], [c_t / m_u]])
    return LinearPlant(A=a, B=b, E=e, load=np.array([[0.0, k_t, 0.0, c_t]]),
                       load_w=np.array([[-c_t]]), tyre=np.array([[0.0, k_t, 0.0, 0.0]]),
                       travel=np.array([[1.0, 0.0, 0.0, 0.0]]), accel=a[2].copy(),
                       accel_u=b[2].copy(), wheel_loads=np.array([(m_s + m_u) * g]))


def road_velocity_psd(params: dict) -> float:
    """The one-sided PSD [(m/s)^2/Hz] of the vertical road velocity under a wheel of the ISO
    8608 road of ``params`` at its speed: white for waviness 2 (the state-space road model)."""
    p = {**defaults(), **params}
    if p["road"] != ROAD_ISO:
        raise ActiveLimitError(f"road = {p['road']}: the active limit is on an ISO 8608 road")
    if p["road_waviness"] != 2.0:
        raise ActiveLimitError(f"road_waviness = {p['road_waviness']:g}: the active limit's "
                               f"road model is ISO 8608's waviness 2 (a white road velocity)")
    return (2.0 * math.pi * ISO_N0) ** 2 * iso_gd_n0(p) * float(p["V"])


@dataclass
class Budget:
    """r.m.s. travel [m] and actuator force [N] allowed per axle (None: not limited)."""

    travel: np.ndarray | None
    force: np.ndarray


def lqr_weights(plant: LinearPlant, weights: np.ndarray,
                budget: Budget) -> tuple[np.ndarray, np.ndarray]:
    """The state and input weights ``(Q, R)`` of cost ``sum sigma(F_w)^2 / W^2 + l_T
    sigma(d)^2 / T^2 + l_F sigma(u)^2 / F^2`` with ``weights = (l_T per axle, l_F per axle)``
    (``l_T`` ignored without a travel budget)."""
    m = plant.axles
    load_x = plant.load / plant.wheel_loads[:, None]
    q = load_x.T @ load_x
    if budget.travel is not None:
        t = plant.travel / np.asarray(budget.travel)[:, None]
        q = q + t.T @ np.diag(weights[:m]) @ t
    r_diag = weights[m:] / np.asarray(budget.force) ** 2
    # One axle's force priced 1e12 times the other's is as good as free: the Riccati solver
    # refuses an R that is numerically singular.
    return q, np.diag(np.maximum(r_diag, _R_SPREAD * r_diag.max()))


def lqr_gain(plant: LinearPlant, weights: np.ndarray, budget: Budget) -> np.ndarray:
    """The LQR gain ``K`` (force ``u = -K x``) of the cost of :func:`lqr_weights`."""
    q, r = lqr_weights(plant, weights, budget)
    return np.linalg.solve(r, plant.B.T @ riccati(plant.A, plant.B, q, r))


#: Relative residual under which the Hamiltonian's eigenvector solution of the Riccati
#: equation is taken (else scipy's Schur-based solver decides).
_CARE_RESIDUAL = 1e-9


def riccati(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """The stabilising solution ``P`` of ``A'P + PA - P B R^-1 B' P + Q = 0``: from the stable
    eigenvectors of the Hamiltonian ``[[A, -B R^-1 B'], [-Q, -A']]`` (MacFarlane 1963; for
    the half truck's 8 states some 8 times faster than ``scipy.linalg.solve_continuous_are``), checked by
    its residual and its closed loop, and by scipy's solver where that check fails."""
    n = a.shape[0]
    g = b @ np.linalg.solve(r, b.T)
    ham = np.block([[a, -g], [-q, -a.T]])
    try:
        values, vectors = np.linalg.eig(ham)
        stable = vectors[:, values.real < 0.0]
        if stable.shape[1] == n:
            p = np.real(stable[n:] @ np.linalg.inv(stable[:n]))
            p = 0.5 * (p + p.T)
            residual = a.T @ p + p @ a - p @ g @ p + q
            scale = np.abs(q).max() + np.abs(p @ g @ p).max()
            if (np.abs(residual).max() <= _CARE_RESIDUAL * scale
                    and np.all(np.linalg.eigvals(a - g @ p).real < 0.0)):
                return p
    except np.linalg.LinAlgError:
        pass
    return solve_continuous_are(a, b, q, r)


def model_figures(plant: LinearPlant, gain: np.ndarray, psd: float) -> dict:
    """The LQR model's own r.m.s. figures of ``u = -K x``: white, independent road velocities of
    one-sided PSD ``psd`` under each wheel, the tyre dampers' road feedthrough left out."""
    a_cl = plant.A - plant.B @ gain
    if not np.all(np.linalg.eigvals(a_cl).real < 0.0):
        raise ActiveLimitError("the closed loop is unstable: no stationary figures")
    cov = solve_continuous_lyapunov(a_cl, -0.5 * psd * plant.E @ plant.E.T)

    def rms(rows):
        return np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", rows, cov, rows), 0.0))

    return {"dlc": rms(plant.load) / plant.wheel_loads, "travel": rms(plant.travel),
            "force": rms(gain)}


def exact_figures(plant: LinearPlant, gain: np.ndarray, params: dict,
                  points_per_decade: int = POINTS_PER_DECADE) -> dict:
    """The exact stationary figures of ``u = -K x`` on the true ISO road of ``params``: the
    rear wheel meeting the front's road :attr:`LinearPlant.delay` later, over the ISO band,
    the tyre dampers included (the closed loop's frequency response, as
    :mod:`halftruck.model.spectral` does for a passive design).

    Returns
    -------
    dict
        ``dlc``, ``travel`` [m] and ``force`` [N] per axle (arrays), and for the half truck
        the named figures of :func:`~halftruck.model.spectral.gaussian_figures` with
        ``ride_rms_w`` [m/s^2], ``travel_rms_f``, ``travel_rms_r``.
    """
    p = {**defaults(), **params}
    road_velocity_psd(p)  # the road's checks
    n, gd = band_grid(p, points_per_decade)
    omega = 2.0 * np.pi * n * float(p["V"])
    m = plant.axles
    road = np.ones((omega.size, m), dtype=complex)  # road heights per unit front height
    if m == 2:
        road[:, 1] = np.exp(-1j * omega * plant.delay)
    w = 1j * omega[:, None] * road  # the road velocities
    a_cl = plant.A - plant.B @ gain
    system = 1j * omega[:, None, None] * np.eye(a_cl.shape[0]) - a_cl
    x = batched_solve(system, w @ plant.E.T)
    u = -x @ gain.T
    a_s = x @ plant.accel + u @ plant.accel_u
    responses = {"load": x @ plant.load.T + w @ plant.load_w.T, "tyre": x @ plant.tyre.T,
                 "travel": x @ plant.travel.T, "force": u,
                 "a_w": (wk_response(omega / (2.0 * np.pi)) * a_s)[:, None]}
    sigma = {k: np.sqrt(simpson(np.abs(v) ** 2 * gd[:, None], x=n, axis=0))
             for k, v in responses.items()}
    out = {"dlc": sigma["load"] / plant.wheel_loads, "travel": sigma["travel"],
           "force": sigma["force"]}
    if m == 2:
        out.update(gaussian_figures(sigma["load"], sigma["tyre"], plant.wheel_loads,
                                    float(p["rho"])))
        out.update(ride_rms_w=float(sigma["a_w"][0]), travel_rms_f=float(sigma["travel"][0]),
                   travel_rms_r=float(sigma["travel"][1]))
    return out


def _dual(plant: LinearPlant, budget: Budget, psd: float, start: np.ndarray | None):
    """The multipliers maximising the Lagrange dual of "least sum of DLC^2 within the budget"
    on the LQR model, and the gain they give."""
    m = plant.axles
    travel_on = budget.travel is not None
    scale = 1.0  # set from the first evaluation: the objective then is of order one

    best = {"value": math.inf, "z": None, "gain": None}

    def negative_dual(z):
        lam = np.exp(z)
        weights = np.concatenate([lam[:m] if travel_on else np.zeros(m), lam[-m:]])
        try:
            gain = lqr_gain(plant, weights, budget)
            fig = model_figures(plant, gain, psd)
        except (ValueError, np.linalg.LinAlgError):
            # An extreme weighting the Riccati solver cannot take (or an unstable loop): far
            # worse than any solved point, and downhill towards smaller multipliers.
            return _FAILED, np.ones_like(z)
        used_f = (fig["force"] / budget.force) ** 2
        value = float(np.sum(fig["dlc"] ** 2)) + float(np.sum(lam[-m:] * (used_f - 1.0)))
        grad_f = lam[-m:] * (used_f - 1.0)
        grad = grad_f
        if travel_on:
            used_t = (fig["travel"] / budget.travel) ** 2
            value += float(np.sum(lam[:m] * (used_t - 1.0)))
            grad = np.concatenate([lam[:m] * (used_t - 1.0), grad_f])
        if -value / scale < best["value"]:
            best.update(value=-value / scale, z=np.array(z), gain=gain)
        return -value / scale, -grad / scale

    n_var = 2 * m if travel_on else m
    # In log space a multiplier at its floor has no gradient left: each search starts with
    # every multiplier at least _START (in units of a DLC squared), from where it can fall.
    z0 = np.zeros(n_var) if start is None else np.log(np.maximum(start, _START))
    top = math.log(_MULTIPLIER_MAX)
    floors = _FORCE_FLOOR * (np.asarray(budget.force) / plant.wheel_loads) ** 2
    bounds = ([(math.log(_FREE), top)] * (m if travel_on else 0)
              + [(math.log(f), top) for f in floors])
    z0 = np.clip(z0, [b[0] for b in bounds], [b[1] for b in bounds])
    first = negative_dual(z0)[0]
    if first == _FAILED:
        raise ActiveLimitError("the Riccati equation of the limit's first weighting has no "
                               "stabilising solution: no limit at this budget")
    scale = max(abs(first), 1e-12)
    best["value"] = math.inf  # values from here on are on the final scale
    minimize(negative_dual, z0, jac=True, method="L-BFGS-B", bounds=bounds,
             options={"maxiter": 200, "ftol": 1e-13, "gtol": 1e-10})
    # The best dual value evaluated (the last iterate, unless a step failed).
    return np.exp(best["z"]), best["gain"]


@dataclass
class LimitPoint(Record):
    """The active limit at one budget: the optimal controller's exact figures.

    Attributes
    ----------
    travel_budget : list of float or None
        r.m.s. travel allowed per axle [m] (None: not limited).
    force_budget : list of float
        r.m.s. actuator force allowed per axle [N].
    figures : dict
        :func:`exact_figures` of the controller on the true road (per-axle lists, and the
        half truck's named figures).
    model_figures : dict
        The LQR model's own figures (white, independent wheel inputs): the road model's error
        is their difference from ``figures``.
    multipliers : list of float
        The dual's travel (when limited) and force multipliers.
    """

    travel_budget: list | None
    force_budget: list
    figures: dict
    model_figures: dict
    multipliers: list
    gain: list = field(default_factory=list)
    reached: bool = True
    carried: bool = False


def combined_dlc(dlc) -> float:
    """``sqrt(mean(DLC^2))`` over the axles of ``dlc``: the limit's objective as one DLC."""
    dlc = list(dlc)
    return math.sqrt(sum(v * v for v in dlc) / len(dlc))


#: How close the exact figures of a binding budget come to it (relative), and the rounds of
#: the search that corrects the LQR model's budgets for the road model's error.
BUDGET_TOLERANCE = 1e-4
_BUDGET_ROUNDS = 12
#: Frequency points per decade of the correction rounds' exact figures (the final figures
#: take the default grid): the closed loops are well damped, and this grid's figures agree
#: with the default's to 1e-6.
_ROUND_POINTS = 400
#: Below this a multiplier is at its bound: its budget does not bind.
_FREE = 1e-9
#: Least ratio of one axle's force weight to the other's the Riccati equation is given.
_R_SPREAD = 1e-12
#: The negated dual value given to a weighting the Riccati solver cannot take.
_FAILED = 1e12
#: Least multiplier a search starts from (see :func:`_dual`).
_START = 1e-5
#: A model budget this many times the requested one is not corrected further.
_RUNAWAY = 4.0


def limit_point(plant: LinearPlant, params: dict, force: np.ndarray,
                travel: np.ndarray | None = None, start=None) -> LimitPoint:
    """The least DLC (the sum of both axles' squares) of the LQR family's controllers with
    exact r.m.s. force at most ``force`` [N] and exact r.m.s. travel at most ``travel`` [m] per
    axle (None: free) on the true road.

    The dual is solved on the LQR model; its budgets are then corrected, round by round, by
    the ratio of the requested to the exact figure of each binding one, until the exact
    figures meet them to :data:`BUDGET_TOLERANCE`.
    """
    psd = road_velocity_psd(params)
    force = np.asarray(force, dtype=float)
    travel = None if travel is None else np.asarray(travel, dtype=float)
    budget = Budget(travel=None if travel is None else travel.copy(), force=force.copy())
    m = plant.axles
    for _ in range(_BUDGET_ROUNDS):
        lam, gain = _dual(plant, budget, psd, start)
        start = lam
        exact = exact_figures(plant, gain, params, _ROUND_POINTS)
        model = model_figures(plant, gain, psd)
        wanted = [(budget.force, force, exact["force"], model["force"], lam[-m:])]
        if travel is not None:
            wanted.append((budget.travel, travel, exact["travel"], model["travel"], lam[:m]))
        worst = 0.0
        at_top = False
        for model_budget, target, got, in_model, mult in wanted:
            for j in range(m):
                # A budget binds when exceeded, or when its multiplier is on and the model's
                # budget has not run away (the band-limited road can cap a figure below a
                # budget the white model would exceed: the force of a stiff actuator).
                binding = got[j] > target[j] or (mult[j] > _FREE
                                                 and model_budget[j] < _RUNAWAY * target[j])
                if binding:
                    worst = max(worst, abs(got[j] / target[j] - 1.0))
                    at_top = at_top or (got[j] > target[j] * (1.0 + BUDGET_TOLERANCE)
                                        and mult[j] >= 0.999 * _MULTIPLIER_MAX)
                    # From the model's own figure: a budget the model met with room to spare
                    # (its multiplier off) moves to where the exact figure meets the target.
                    model_budget[j] = in_model[j] * target[j] / got[j]
        if worst <= BUDGET_TOLERANCE or at_top:
            break  # met, or a budget still exceeded at the largest multiplier: none meets it
    exact = exact_figures(plant, gain, params)
    model = model_figures(plant, gain, psd)
    # Not reached: no controller within the force keeps the travel (the multipliers ran to
    # their bound and a budget is still exceeded).
    slack = 1.0 + 10.0 * BUDGET_TOLERANCE
    reached = bool(np.all(exact["force"] <= force * slack)
                   and (travel is None or np.all(exact["travel"] <= travel * slack)))
    return LimitPoint(
        travel_budget=None if travel is None else [float(v) for v in travel],
        force_budget=[float(v) for v in force],
        figures=_plain(exact), model_figures=_plain(model),
        multipliers=[float(v) for v in lam], gain=gain.tolist(), reached=reached)


def _plain(d: dict) -> dict:
    return {k: (v.tolist() if isinstance(v, np.ndarray) else float(v)) for k, v in d.items()}


def passive_point(plant: LinearPlant, params: dict, dampers: np.ndarray) -> dict:
    """The exact figures of passive dampers ``dampers`` [N s/m] per axle by the same
    closed-loop path (their force as the actuator's)."""
    return _plain(exact_figures(plant, plant.passive_gain(dampers), params))


def limit_curve(plant: LinearPlant, params: dict, forces: list, travel=None) -> list:
    """:func:`limit_point` at each force budget of ``forces`` (per-axle arrays, rising), the
    travel budget ``travel`` held; each point's search starts from the last one's multipliers,
    and again from the default ones where that does not reach the budget. Where neither does
    but a smaller budget was reached, that controller meets this budget too: it is carried
    (``carried``), a bound on the limit the search could not better."""
    out, start = [], None
    for force in forces:
        point = limit_point(plant, params, force, travel, start)
        if not point.reached and start is not None:
            point = limit_point(plant, params, force, travel, None)
        previous = next((p for p in reversed(out) if p.reached), None)
        if not point.reached and previous is not None:
            point = replace(previous, force_budget=point.force_budget, carried=True)
        start = np.asarray(point.multipliers)
        out.append(point)
    return out
