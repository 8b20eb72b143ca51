"""Independent reference: the half truck integrated directly with scipy's ``solve_ivp``.

Written from the study's eqs. (1)-(7) in matrix form, separately from the FMU's physics::

    M q'' + C q' + K q + f_nl(q) + M g e = B_k u(t) + B_c u'(t),   q = [y_s, theta, y_uf, y_ur]

with suspension deflections ``d = G q`` (``G = [[1, a1, -1, 0], [1, -a2, 0, -1]]``), so that
``K = G' diag(k1, k3) G + diag(0, 0, k_tf, k_tr)``, ``C`` likewise with the dampers, and
``f_nl = G' [k2 d_f^3, k4 d_r^3]``. Springs have zero force at zero deflection (the study's
convention); gravity ``g e`` (``e = [1, 0, 1, 1]``) acts only in preloaded mode, whose static
equilibrium is found here by a root solve of the full 4-DOF system, and whose outputs are
deviations from it.

**The load on the road** is the force the tyre pushes the road down with, which by Newton's
third law is the force ``T = k_t (y_r - y_u) + c_t (y_r' - y_u')`` it pushes the wheel up with
in absolute coordinates. In preloaded mode ``T`` is the whole load; in paper mode the dynamics
leave gravity out, and the road also carries the static wheel load ``W`` from this module's own
equilibrium under gravity: ``P = W + T``. **A tyre cannot pull:** in preloaded mode the wheel
leaves the road when ``T`` would become negative and flies (``T = 0``) until ``T`` would be
positive again. :meth:`ReferenceModel.simulate` finds each lift-off and touch-down as a
terminal ``solve_ivp`` event and switches the tyre's force law there, so every piece is
integrated smoothly. Paper mode keeps the study's linear tyre.

It imports none of the FMU's dynamics, filter or index code: only the parameter table and the
ISO 8041 Wk parameters (data) and the road profiles (inputs), which are tested against their own
definitions. The ISO 2631-1 weighting is its own: the standard's four transfer functions as
polynomials, each realised by ``scipy.signal.tf2ss`` and connected in series, its states
integrated with the motion (with one more state for the exponential running r.m.s. behind
MTVV). Static wheel loads come from its own root solve of the equilibrium under gravity.
Indices are computed from the dense trajectory with their textbook formulas.

**An external road** (``road = 6``) is any function of time giving the road under both wheels
(``road_input``); the reference then reads nothing of the road code, e.g. the road FMU's own
outputs recorded through an FMI host. **Semi-active dampers** (``damping = 2``) are written here
as forces, not coefficients: each damper delivers, of the forces it can give at its extension
rate ``v_rel`` (between ``c_min v_rel`` and ``c_max v_rel``), the one nearest the force the
ideal sky-hook and ground-hook dampers would put between body and wheel, ``G_sky v_s - G_gnd
v_u`` (Karnopp et al. 1974; Valasek et al. 1997). A real valve lags: with ``damper_lag > 0``
the coefficient that force implies at the rate (``c_min`` where the rate is zero) is the
command, and the damper's coefficient is a state following it at that first-order lag. A
semi-active damper's force saturates at ``+-F_damper_max``.
"""

from __future__ import annotations

import numpy as np
from scipy import signal
from scipy.integrate import simpson, solve_ivp
from scipy.optimize import root

from halftruck_phys.comfort import MTVV_TAU, WK_PARAMETERS
from halftruck_phys.parameters import G as GRAVITY
from halftruck_phys.parameters import (DAMPING_CONTROLLED, DAMPING_PASSIVE, ROAD_BUMP,
                                       ROAD_EXTERNAL, ROAD_PROFILE, ROAD_SINE, SAMPLED_ROADS,
                                       defaults)
from halftruck_phys.roads import (random_road_length_needed, road_param_vector,
                                  road_table, sampled_road)

from halftruck.model.reference_air import (P_ATM, ReferenceAirSpring, air_axles,
                                           reference_load_case)
from halftruck.records.simulation import SimulationRun
from halftruck.records.profile import profile_points


