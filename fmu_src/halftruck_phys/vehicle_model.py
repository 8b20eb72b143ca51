"""The time-domain model of any vehicle (:mod:`halftruck_phys.vehicle`): its nonlinear
equations of motion on a road, integrated by fixed-step RK4, with each axle's running indices.

**Equations.** In the assembly's coordinates (:mod:`halftruck_phys.assembly`: the towing
unit's CG bounce, every unit's pitch, every axle's bounce, the hitches eliminated), the mass
matrix ``M`` is constant, and

    M q'' = sum_i (F_s,i + F_d,i) g_i + sum_i P_i e_i - M g_vec

* ``g_i`` is axle ``i``'s extension row (the body point above it minus the axle), and ``e_i``
  its axle's coordinate.
* ``F_s,i`` is the suspension spring's force, pushing body and axle apart, at compression
  ``c_i = c0_i - g_i . (q - q0)``.
  - A steel spring has ``k c + k3 c^3``.
  - A levelled air spring has ``(p - p_atm) A(x)``, at bellows compression ``x`` from its design
    height and pressure ``p = p_r (V_r / V(x))^n``. Its bellows is polytropic, with
    ``V(x) = V0 - A0 x - A' x^2 / 2`` and ``A(x) = A0 + A' x``. ``p_r`` and ``V_r`` are its
    pressure and volume at rest, where it carries its static load. This version has no
    reservoir behind the bellows.
* ``F_d,i = c_i' c`` is the damper's force (passive).
* ``P_i = k_t (r_i - z_i) + c_t (r_i' - z_i')`` is the tyre's contact force with the road
  ``r_i`` under it. It is set to 0 where it would be negative: the tyre leaves the road
  instead of pulling on it.
* The model starts at the static equilibrium (:func:`~.assembly.static_equilibrium`). Its
  outputs are deviations from it.

**The road.** Every axle runs in the first axle's track, its distance ``d_i`` behind it
(:meth:`~.vehicle.Vehicle.axle_positions`). Axle ``i`` is at road position
``x_i(t) = V t - d_i + x_start``, with ``x_start`` the first axle's start. Before the road's
first sample the road is flat.

* A sampled ISO 8608 road is the realisation of :func:`.roads.iso_road_samples` (the FMU's own)
  under the same C1 Catmull-Rom interpolation (:func:`.roads.sampled_elevation`).
* A bump is the 1-cos hump of the parameter table's ``bump_*``.

**Indices** (per axle, from the contact forces at the step ends): the DLC ``std(P) / W`` (the
standard deviation about the window's mean, as the FMU's ``dlc_*``), the
road-stress factor ``mean((P / W)^4)``, the time in the air, the largest travel from rest; at the
seat the r.m.s. vertical acceleration and its ISO 2631-1 Wk-weighted value (the four sections of
:func:`.comfort.wk_sections`, integrated with the motion).

Pure Python on lists (a few tens of microseconds a step for a 5-axle vehicle).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .air_spring import P_ATM
from .assembly import (extension_rows, linear_vehicle, loaded_units, point_row,
                       unit_poses)
from .comfort import wk_sections
from .parameters import G
from .roads import iso_road_samples, sampled_elevation
from .vehicle import Vehicle

#: The roads this model drives on.
ROADS = ("flat", "bump", "iso")


class VehicleModelError(ValueError):
    """A vehicle or run this model cannot simulate; the message names the field."""


def _inverse(m: list) -> list:
    """``m^-1`` by Gauss-Jordan elimination with partial pivoting (small dense matrices)."""
    n = len(m)
    a = [list(row) + [1.0 if i == j else 0.0 for j in range(n)] for i, row in enumerate(m)]
    for col in range(n):
        piv = max(range(col, n), key=lambda i: abs(a[i][col]))
        a[col], a[piv] = a[piv], a[col]
        inv = 1.0 / a[col][col]
        a[col] = [x * inv for x in a[col]]
        for i in range(n):
            if i != col and a[i][col] != 0.0:
                f = a[i][col]
                a[i] = [x - f * y for x, y in zip(a[i], a[col])]
    return [row[n:] for row in a]


@dataclass(frozen=True)
class VehicleRun:
    """A finished run (SI units).

    Attributes
    ----------
    times : list of float
        The step ends [s].
    wheel_loads : list of list of float
        Per step, each axle's contact force P [N].
    seat_acceleration : list of float
        Per step, the seat's vertical acceleration [m/s^2] (deviation from rest).
    indices : dict
        ``dlc``, ``road_stress``, ``time_in_air_s``, ``max_travel_m`` (per axle lists),
        ``ride_rms``, ``ride_rms_w`` [m/s^2].
    static_wheel_loads : tuple of float
        Per axle, W [N].
    """

    times: list
    wheel_loads: list
    seat_acceleration: list
    indices: dict
    static_wheel_loads: tuple


class VehicleModel:
    """Vehicle ``v`` at load fraction ``load`` on a road (see the module).

    Parameters
    ----------
    v : Vehicle
        The vehicle (one variant: :func:`~.vehicle.variant`).
    load : float
        Load fraction.
    road : str
        ``"flat"``, ``"bump"`` or ``"iso"``.
    params : dict
        The parameter table's road fields (``V``, ``bump_*``, ``iso_class``, ``road_*``) and
        ``air_n``; missing ones take the table's defaults.
    solver_step : float
        RK4 step [s].
    """

    def __init__(self, v: Vehicle, load: float = 1.0, road: str = "flat",
                 params: dict | None = None, solver_step: float = 1e-3):
        from .parameters import defaults

        if road not in ROADS:
            raise VehicleModelError(f"road = {road!r}; allowed: {', '.join(ROADS)}")
        for a in v.axles:
            if a.suspension.spring == "air" and a.suspension.air_reservoir > 0.0:
                raise VehicleModelError(
                    f"axle {a.name!r}: air_reservoir = {a.suspension.air_reservoir:g} m3; this "
                    f"model's air springs have no reservoir yet (allowed: 0)")
        p = {**defaults(), **(params or {})}
        self.v, self.road, self.p, self.h = v, road, p, float(solver_step)
        self.speed = float(p["V"])
        lin = linear_vehicle(v, load, air_n=float(p["air_n"]))
        self.statics = lin.statics
        self.nq = len(lin.names)
        self.minv = _inverse(lin.mass)
        units = loaded_units(v, load)
        self.ext = extension_rows(v, units)  # per axle, over the coordinates
        self.axle_index = [1 + len(v.units) + i for i in range(len(v.axles))]
        poses = unit_poses(v, units)
        seat_unit = next(u for u in units if u.name == v.seat.unit)
        self.seat = point_row(poses, v.seat.unit, v.seat.position(seat_unit.x_cg))
        self.q0 = list(self.statics.q)
        self.offsets = list(v.axle_positions())
        self.air = []
        for ax, w, c0 in zip(v.axles, self.statics.suspension_loads,
                             self.statics.spring_compressions):
            s = ax.suspension
            if s.spring == "air":
                area0 = s.air_area + s.air_area_slope * c0
                vol0 = s.air_volume - c0 * (s.air_area + 0.5 * s.air_area_slope * c0)
                self.air.append((P_ATM + w / area0, vol0, float(p["air_n"])))
            else:
                self.air.append(None)
        self.wk = wk_sections()
        # Gravity's generalised force is balanced at rest by the static forces: the model
        # integrates the deviation, so it enters through the static spring forces only.
        self.samples = None
        if road == "iso":
            length = self.speed * 1.0 + self.offsets[-1] + 10.0
            self._grow(length)

    # -- the road ---------------------------------------------------------------------------

    def _grow(self, length: float) -> None:
        dx = float(self.p["road_dx"])
        n = int(length / dx) + 8
        if self.samples is None or len(self.samples) < n:
            self.samples = iso_road_samples({**self.p, "road": 4}, n)
            self.inv_dx = 1.0 / dx

    def road_at(self, x: float) -> tuple[float, float]:
        """Elevation [m] and slope [1] of the road at position ``x`` [m]."""
        if self.road == "flat" or x <= 0.0:
            return 0.0, 0.0
        if self.road == "bump":
            x0, length = float(self.p["bump_start"]), float(self.p["bump_length"])
            if x < x0 or x > x0 + length:
                return 0.0, 0.0
            arg = 2.0 * math.pi * (x - x0) / length
            hgt = float(self.p["bump_height"])
            return 0.5 * hgt * (1.0 - math.cos(arg)), hgt * math.pi / length * math.sin(arg)
        return sampled_elevation(self.samples, self.inv_dx, x)

    def roads(self, t: float) -> list:
        """Per axle ``(r, r')`` at time ``t``: the first axle at ``x_start + V t``."""
        x_first = self.x_start + self.speed * t
        out = []
        for d in self.offsets:
            z, slope = self.road_at(x_first - d)
            out.append((z, slope * self.speed))
        return out

    # -- the equations ----------------------------------------------------------------------

    def _forces(self, q, qd, road):
        """Each axle's spring, damper and contact forces [N] at deviation ``q``, ``qd``."""
        springs, dampers, contacts = [], [], []
        for i, ax in enumerate(self.v.axles):
            g = self.ext[i]
            e = 0.0
            ed = 0.0
            for j in range(self.nq):
                if g[j] != 0.0:
                    e += g[j] * q[j]
                    ed += g[j] * qd[j]
            c = self.statics.spring_compressions[i] - e  # compression from the free length
            s = ax.suspension
            air = self.air[i]
            if air is None:
                f_s = s.k * c + s.k3 * c * c * c
            else:
                p_r, vol_r, n = air
                vol = s.air_volume - c * (s.air_area + 0.5 * s.air_area_slope * c)
                area = s.air_area + s.air_area_slope * c
                if vol <= 0.0 or area <= 0.0:
                    raise VehicleModelError(f"axle {ax.name!r}: the bellows reached the end of "
                                            f"its travel (compression {c:.3f} m)")
                f_s = (p_r * (vol_r / vol) ** n - P_ATM) * area
            f_d = -s.damping * ed  # compression rate -ed
            k = self.axle_index[i]
            z_u = self.q0[k] + q[k]
            r, rd = road[i]
            contact = ax.tyre_stiffness * (r - z_u) + ax.tyre_damping * (rd - qd[k])
            springs.append(f_s)
            dampers.append(f_d)
            contacts.append(contact if contact > 0.0 else 0.0)
        return springs, dampers, contacts

    def _acceleration(self, q, qd, road):
        springs, dampers, contacts = self._forces(q, qd, road)
        force = [0.0] * self.nq
        for i, ax in enumerate(self.v.axles):
            # Deviation from rest: the static spring and tyre forces balance gravity.
            f = springs[i] + dampers[i] - self.statics.suspension_loads[i]
            g = self.ext[i]
            for j in range(self.nq):
                if g[j] != 0.0:
                    force[j] += f * g[j]
            force[self.axle_index[i]] += contacts[i] - self.statics.wheel_loads[i]
        acc = [sum(mij * fj for mij, fj in zip(row, force)) for row in self.minv]
        return acc, dampers, contacts

    def _derivative(self, x, t):
        """The state's derivative at ``(x, t)``, the seat's acceleration and its Wk weighting
        [m/s^2], and each axle's damper and contact forces [N]."""
        nq = self.nq
        q, qd = x[:nq], x[nq:2 * nq]
        road = self.roads(t)
        acc, dampers, contacts = self._acceleration(q, qd, road)
        a_seat = sum(si * ai for si, ai in zip(self.seat, acc))
        dx = list(qd) + acc
        u = a_seat
        o = 2 * nq
        for j, (a0, a1, c1, c2, d) in enumerate(self.wk):
            x1, x2 = x[o + 2 * j], x[o + 2 * j + 1]
            dx += [x2, u - a0 * x1 - a1 * x2]
            u = c1 * x1 + c2 * x2 + d * u
        return dx, a_seat, u, dampers, contacts

    # -- a run, step by step ----------------------------------------------------------------

    def reset(self, x_start: float = 0.0, analyse_from: float = 0.0,
              initial: dict | None = None, duration: float = 10.0) -> None:
        """Put the vehicle at rest (plus ``initial``: coordinate index -> deviation [m, rad])
        at t = 0 with its first axle at road position ``x_start`` [m]; the running indices
        count from ``analyse_from`` [s]; ``duration`` [s]: how much road to realise first
        (an ISO road grows when a run goes further)."""
        self.x_start = float(x_start)
        self.analyse_from = float(analyse_from)
        if self.road == "iso":
            self._grow(self.x_start + self.speed * duration + 10.0)
        self.t = 0.0
        self.x = [0.0] * (2 * self.nq + 2 * len(self.wk))
        for j, value in (initial or {}).items():
            self.x[j] = float(value)
        na = len(self.v.axles)
        self.sums = {"n": 0, "P": [0.0] * na, "P2": [0.0] * na, "S4": [0.0] * na,
                     "air": [0.0] * na, "travel": [0.0] * na, "a2": 0.0, "aw2": 0.0}
        self.signals = self._signals()

    def _signals(self) -> dict:
        """The current signals: per axle the contact force, the dynamic load, the
        suspension travel (extension from rest) and the damper force; the seat's
        acceleration and its Wk-weighted value."""
        q = self.x[:self.nq]
        _, a_seat, a_w, dampers, contacts = self._derivative(self.x, self.t)
        travel = [sum(gj * qj for gj, qj in zip(g, q)) for g in self.ext]
        return {"P": contacts, "F_w": [p - w for p, w in zip(contacts,
                                                             self.statics.wheel_loads)],
                "travel": travel, "damper": dampers, "a_seat": a_seat, "a_w": a_w}

    def _step(self, h: float) -> None:
        x, t = self.x, self.t
        k1 = self._derivative(x, t)[0]
        x2 = [a + 0.5 * h * b for a, b in zip(x, k1)]
        k2 = self._derivative(x2, t + 0.5 * h)[0]
        x3 = [a + 0.5 * h * b for a, b in zip(x, k2)]
        k3 = self._derivative(x3, t + 0.5 * h)[0]
        x4 = [a + h * b for a, b in zip(x, k3)]
        k4 = self._derivative(x4, t + h)[0]
        x = [a + h / 6.0 * (b + 2.0 * c + 2.0 * d + e)
             for a, b, c, d, e in zip(x, k1, k2, k3, k4)]
        if not all(math.isfinite(v) for v in x):
            raise VehicleModelError(f"the state left the finite numbers at t = {t + h:g} s: "
                                    f"try a smaller solver_step")
        self.x, self.t = x, t + h
        sig = self.signals = self._signals()
        if self.t >= self.analyse_from - 1e-12:
            acc = self.sums
            acc["n"] += 1
            for i, w in enumerate(self.statics.wheel_loads):
                p_i = sig["P"][i]
                acc["P"][i] += p_i
                acc["P2"][i] += p_i * p_i
                acc["S4"][i] += (p_i / w) ** 4
                if p_i <= 0.0:
                    acc["air"][i] += h
                acc["travel"][i] = max(acc["travel"][i], abs(sig["travel"][i]))
            acc["a2"] += sig["a_seat"] ** 2
            acc["aw2"] += sig["a_w"] ** 2

    def advance(self, t_end: float) -> None:
        """Integrate to ``t_end`` [s] in steps of the solver step (a shorter last one); an ISO
        road grows first when the run goes past what was realised."""
        if self.road == "iso":
            self._grow(self.x_start + self.speed * t_end + 10.0)
        while self.t < t_end - 1e-12 * max(1.0, t_end):
            self._step(min(self.h, t_end - self.t))

    def running_indices(self) -> dict:
        """The indices over the steps since ``analyse_from``: per axle ``dlc`` (std of the
        contact force over W), ``road_stress`` (mean (P / W)^4), ``time_in_air_s`` and
        ``max_travel_m``; ``ride_rms``, ``ride_rms_w`` at the seat (0 before any step)."""
        acc = self.sums
        n = acc["n"]
        if n == 0:
            na = len(self.v.axles)
            return {"dlc": [0.0] * na, "road_stress": [0.0] * na, "time_in_air_s": [0.0] * na,
                    "max_travel_m": [0.0] * na, "ride_rms": 0.0, "ride_rms_w": 0.0}
        dlc = []
        for i, w in enumerate(self.statics.wheel_loads):
            mean = acc["P"][i] / n
            var = max(acc["P2"][i] / n - mean * mean, 0.0)
            dlc.append(math.sqrt(var) / w)
        return {"dlc": dlc, "road_stress": [s4 / n for s4 in acc["S4"]],
                "time_in_air_s": list(acc["air"]), "max_travel_m": list(acc["travel"]),
                "ride_rms": math.sqrt(acc["a2"] / n), "ride_rms_w": math.sqrt(acc["aw2"] / n)}

    def simulate(self, duration: float, x_start: float = 0.0, analyse_from: float = 0.0,
                 initial: dict | None = None) -> VehicleRun:
        """Run for ``duration`` [s], the first axle starting at road position ``x_start`` [m]
        (the others behind it; the road is flat before 0), the indices over ``t >=
        analyse_from`` [s]; ``initial``: coordinate index -> initial deviation [m, rad]."""
        self.reset(x_start, analyse_from, initial, duration)
        steps = int(round(duration / self.h))
        times, loads, seat = [], [], []
        for _ in range(steps):
            self._step(self.h)
            times.append(self.t)
            loads.append(self.signals["P"])
            seat.append(self.signals["a_seat"])
        indices = self.running_indices()
        if self.sums["n"] < 2:
            raise VehicleModelError(f"the analysed window from {analyse_from:g} s holds "
                                    f"{self.sums['n']} step(s): run longer")
        return VehicleRun(times=times, wheel_loads=loads, seat_acceleration=seat,
                          indices=indices, static_wheel_loads=tuple(self.statics.wheel_loads))
