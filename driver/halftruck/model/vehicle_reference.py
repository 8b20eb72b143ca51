"""Independent reference of a vehicle's statics and linear modes: absolute coordinates, the
hitches and the levelling valves as Lagrange multipliers, written from the physics alone.

The physics' assembly (:mod:`halftruck_phys.assembly`) eliminates each hitch and solves the
statics by the force method. Here nothing is eliminated:

* **Coordinates**: every unit's bounce at its own (loaded) CG and its pitch, every axle's
  bounce, absolute, up and nose-up positive.
* **Statics** by the principle of minimum potential energy,
  ``V = sum m g z_cg + sum m_u g z_u + sum k_t z_u^2 / 2 + sum (k e^2 / 2 + k3 e^4 / 4)``
  (gravity, the tyres pressed by ``-z_u`` and each steel spring at extension ``e``), stationary
  under the constraints: each hitch's two points meet, and each levelling valve holds its
  bellows' area-weighted mean extension at zero. The stationarity conditions
  ``grad V + A^T lambda = 0`` and the constraints are solved together (``scipy.optimize.root``);
  the multipliers are the hitches' forces and the valves' gauge pressures, so each air spring
  carries its valve's pressure on its area without that rule being written down.
* **Modes**: the mass and tangent stiffness matrices in these coordinates, projected on the
  null space of the hitch constraints (``scipy.linalg.null_space``, an orthonormal basis: no
  coordinate is chosen as the dependent one).

It imports no dynamics of the physics package: only the description (data) and the standard
gravity. The air spring's stiffness is the reference's own
(:class:`halftruck.model.reference_air.ReferenceAirSpring`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import null_space
from scipy.optimize import root

from halftruck_phys.parameters import G
from halftruck_phys.vehicle import Vehicle

from halftruck.model.reference_air import P_ATM, ReferenceAirSpring


@dataclass(frozen=True)
class ReferenceStatics:
    """The reference's equilibrium (SI): per axle the wheel and suspension loads, per hitch
    its force, per valve its gauge pressure, and the absolute coordinates."""

    wheel_loads: np.ndarray
    suspension_loads: np.ndarray
    hitch_loads: np.ndarray
    valve_pressures: np.ndarray
    q: np.ndarray


def _loaded(v: Vehicle, load: float):
    """Per unit ``(m, x_cg, I_cg)`` with ``load`` of its payload, by the parallel-axis rule."""
    out = []
    for u in v.units:
        p = u.payload
        parts = [(u.mass, u.x_cg, u.inertia), (load * p.mass, p.x, load * p.mass * p.length**2 / 12)]
        m = sum(pm for pm, _, _ in parts)
        x = sum(pm * px for pm, px, _ in parts) / m
        inertia = sum(pi + pm * (px - x) ** 2 for pm, px, pi in parts)
        out.append((m, x, inertia))
    return out


class VehicleReference:
    """The vehicle ``v`` at load fraction ``load`` in absolute coordinates (see the module)."""

    def __init__(self, v: Vehicle, load: float = 1.0, g: float = G, air_n: float = 1.4):
        self.v, self.g, self.air_n = v, g, air_n
        self.units = _loaded(v, load)
        self.unit_index = {u.name: i for i, u in enumerate(v.units)}
        nu, na = len(v.units), len(v.axles)
        self.n = 2 * nu + na
        # Point rows: the vertical motion of point x of unit u.
        self.axle_point = np.zeros((na, self.n))
        self.axle_dof = np.zeros((na, self.n))
        for i, a in enumerate(v.axles):
            self.axle_point[i] = self.point(a.unit, a.x)
            self.axle_dof[i, 2 * nu + i] = 1.0
        self.ext = self.axle_point - self.axle_dof  # each suspension's extension
        self.hitch_rows = np.array([self.point(h.front, h.x_front) - self.point(h.rear, h.x_rear)
                                    for h in v.hitches]).reshape(len(v.hitches), self.n)
        groups: dict = {}
        for i, a in enumerate(v.axles):
            if a.suspension.spring == "air":
                groups.setdefault((a.unit, a.valve or f"#{i}"), []).append(i)
        self.valves = list(groups.values())
        self.valve_rows = np.array([sum(v.axles[i].suspension.air_area * self.ext[i]
                                        for i in members) for members in self.valves]
                                   ).reshape(len(self.valves), self.n)

    def point(self, unit: str, x: float) -> np.ndarray:
        j = self.unit_index[unit]
        row = np.zeros(self.n)
        row[2 * j] = 1.0
        row[2 * j + 1] = -(x - self.units[j][1])
        return row

    def seat_row(self) -> np.ndarray:
        """The driver's seat's vertical motion as a row over the coordinates."""
        seat = self.v.seat
        return self.point(seat.unit, seat.position(self.units[self.unit_index[seat.unit]][1]))

    def _gravity(self) -> np.ndarray:
        f = np.zeros(self.n)
        nu = len(self.v.units)
        for j, (m, _, _) in enumerate(self.units):
            f[2 * j] = m * self.g
        for i, a in enumerate(self.v.axles):
            f[2 * nu + i] = a.unsprung_mass * self.g
        return f

    def _grad_energy(self, q: np.ndarray) -> np.ndarray:
        """dV/dq: gravity, tyres and steel springs (air springs act through their valves)."""
        nu = len(self.v.units)
        grad = self._gravity().copy()
        for i, a in enumerate(self.v.axles):
            grad[2 * nu + i] += a.tyre_stiffness * q[2 * nu + i]
            s = a.suspension
            if s.spring == "steel":
                e = self.ext[i] @ q
                grad += (s.k * e + s.k3 * e**3) * self.ext[i]
        return grad

    def statics(self) -> ReferenceStatics:
        nh, nv = len(self.hitch_rows), len(self.valve_rows)
        constraints = np.vstack([self.hitch_rows, self.valve_rows]).reshape(nh + nv, self.n)
        weight = self._gravity().sum()

        def kkt(z):
            q, lam = z[:self.n], z[self.n:]
            return np.concatenate([(self._grad_energy(q) + constraints.T @ lam) / weight,
                                   constraints @ q])

        sol = root(kkt, np.zeros(self.n + nh + nv), method="hybr", options={"xtol": 1e-14})
        # hybr may stop at its own step tolerance: what counts is the residual (forces over
        # the weight, constraints in metres).
        if not np.max(np.abs(kkt(sol.x))) < 1e-12:
            raise RuntimeError(f"reference statics of {self.v.name!r}: {sol.message}")
        q, lam = sol.x[:self.n], sol.x[self.n:]
        nu = len(self.v.units)
        wheel = np.array([-a.tyre_stiffness * q[2 * nu + i] for i, a in enumerate(self.v.axles)])
        susp = wheel - np.array([a.unsprung_mass * self.g for a in self.v.axles])
        # The constraints' forces on the coordinates are -A^T lambda. A hitch row is the
        # front point minus the rear point, so its multiplier is the force the fifth wheel
        # pushes the towed unit up with; a valve row is +area x extension, so the bellows push
        # body and axle apart with -lambda x area: -lambda is the gauge pressure.
        return ReferenceStatics(wheel_loads=wheel, suspension_loads=susp,
                                hitch_loads=lam[:nh], valve_pressures=-lam[nh:], q=q)

    def matrices(self, statics: ReferenceStatics | None = None):
        """``(M, C, K)`` in the absolute coordinates, the springs at their tangent stiffness."""
        statics = statics or self.statics()
        nu = len(self.v.units)
        m = np.zeros((self.n, self.n))
        for j, (mass, _, inertia) in enumerate(self.units):
            m[2 * j, 2 * j] = mass
            m[2 * j + 1, 2 * j + 1] = inertia
        k = np.zeros_like(m)
        c = np.zeros_like(m)
        for i, a in enumerate(self.v.axles):
            m[2 * nu + i, 2 * nu + i] = a.unsprung_mass
            k[2 * nu + i, 2 * nu + i] += a.tyre_stiffness
            c[2 * nu + i, 2 * nu + i] += a.tyre_damping
            s = a.suspension
            if s.spring == "steel":
                e = self.ext[i] @ statics.q
                k_t = s.k + 3.0 * s.k3 * e * e
            else:
                side = {"air_area_f": s.air_area, "air_area_slope_f": s.air_area_slope,
                        "air_volume_f": s.air_volume, "air_reservoir_f": s.air_reservoir,
                        "air_pipe_diameter_f": s.air_pipe_diameter,
                        "air_pipe_length_f": s.air_pipe_length, "air_n": self.air_n}
                k_t = ReferenceAirSpring(side, "f", statics.suspension_loads[i]
                                         ).high_frequency_stiffness()
            k += k_t * np.outer(self.ext[i], self.ext[i])
            c += s.damping * np.outer(self.ext[i], self.ext[i])
        return m, c, k

    def simulate(self, road, t_out: np.ndarray, initial: np.ndarray | None = None,
                 rtol: float = 1e-9, atol: float = 1e-12) -> dict:
        """The nonlinear vehicle from rest on ``road`` (a function of time giving each axle's
        ``(r, r')``, arrays of the axles), by ``scipy.integrate.solve_ivp`` (DOP853) in these
        absolute coordinates. Each evaluation solves the saddle-point system of the motion
        and the hitch constraints' forces, ``[[M, A^T], [A, 0]] [q'', lambda] = [f, 0]``:
        nothing is eliminated.

        Springs: a steel spring's force ``k c + k3 c^3`` at compression ``c = -g . q`` from its
        free length; a levelled air spring's ``(p - p_atm) A(x)``, its bellows polytropic
        from its state at rest (``p = p_0 (V_0 / V(x))^n``, ``x = c`` from the design height,
        ``p_0`` carrying its static load on ``A(x_0)``). Dampers ``c c'``; tyres ``k_t (r - z)
        + c_t (r' - z')``, zero where that would pull (this reference has no lift-off events:
        a run whose tyre leaves the road is refused).

        Returns
        -------
        dict
            ``t``, ``wheel_loads`` (times x axles) [N], ``seat_acceleration`` [m/s^2].
        """
        from scipy.integrate import solve_ivp

        statics = self.statics()
        m, _, _ = self.matrices(statics)
        nh = len(self.hitch_rows)
        saddle = np.zeros((self.n + nh, self.n + nh))
        saddle[:self.n, :self.n] = m
        saddle[:self.n, self.n:] = self.hitch_rows.T
        saddle[self.n:, :self.n] = self.hitch_rows
        saddle_inv = np.linalg.inv(saddle)
        gravity = self._gravity()
        axles = self.v.axles
        kt = np.array([a.tyre_stiffness for a in axles])
        ct = np.array([a.tyre_damping for a in axles])
        rest = {}
        for i, a in enumerate(axles):
            s = a.suspension
            if s.spring == "air":
                if s.air_reservoir > 0.0:
                    raise ValueError(f"axle {a.name!r}: the vehicle reference's air springs "
                                     f"have no reservoir")
                x0 = -self.ext[i] @ statics.q
                rest[i] = (P_ATM + statics.suspension_loads[i] / (s.air_area + s.air_area_slope
                                                                  * x0),
                           s.air_volume - s.air_area * x0 - 0.5 * s.air_area_slope * x0 * x0)
        pulled = []
        steel = np.array([a.suspension.spring == "steel" for a in axles])
        k_lin = np.array([a.suspension.k for a in axles])
        k_cub = np.array([a.suspension.k3 for a in axles])
        damping = np.array([a.suspension.damping for a in axles])
        area0 = np.array([a.suspension.air_area for a in axles])
        slope = np.array([a.suspension.air_area_slope for a in axles])
        volume = np.array([a.suspension.air_volume for a in axles])
        p_rest = np.array([rest[i][0] if i in rest else P_ATM for i in range(len(axles))])
        v_rest = np.array([rest[i][1] if i in rest else 1.0 for i in range(len(axles))])

        def forces(q, qd, t):
            r, rd = road(t)
            c = -self.ext @ q  # each suspension's compression and its rate
            cd = -self.ext @ qd
            vol = volume - area0 * c - 0.5 * slope * c * c
            air = (p_rest * (v_rest / np.where(steel, 1.0, vol)) ** self.air_n - P_ATM) * (
                area0 + slope * c)
            spring = np.where(steel, k_lin * c + k_cub * c**3, air)
            f = -gravity + self.ext.T @ (spring + damping * cd)
            z = self.axle_dof @ q
            zd = self.axle_dof @ qd
            contact = kt * (r - z) + ct * (rd - zd)
            if np.any(contact < 0.0):
                pulled.append(t)
            contact = np.maximum(contact, 0.0)
            f += self.axle_dof.T @ contact
            return f, contact

        def rhs(t, y):
            q, qd = y[:self.n], y[self.n:]
            f, _ = forces(q, qd, t)
            acc = (saddle_inv @ np.concatenate([f, np.zeros(nh)]))[:self.n]
            return np.concatenate([qd, acc])

        y0 = np.concatenate([statics.q, np.zeros(self.n)])
        if initial is not None:
            y0[:self.n] += initial
        sol = solve_ivp(rhs, (0.0, float(t_out[-1])), y0, method="DOP853", t_eval=t_out,
                        rtol=rtol, atol=atol, max_step=2e-3)
        if not sol.success:
            raise RuntimeError(f"vehicle reference: {sol.message}")
        if pulled:
            raise ValueError(f"a tyre of {self.v.name!r} leaves the road at t = "
                             f"{pulled[0]:.3f} s: this reference has no lift-off events")
        loads, seat = [], []
        seat_row = self.seat_row()
        for k, t in enumerate(sol.t):
            q, qd = sol.y[:self.n, k], sol.y[self.n:, k]
            f, contact = forces(q, qd, t)
            acc = (saddle_inv @ np.concatenate([f, np.zeros(nh)]))[:self.n]
            loads.append(contact)
            seat.append(seat_row @ acc)
        return {"t": sol.t, "wheel_loads": np.array(loads), "seat_acceleration": np.array(seat)}

    def eigenvalues(self) -> np.ndarray:
        """The eigenvalues (upper half plane) of the constrained linearised vehicle."""
        m, c, k = self.matrices()
        basis = null_space(self.hitch_rows) if len(self.hitch_rows) else np.eye(self.n)
        mr, cr, kr = (basis.T @ x @ basis for x in (m, c, k))
        n = len(mr)
        a = np.block([[np.zeros((n, n)), np.eye(n)],
                      [-np.linalg.solve(mr, kr), -np.linalg.solve(mr, cr)]])
        lam = np.linalg.eigvals(a)
        return np.sort_complex(lam[lam.imag >= 0.0])