def wk_sections_tf(par: dict = WK_PARAMETERS) -> list[tuple[np.ndarray, np.ndarray]]:
    """ISO 2631-1 / ISO 8041 Wk as four ``(numerator, denominator)`` polynomials in s.

    High pass, low pass, acceleration-velocity transition and upward step, written from the
    standard's formulas (the gain K multiplies the last).
    """
    w = {k: 2.0 * np.pi * par[k] for k in ("f1", "f2", "f3", "f4", "f5", "f6")}
    return [
        (np.array([1.0, 0.0, 0.0]), np.array([1.0, w["f1"] / par["Q1"], w["f1"] ** 2])),
        (np.array([w["f2"] ** 2]), np.array([1.0, w["f2"] / par["Q2"], w["f2"] ** 2])),
        (np.array([1.0 / w["f3"], 1.0]),
         np.array([1.0 / w["f4"] ** 2, 1.0 / (par["Q4"] * w["f4"]), 1.0])),
        (par["K"] * np.array([1.0 / w["f5"] ** 2, 1.0 / (par["Q5"] * w["f5"]), 1.0])
         * (w["f5"] / w["f6"]) ** 2,
         np.array([1.0 / w["f6"] ** 2, 1.0 / (par["Q6"] * w["f6"]), 1.0])),
    ]


_standard_wk = []  # the standard Wk's matrices, built once (ReferenceModel needs them each time)


def wk_state_space(par: dict = WK_PARAMETERS):
    """(A, B, C, D) of Wk: each section by ``scipy.signal.tf2ss``, connected in series.

    The standard weighting's matrices are built once per process and shared (read-only)."""
    if par is WK_PARAMETERS:
        if not _standard_wk:
            _standard_wk.append(tuple(_readonly(m) for m in _wk_state_space(par)))
        return _standard_wk[0]
    return _wk_state_space(par)


def _readonly(m: np.ndarray) -> np.ndarray:
    m.setflags(write=False)
    return m


def _wk_state_space(par: dict):
    a = np.zeros((0, 0))
    b = np.zeros((0, 1))
    c = np.zeros((1, 0))
    d = np.ones((1, 1))
    for num, den in wk_sections_tf(par):
        a2, b2, c2, d2 = signal.tf2ss(num, den)
        # Series: u -> (a, b, c, d) -> (a2, b2, c2, d2).
        n1, n2 = a.shape[0], a2.shape[0]
        a = np.block([[a, np.zeros((n1, n2))], [b2 @ c, a2]])
        b = np.vstack([b, b2 @ d])
        c = np.hstack([d2 @ c, c2])
        d = d2 @ d
    return a, b, c, d


class HeldRoad:
    """A road held constant between communication points: what a co-simulation host without
    input derivatives passes. ``rows[k]`` (y_rf, y_rf', y_rr, y_rr') holds on ``[times[k],
    times[k + 1])``; :meth:`ReferenceModel.simulate` integrates each such piece apart, with
    the piece's own row at both of its ends."""

    def __init__(self, times, rows):
        self.times = np.asarray(times, dtype=float)
        self.rows = np.asarray(rows, dtype=float).reshape(-1, 4)
        if len(self.times) != len(self.rows) or len(self.times) < 2:
            raise ValueError("a held road needs one row per communication point, at least 2")
        self.breakpoints = tuple(self.times[1:-1])

    def __call__(self, t) -> np.ndarray:
        k = np.searchsorted(self.times, np.atleast_1d(t), side="right") - 1
        return self.rows[np.clip(k, 0, len(self.rows) - 1)]


class ReferenceModel:
    """Matrix-form half truck for ``solve_ivp``.

    Parameters
    ----------
    params : dict
        Parameters (SI) over the defaults; see ``halftruck_phys.parameters``. ``damping``
        0 (passive) or 2 (the semi-active law, written here as forces).
    road_input : callable, optional
        For ``road = 6`` (external): ``t`` (array [s]) -> array (n, 4) of y_rf [m], y_rf'
        [m/s], y_rr [m], y_rr' [m/s].
    """

    def __init__(self, params: dict | None = None, road_input=None):
        p = defaults()
        p.update(params or {})
        self.p = p
        body = reference_load_case(p)  # the load case's body: its own composition
        a1, a2 = body["a1"], body["a2"]
        self.body = body
        self.G = np.array([[1.0, a1, -1.0, 0.0], [1.0, -a2, 0.0, -1.0]])
        self.M = np.diag([body["m_s"], body["I_s"], p["m_uf"], p["m_ur"]])
        self.air_axles = air_axles(p)
        if self.air_axles and not p["gravity"]:
            raise ValueError("an air spring needs gravity = true: it is levelled for its load")
        # The lever rule: the static shares of the body weight on the front and rear spring.
        weight = GRAVITY * body["m_s"]
        self.spring_loads = np.array([weight * a2, weight * a1]) / (a1 + a2)
        self.air = {i: ReferenceAirSpring(p, "fr"[i], self.spring_loads[i])
                    for i in self.air_axles}
        ks = np.diag([0.0 if i in self.air else p[k] for i, k in enumerate(("k1", "k3"))])
        damping = int(p.get("damping", DAMPING_PASSIVE))
        if damping not in (DAMPING_PASSIVE, DAMPING_CONTROLLED):
            raise ValueError(f"damping = {damping}: the reference has passive (0) and "
                             f"controlled (2) dampers")
        self.controlled = damping == DAMPING_CONTROLLED
        self.lag = float(p["damper_lag"]) if self.controlled else 0.0
        self.n_valves = 2 if self.lag > 0.0 else 0
        # The body points above the axles, whose absolute velocities a sky-hook reads.
        self.body_points = np.array([[1.0, a1, 0.0, 0.0], [1.0, -a2, 0.0, 0.0]])
        self.gains = (np.array([p["G_sky_f"], p["G_sky_r"]]),
                      np.array([p["G_gnd_f"], p["G_gnd_r"]]))
        cs = np.zeros((2, 2)) if self.controlled else np.diag([p["c_sf"], p["c_sr"]])
        # The tyres' parts of K and C, kept apart: a tyre off the road exerts no force.
        self.k_tyre = np.array([p["k_tf"], p["k_tr"]])
        self.c_tyre = np.array([p["c_tf"], p["c_tr"]])
        self.K_susp = self.G.T @ ks @ self.G
        self.C_susp = self.G.T @ cs @ self.G
        self.K = self.K_susp + np.diag([0.0, 0.0, p["k_tf"], p["k_tr"]])
        self.C = self.C_susp + np.diag([0.0, 0.0, p["c_tf"], p["c_tr"]])
        self.k_cubic = np.array([0.0 if i in self.air else p[k]
                                 for i, k in enumerate(("k2", "k4"))])
        # The pressure states after the Wk filter and E_w: per air axle, from this offset.
        self.gas_slots, n_gas = {}, 0
        for i, spring in self.air.items():
            self.gas_slots[i] = slice(n_gas, n_gas + spring.n_states)
            n_gas += spring.n_states
        self.n_gas = n_gas
        self.Minv = np.linalg.inv(self.M)
        self.gravity = bool(p["gravity"])
        self.gvec = GRAVITY * (self.M @ np.array([1.0, 0.0, 1.0, 1.0])) if self.gravity \
            else np.zeros(4)
        self.kind = int(p["road"])
        if (self.kind == ROAD_EXTERNAL) != (road_input is not None):
            raise ValueError("road = 6 (external) and road_input come together")
        self.road_input = road_input
        self._piece_row = None
        self._rp = road_param_vector(p)
        self._samples = np.zeros(4)  # a sampled road's samples, drawn per run in simulate()
        self.q_eq = self.static_equilibrium() if self.gravity else np.zeros(4)
        self.q0 = self.q_eq + np.array([p["y_s0"], p["theta0"], p["y_uf0"], p["y_ur0"]])
        self.wk = wk_state_space()
        self.n_wk = self.wk[0].shape[0]
        # Static wheel loads: the tyres' forces at the equilibrium under gravity, whatever the
        # mode (in paper mode the dynamics leave gravity out, but the road still carries it).
        q_g = self.static_equilibrium(GRAVITY * (self.M @ np.array([1.0, 0.0, 1.0, 1.0])))
        self.wheel_loads = np.array([-p["k_tf"] * q_g[2], -p["k_tr"] * q_g[3]])

    # -- pieces -------------------------------------------------------------------------------
    def restoring(self, q: np.ndarray) -> np.ndarray:
        """Spring forces K q + f_nl(q) [N, N m] at absolute coordinates ``q`` (an air spring
        held at rest there: its levelled air at one pressure)."""
        d = self.G @ q
        force = self.K @ q + self.G.T @ (self.k_cubic * d**3)
        for i, spring in self.air.items():
            force = force - self.G[i] * spring.static_push(-d[i])
        return force

    def tangent_stiffness(self, q: np.ndarray) -> np.ndarray:
        """d(restoring)/dq at ``q`` of the steel springs and tyres: springs linearised as
        ``k + 3 k' d^2`` [N/m, N m/rad]; an air spring's stiffness depends on the frequency
        and is not in it (:meth:`air_stiffness`, :meth:`linear_state_matrix`)."""
        return self.K + self.G.T @ np.diag(3.0 * self.k_cubic * (self.G @ q) ** 2) @ self.G

    def _restoring_jacobian(self, q: np.ndarray) -> np.ndarray:
        """d(restoring)/dq at ``q`` with the air springs at rest (a central difference of
        their static curves): the equilibrium solve's Jacobian."""
        jac = self.tangent_stiffness(q)
        d = self.G @ q
        for i, spring in self.air.items():
            h = 1e-7
            k = (spring.static_push(-d[i] + h) - spring.static_push(-d[i] - h)) / (2 * h)
            jac = jac + k * np.outer(self.G[i], self.G[i])
        return jac

    def air_stiffness(self, omega: np.ndarray) -> np.ndarray:
        """(N, 4, 4) complex stiffness the air springs add at ``omega`` [rad/s] (zero without
        air springs): ``sum_i G_i' K_i(w) G_i``."""
        omega = np.asarray(omega, dtype=float)
        out = np.zeros((omega.size, 4, 4), dtype=complex)
        for i, spring in self.air.items():
            out += spring.complex_stiffness(omega)[:, None, None] * np.outer(self.G[i],
                                                                             self.G[i])
        return out

    def linear_state_matrix(self, k: np.ndarray | None = None) -> np.ndarray:
        """The state matrix of the motion linearised about the equilibrium, states ``(q, q',
        P_i)``: ``k`` the steel springs' and tyres' stiffness (default :attr:`K`), each air
        spring at its levelled state (``P_i`` the deviation of its reservoir's pressure, one
        state per air spring with a reservoir; one without has its high-frequency
        stiffness)."""
        k = (self.K if k is None else k).copy()
        extra = [(i, s.linear_rows()) for i, s in self.air.items()]
        for i, spring in self.air.items():
            if spring.n_states == 1:
                k = k + spring.high_frequency_stiffness() * np.outer(self.G[i], self.G[i])
        reservoirs = [(i, rows) for i, rows in extra if rows is not None]
        n, m = 4, len(reservoirs)
        a = np.zeros((2 * n + m, 2 * n + m))
        a[:n, n:2 * n] = np.eye(n)
        a[n:2 * n, :n] = -self.Minv @ k
        a[n:2 * n, n:2 * n] = -self.Minv @ self.C
        for j, (i, (b_x, b_p, r_x, r_p)) in enumerate(reservoirs):
            g = self.G[i]
            # push = b_x x + b_P P with x = -g q, acting as +g' push on the coordinates.
            a[n:2 * n, :n] += self.Minv @ np.outer(g, -b_x * g)
            a[n:2 * n, 2 * n + j] += self.Minv @ (g * b_p)
            a[2 * n + j, :n] = -r_x * g
            a[2 * n + j, 2 * n + j] = r_p
        return a

    def rest_linear_gas(self, q_dev: np.ndarray) -> np.ndarray:
        """The reservoir states of :meth:`linear_state_matrix` for a body held at rest at the
        deviation ``q_dev`` from the equilibrium."""
        return np.array([s.rest_reservoir_deviation(-(self.G[i] @ q_dev))
                         for i, s in self.air.items() if s.n_states == 2])

    def static_equilibrium(self, gvec: np.ndarray | None = None) -> np.ndarray:
        """Absolute coordinates where springs carry gravity (``gvec``, default the mode's) on
        a flat road."""
        gvec = self.gvec if gvec is None else gvec
        sol = root(lambda q: self.restoring(q) + gvec, self._equilibrium_guess(gvec),
                   jac=self._restoring_jacobian, method="hybr")
        residual = np.max(np.abs(self.restoring(sol.x) + gvec))
        if residual > 1e-8 * np.max(np.abs(gvec)):
            raise RuntimeError(f"no static equilibrium: {sol.message} (residual {residual:g} N)")
        return sol.x

    def _equilibrium_guess(self, gvec: np.ndarray) -> np.ndarray:
        """A start for the root solve near the answer: each suspension carrying its lever-rule
        share of the body weight (real positive root of ``k d + k' d^3 = W`` by np.roots), each
        tyre its axle's load. From q = 0 a pure cubic spring (k = 0) has no tangent stiffness
        and the solve stalls."""
        p = self.p
        l = self.body["a1"] + self.body["a2"]
        body = gvec[0]  # weight of the body [N] (gvec enters as restoring + gvec = 0)
        loads = np.array([body * self.body["a2"] / l, body * self.body["a1"] / l])
        compress = []
        for i, (k, kc, w) in enumerate(zip((p["k1"], p["k3"]), self.k_cubic, loads)):
            if i in self.air:  # levelled: at its design height under this load
                compress.append(0.0)
                continue
            roots = np.roots([kc, 0.0, k, -abs(w)]) if kc else np.array([abs(w) / k])
            real = roots[np.abs(roots.imag) < 1e-9].real
            compress.append(np.sign(w) * real[real >= 0].min())
        wheel = -(np.array([gvec[2], gvec[3]]) + loads) / np.array([p["k_tf"], p["k_tr"]])
        body_points = wheel - np.array(compress)
        theta = (body_points[0] - body_points[1]) / l
        return np.array([body_points[1] + self.body["a2"] * theta, theta, wheel[0], wheel[1]])

    def road(self, t) -> np.ndarray:
        """(n, 4) road inputs y_rf, y_rf', y_rr, y_rr' at times ``t``."""
        if self._piece_row is not None:  # a held road's piece being integrated
            return np.tile(self._piece_row, (np.size(t), 1))
        if self.road_input is not None:
            return np.reshape(np.asarray(self.road_input(np.atleast_1d(t)), dtype=float),
                              (-1, 4))
        return np.reshape(road_table(self.kind, self._rp, self._samples, t), (-1, 4))

    def _nearest_forces(self, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The attainable forces [N] nearest the ideal sky-hook and ground-hook ones (see the
        module) and the extension rates [m/s], for velocities ``v`` of shape (..., 4)."""
        v_body = v @ self.body_points.T
        v_wheel = v[..., 2:4]
        v_rel = v_body - v_wheel
        g_sky, g_gnd = self.gains
        ideal = g_sky * v_body - g_gnd * v_wheel
        ends = np.stack([self.p["c_min"] * v_rel, self.p["c_max"] * v_rel])
        return np.clip(ideal, ends.min(axis=0), ends.max(axis=0)), v_rel

    def commanded(self, v: np.ndarray) -> np.ndarray:
        """The coefficients [N s/m] the nearest forces imply at the rate (``c_min`` at rest):
        what a lagging valve is commanded to."""
        force, v_rel = self._nearest_forces(v)
        moving = v_rel != 0.0
        return np.where(moving, force / np.where(moving, v_rel, 1.0), self.p["c_min"])

    def damper_forces(self, v: np.ndarray, valves: np.ndarray | None = None) -> np.ndarray:
        """Semi-active damper forces [N] along each suspension's extension (pulling body and
        wheel together when positive), for velocities ``v`` of shape (..., 4): the attainable
        force nearest the ideal one, or the valves' coefficients ``valves`` (..., 2) times the
        rate when the valve lags; at most ``F_damper_max`` either way."""
        if self.n_valves:
            force = valves * (v @ self.body_points.T - v[..., 2:4])
        else:
            force = self._nearest_forces(v)[0]
        limit = self.p["F_damper_max"]
        return np.clip(force, -limit, limit)

    def tyre_forces(self, q: np.ndarray, v: np.ndarray, r: np.ndarray) -> np.ndarray:
        """Upward forces [N] of the front and rear tyre on their wheels while on the road,
        ``k_t (y_r - y_u) + c_t (y_r' - y_u')`` (absolute coordinates); ``q``, ``v`` of shape
        (..., 4), ``r`` the road rows of :meth:`road`."""
        return (self.k_tyre * (r[..., [0, 2]] - q[..., 2:4])
                + self.c_tyre * (r[..., [1, 3]] - v[..., 2:4]))

    def _forces(self, q: np.ndarray, v: np.ndarray, tyre: np.ndarray,
                gas: np.ndarray | None = None, valves: np.ndarray | None = None) -> np.ndarray:
        """Generalised forces [N, N m] of the suspension, gravity and the tyre forces ``tyre``
        on the wheels, for states of shape (4,) or (n, 4); ``gas`` the air springs' pressure
        states, shape (..., n_gas); ``valves`` the lagging valves' coefficients (..., 2)."""
        d = q @ self.G.T
        force = -(v @ self.C_susp.T) - q @ self.K_susp.T - (self.k_cubic * d**3) @ self.G - self.gvec
        if self.controlled:
            force = force - self.damper_forces(v, valves) @ self.G
        for i, spring in self.air.items():
            p_b = gas[..., self.gas_slots[i].start]
            force = force + np.multiply.outer(spring.push(-d[..., i], p_b), self.G[i])
        force[..., 2:4] += tyre
        return force

    def rhs(self, t: float, x: np.ndarray, on_road=(True, True)) -> np.ndarray:
        """Motion (8 states), the Wk filter states, the running mean square of a_w and the air
        springs' pressures; ``on_road``: which tyres touch the road (a tyre in the air exerts
        no force)."""
        q, v = x[:4], x[4:8]
        xf, e = x[8:8 + self.n_wk], x[8 + self.n_wk]
        gas = x[9 + self.n_wk:9 + self.n_wk + self.n_gas]
        valves = x[9 + self.n_wk + self.n_gas:]
        r = self.road(t)[0]
        force = self._forces(q, v, self.tyre_forces(q, v, r) * np.asarray(on_road, dtype=float),
                             gas, valves)
        acc = self.Minv @ force
        a, b, c, d = self.wk
        a_w = (c @ xf)[0] + d[0, 0] * acc[0]
        gas_rates = []
        for i, spring in self.air.items():
            gas_rates += spring.rates(-(self.G[i] @ q), -(self.G[i] @ v), gas[self.gas_slots[i]])
        valve_rates = (self.commanded(v) - valves) / self.lag if self.n_valves else []
        return np.concatenate([v, acc, a @ xf + b[:, 0] * acc[0], [(a_w**2 - e) / MTVV_TAU],
                               gas_rates, valve_rates])

    def breakpoints(self, t_end: float) -> list[float]:
        """Times where the road input has a kink or jump: integrate across none of them."""
        p = self.p
        td = (p["a1"] + p["a2"]) / p["V"]
        pts = []
        if self.kind == ROAD_SINE:
            pts = [td]
        elif self.kind == ROAD_BUMP:
            t0 = p["bump_start"] / p["V"]
            t1 = (p["bump_start"] + p["bump_length"]) / p["V"]
            pts = [t0, t1, t0 + td, t1 + td]
        elif self.kind in SAMPLED_ROADS:
            pts = [td]
        elif self.kind == ROAD_EXTERNAL:
            pts = list(getattr(self.road_input, "breakpoints", ()))
        return sorted(t for t in pts if 0.0 < t < t_end)

    # -- run ----------------------------------------------------------------------------------
    def simulate(self, t_end: float, t_out: np.ndarray, *, rtol: float | None = None,
                 atol: float = 1e-13, dense_dt: float = 1e-4) -> SimulationRun:
        """Integrate to ``t_end`` [s]; sample outputs at ``t_out`` and indices on a dense grid.

        Smooth roads use DOP853 at ``rtol = 1e-10``. The random road is only C1 (cubic Hermite
        between knots every few milliseconds), where a high order buys nothing: RK45 at
        ``rtol = 1e-8`` is then both faster and as accurate. Indices use a grid of spacing
        ``<= dense_dt`` [s] (composite Simpson for the integrals, max over the grid for peaks)
        over the analysed window: from ``lead_in / V`` (the road driven before it is the
        lead-in) to ``t_end``.
        """
        p = self.p
        sampled = self.kind in SAMPLED_ROADS
        # A sampled or external road is at most C1, and the semi-active law has kinks: a high
        # order buys nothing there.
        rough = sampled or self.kind == ROAD_EXTERNAL or self.controlled
        method = "RK45" if rough else "DOP853"
        if rtol is None:
            rtol = 1e-8 if rough else 1e-10
        if sampled:
            profile = (profile_points(p["road_file"]) if self.kind == ROAD_PROFILE else None)
            self._samples = sampled_road(p, random_road_length_needed(t_end, p), profile)
        t_a = min(float(p["lead_in"]) / float(p["V"]), t_end)
        n_dense = max(int(np.ceil((t_end - t_a) / dense_dt)), 2)
        n_dense += n_dense % 2  # Simpson wants an even number of intervals
        t_dense = np.linspace(t_a, t_end, n_dense + 1)
        t_all = np.union1d(t_dense, np.asarray(t_out, dtype=float))
        edges = [0.0, *self.breakpoints(t_end), t_end]
        gas0 = [v for i, spring in self.air.items()
                for v in spring.rest_pressures(-(self.G[i] @ self.q0))]
        # A lagging valve starts at its command at the start (at rest: c_min).
        valves0 = self.commanded(np.zeros(4)) if self.n_valves else []
        x = np.concatenate([self.q0, np.zeros(4 + self.n_wk + 1), gas0, valves0])
        states = np.empty((t_all.size, x.size))
        on_road = np.ones((t_all.size, 2), dtype=bool)
        self.contact_changes = []  # (time [s], wheel 0 front / 1 rear, on the road after)
        contact = [True, True]
        held = isinstance(self.road_input, HeldRoad)
        for a, b in zip(edges[:-1], edges[1:]):
            t0 = a
            if held:
                self._piece_row = self.road_input(a)[0]
            while True:
                events = self._contact_events(contact) if self.gravity else None
                sol = solve_ivp(self.rhs, (t0, b), x, method=method, rtol=rtol, atol=atol,
                                dense_output=True, events=events, args=(tuple(contact),))
                if not sol.success and sol.status != 1:
                    raise RuntimeError(f"reference integration failed: {sol.message}")
                t1 = b if sol.status == 0 else float(sol.t[-1])
                inside = (t_all >= t0) & (t_all <= t1)
                states[inside] = sol.sol(t_all[inside]).T
                on_road[inside] = contact
                x = sol.sol(t1)
                if sol.status == 0:
                    break
                wheel = next(i for i, te in enumerate(sol.t_events) if te.size)
                contact[wheel] = not contact[wheel]
                self.contact_changes.append((t1, wheel, contact[wheel]))
                t0 = t1
        self._piece_row = None
        signals = self._signals(t_all, states, on_road)
        dense = np.isin(t_all, t_dense)
        out = np.isin(t_all, t_out)
        indices = self._indices(t_dense, {k: v[dense] for k, v in signals.items()})
        return SimulationRun(params=dict(p), time=t_all[out],
                             series={k: v[out] for k, v in signals.items()
                                     if k not in ("E_w", "P_raw_f", "P_raw_r")},
                             indices=indices, source="reference")

    def _contact_events(self, contact: list[bool]) -> list:
        """One terminal event per tyre: lift-off (its force falls through 0) while on the
        road, touch-down (the force it would exert rises through 0) while in the air."""
        events = []
        for wheel in (0, 1):
            def force(t, x, on_road, wheel=wheel):
                return self.tyre_forces(x[:4], x[4:8], self.road(t)[0])[wheel]
            force.terminal = True
            force.direction = -1.0 if contact[wheel] else 1.0
            events.append(force)
        return events

    def _signals(self, t: np.ndarray, x: np.ndarray, on_road: np.ndarray) -> dict:
        q = x[:, :4]
        v = x[:, 4:8]
        xf = x[:, 8:8 + self.n_wk]
        r = self.road(t)
        tyre_raw = self.tyre_forces(q, v, r)  # the force each tyre would exert on the road
        tyre = tyre_raw * on_road
        gas = x[:, 9 + self.n_wk:9 + self.n_wk + self.n_gas]
        valves = x[:, 9 + self.n_wk + self.n_gas:]
        force = self._forces(q, v, tyre, gas, valves)
        acc = force @ self.Minv.T
        dq = q - self.q_eq
        defl = dq @ self.G.T
        _, _, c, d = self.wk
        # The load on the road: the tyre's force, plus in paper mode the static wheel load the
        # dynamics leave out; the tyre spring's own share likewise (road damage's F_t).
        static = 0.0 if self.gravity else self.wheel_loads
        spring = self.k_tyre * (r[:, [0, 2]] - q[:, 2:4]) * on_road + static
        load = tyre + static
        load_raw = tyre_raw + static  # negative where a tyre would pull
        pressures = {}
        for i in self.air:
            axle, slot = "fr"[i], self.gas_slots[i]
            pressures[f"p_air_{axle}"] = gas[:, slot.start] - P_ATM
            pressures[f"p_reservoir_{axle}"] = gas[:, slot.stop - 1] - P_ATM
        return {
            **pressures,
            "a_w": xf @ c[0] + d[0, 0] * acc[:, 0],
            "E_w": x[:, 8 + self.n_wk],
            "P_f": load[:, 0], "P_r": load[:, 1], "P_raw_f": load_raw[:, 0],
            "P_raw_r": load_raw[:, 1],
            "F_wf": self.wheel_loads[0] - load[:, 0], "F_wr": self.wheel_loads[1] - load[:, 1],
            "y_s": dq[:, 0], "theta": dq[:, 1], "y_uf": dq[:, 2], "y_ur": dq[:, 3],
            "y_rf": r[:, 0], "y_rr": r[:, 2], "a_s": acc[:, 0],
            "F_tf": self.wheel_loads[0] - spring[:, 0],
            "F_tr": self.wheel_loads[1] - spring[:, 1],
            "defl_f": defl[:, 0], "defl_r": defl[:, 1],
            **dict(zip(("F_df", "F_dr"), self._damper_signals(v, valves).T)),
        }

    def _damper_signals(self, v: np.ndarray, valves: np.ndarray) -> np.ndarray:
        """The dampers' forces [N] along the extension, shape (n, 2): the passive dampers'
        ``c_s v_rel``, or the semi-active ones'."""
        if self.controlled:
            return self.damper_forces(v, valves)
        v_rel = v @ self.G.T
        return v_rel * np.array([self.p["c_sf"], self.p["c_sr"]])

    def _indices(self, t: np.ndarray, s: dict) -> dict:
        duration = t[-1] - t[0]
        if not duration > 0.0:  # the run ended before its analysed window began
            return {**dict.fromkeys(INDEX_FORMULAS, 0.0), "road_stress_f": 1.0,
                    "road_stress_r": 1.0}
        a = s["a_s"]
        rd = simpson(s["F_tf"] ** 4 + self.p["rho"] * s["F_tr"] ** 4, x=t) / duration
        rms = np.sqrt(simpson(a**2, x=t) / duration)
        a_w = s["a_w"]
        rms_w = np.sqrt(simpson(a_w**2, x=t) / duration)
        load = {}
        for axle, w in zip("fr", self.wheel_loads):
            rel = s[f"P_{axle}"] / w  # the load on the road over its static value
            mean = simpson(rel, x=t) / duration
            load[f"dlc_{axle}"] = float(np.sqrt(simpson(rel**2, x=t) / duration - mean**2))
            load[f"road_stress_{axle}"] = float(simpson(rel**4, x=t) / duration)
            load[f"liftoff_{axle}"] = time_below_zero(t, s[f"P_raw_{axle}"]) / duration
        return {
            "road_damage": float(rd),
            "ride_rms": float(rms),
            "vdv": float(simpson(a**4, x=t) ** 0.25),
            "crest_factor": float(np.max(np.abs(a)) / rms) if rms > 0 else 0.0,
            "max_defl_f": float(np.max(np.abs(s["defl_f"]))),
            "max_defl_r": float(np.max(np.abs(s["defl_r"]))),
            "ride_rms_w": float(rms_w),
            "vdv_w": float(simpson(a_w**4, x=t) ** 0.25),
            "mtvv": float(np.sqrt(np.max(s["E_w"]))),
            "crest_factor_w": float(np.max(np.abs(a_w)) / rms_w) if rms_w > 0 else 0.0,
            "travel_rms_f": float(np.sqrt(simpson(s["defl_f"] ** 2, x=t) / duration)),
            "travel_rms_r": float(np.sqrt(simpson(s["defl_r"] ** 2, x=t) / duration)),
            "damper_force_rms_f": float(np.sqrt(simpson(s["F_df"] ** 2, x=t) / duration)),
            "damper_force_rms_r": float(np.sqrt(simpson(s["F_dr"] ** 2, x=t) / duration)),
            **load,
        }


#: The indices the reference computes (its own list: what a validation compares).
INDEX_FORMULAS = ("road_damage", "ride_rms", "vdv", "crest_factor", "max_defl_f", "max_defl_r",
                  "ride_rms_w", "vdv_w", "mtvv", "crest_factor_w", "travel_rms_f",
                  "travel_rms_r", "dlc_f", "dlc_r", "road_stress_f", "road_stress_r",
                  "liftoff_f", "liftoff_r", "damper_force_rms_f", "damper_force_rms_r")


def time_below_zero(t: np.ndarray, y: np.ndarray) -> float:
    """Time [s] a sampled signal spends below zero, linear between samples."""
    y0, y1, h = y[:-1], y[1:], np.diff(t)
    both = (y0 < 0) & (y1 < 0)
    cross = (y0 < 0) != (y1 < 0)
    neg_end = np.where(y0 < 0, y0, y1)
    with np.errstate(divide="ignore", invalid="ignore"):
        part = np.where(cross, h * np.abs(neg_end) / np.abs(y1 - y0), 0.0)
    return float(np.sum(h[both]) + np.sum(part))


def simulate_reference(params: dict | None, t_end: float, t_out=None, **kw) -> SimulationRun:
    """Convenience: :meth:`ReferenceModel.simulate` with outputs every 1 ms by default."""
    if t_out is None:
        t_out = np.linspace(0.0, t_end, int(round(t_end / 1e-3)) + 1)
    return ReferenceModel(params).simulate(t_end, np.asarray(t_out), **kw)
