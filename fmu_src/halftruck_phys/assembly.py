"""The equations of a vehicle (:mod:`halftruck_phys.vehicle`), assembled from its description.

**Coordinates.** The towing unit's bounce at its (loaded) CG and its pitch, each towed unit's
pitch, and each axle's bounce: ``2 + (units - 1) + axles`` of them. A hitch is a constraint,
eliminated exactly: a towed unit's kingpin moves with the fifth wheel under it, so its bounce is
the towing unit's motion at the fifth wheel (each hitch removes one of the two coordinates a
unit would have). All are displacements from the unloaded geometry (springs at their free
length, tyres just touching), up and nose-up positive, small angles.

A point ``x`` of unit ``u`` moves by ``Z_u - x theta_u`` (``Z_u`` the motion of the unit's
origin); :func:`point_row` gives it as a row over the coordinates. The kinetic energy of a unit
of mass ``m`` and inertia ``I`` about its CG ``x_c`` is ``(m z_c'^2 + I theta'^2) / 2``, so the
mass matrix is ``sum m r_c r_c^T + I s s^T`` (``r_c`` the CG's row, ``s`` the pitch's) plus the
axles' masses; each spring, damper and tyre adds ``k g g^T`` over its extension's row ``g``.

**Statics** (:func:`static_equilibrium`, the one home of the static axle loads): the force
method. The unknowns are each suspension's load, each hitch's vertical force and each unit's
pose; the equations are each unit's force and moment balance, each axle's compatibility (the
body point above it has sunk by the tyre's and the spring's static compressions) and each
hitch's (the two units meet). Where a unit rests on more than two supports (a tandem, a tridem
with the kingpin) the loads depend on the compliances: the compatibility equations decide
them, which no lever rule can. A levelled air spring stands at its design height at rest
whatever its load, so its static compliance is zero: the levelling valves take up the body's
position, and the tyres alone share the load among the air axles of one unit. A steel spring's
compliance is its cubic law's, solved by Newton's method.

Pure Python on lists, shipped inside the FMU.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .air_spring import AirSpring
from .parameters import G
from .statics import signed_spring_deflection
from .vehicle import Vehicle


class StaticsError(ValueError):
    """A vehicle without a static equilibrium (it is not carried, or an axle would pull)."""


# -- load case --------------------------------------------------------------------------------

@dataclass(frozen=True)
class LoadedUnit:
    """A unit at a load case: its mass [kg], pitch inertia about its CG [kg m^2] and CG [m]."""

    name: str
    mass: float
    inertia: float
    x_cg: float


def loaded_units(v: Vehicle, load: float = 1.0) -> tuple:
    """Each unit of ``v`` carrying ``load`` (0..1) of its payload (the module
    :mod:`halftruck_phys.vehicle` says how)."""
    out = []
    for u in v.units:
        m_e, x_e, i_e = u.mass, u.x_cg, u.inertia
        p = u.payload
        m_p = load * p.mass
        m = m_e + m_p
        x_c = (m_e * x_e + m_p * p.x) / m
        inertia = (i_e + m_e * (x_e - x_c) ** 2 + m_p * p.length ** 2 / 12.0
                   + m_p * (p.x - x_c) ** 2)
        out.append(LoadedUnit(u.name, m, inertia, x_c))
    return tuple(out)


# -- coordinates ------------------------------------------------------------------------------

def coordinate_names(v: Vehicle) -> tuple:
    """Names of the coordinates, in order: ``z_<unit>`` (the towing unit's CG bounce [m]),
    ``theta_<unit>`` [rad] per unit, ``z_<axle>`` [m] per axle."""
    root = v.units[0].name
    return (f"z_{root}", *(f"theta_{u.name}" for u in v.units),
            *(f"z_{a.name}" for a in v.axles))


def n_coordinates(v: Vehicle) -> int:
    return 1 + len(v.units) + len(v.axles)


def unit_poses(v: Vehicle, units: tuple) -> dict:
    """Unit name -> ``(Z, theta)``: rows over the coordinates of the motion of the unit's
    origin and of its pitch (the hitches eliminated)."""
    n = n_coordinates(v)
    index = {u.name: i for i, u in enumerate(v.units)}
    poses = {}
    root = units[0]
    theta = [0.0] * n
    theta[1] = 1.0
    z0 = [0.0] * n
    z0[0] = 1.0
    z0[1] = root.x_cg  # the CG's bounce is Z - x_c theta
    poses[root.name] = (z0, theta)
    for h in v.hitches:
        z_a, t_a = poses[h.front]
        t_b = [0.0] * n
        t_b[1 + index[h.rear]] = 1.0
        # Z_B - x_rear theta_B = Z_A - x_front theta_A
        z_b = [za - h.x_front * ta + h.x_rear * tb for za, ta, tb in zip(z_a, t_a, t_b)]
        poses[h.rear] = (z_b, t_b)
    return poses


def point_row(poses: dict, unit: str, x: float) -> list:
    """The vertical motion [m] of point ``x`` of ``unit`` as a row over the coordinates."""
    z, t = poses[unit]
    return [zi - x * ti for zi, ti in zip(z, t)]


def axle_row(v: Vehicle, i: int) -> list:
    row = [0.0] * n_coordinates(v)
    row[1 + len(v.units) + i] = 1.0
    return row


def extension_rows(v: Vehicle, units: tuple) -> list:
    """Per axle: its suspension's extension (body point above it minus the axle) as a row."""
    poses = unit_poses(v, units)
    return [[b - a for b, a in zip(point_row(poses, ax.unit, ax.x), axle_row(v, i))]
            for i, ax in enumerate(v.axles)]


# -- statics ----------------------------------------------------------------------------------

@dataclass(frozen=True)
class Statics:
    """The static equilibrium of a vehicle at a load case (SI units).

    Attributes
    ----------
    suspension_loads : tuple of float
        Per axle, the load its suspension carries [N] (compression positive).
    wheel_loads : tuple of float
        Per axle, the load its tyres put on the road [N]: the suspension's plus the axle's
        own weight.
    hitch_loads : tuple of float
        Per hitch, the vertical force the fifth wheel carries [N].
    spring_compressions : tuple of float
        Per axle, the suspension's static compression [m] (0 for a levelled air spring).
    tyre_compressions : tuple of float
        Per axle, the tyres' static compression [m].
    q : tuple of float
        The coordinates at the equilibrium [m, rad] (:func:`coordinate_names`).
    """

    suspension_loads: tuple
    wheel_loads: tuple
    hitch_loads: tuple
    spring_compressions: tuple
    tyre_compressions: tuple
    q: tuple


def _spring_compression(ax, load: float) -> tuple[float, float]:
    """``(compression, d compression / d load)`` of an axle's spring carrying ``load``."""
    s = ax.suspension
    if s.spring == "air":
        return 0.0, 0.0
    e = signed_spring_deflection(s.k, s.k3, load)
    slope = s.k + 3.0 * s.k3 * e * e
    return e, (1.0 / slope if slope > 0.0 else math.inf)


def _gauss(a: list, b: list) -> list | None:
    """``a^-1 b`` by Gaussian elimination with partial pivoting; None when ``a`` is singular."""
    n = len(a)
    m = [list(row) + [rhs] for row, rhs in zip(a, b)]
    scale = max(max(abs(x) for x in row[:n]) for row in m) or 1.0
    for col in range(n):
        piv = max(range(col, n), key=lambda i: abs(m[i][col]))
        if abs(m[piv][col]) <= 1e-13 * scale:
            return None
        m[col], m[piv] = m[piv], m[col]
        for i in range(col + 1, n):
            f = m[i][col] / m[col][col]
            if f != 0.0:
                row, pivot = m[i], m[col]
                for j in range(col, n + 1):
                    row[j] -= f * pivot[j]
    x = [0.0] * n
    for i in range(n - 1, -1, -1):
        x[i] = (m[i][n] - sum(m[i][j] * x[j] for j in range(i + 1, n))) / m[i][i]
    return x


def valve_groups(v: Vehicle) -> list:
    """The levelling valves of ``v``'s air springs: lists of axle indices, one per valve (the
    air axles of one unit naming the same ``valve``; each other air axle alone)."""
    groups: dict = {}
    for i, ax in enumerate(v.axles):
        if ax.suspension.spring == "air":
            key = (ax.unit, ax.valve) if ax.valve else (ax.unit, f"#{i}")
            groups.setdefault(key, []).append(i)
    return list(groups.values())


def static_equilibrium(v: Vehicle, load: float = 1.0, g: float = G) -> Statics:
    """The static equilibrium of ``v`` at load fraction ``load`` under gravity ``g`` (the
    force method of the module docstring).

    Raises
    ------
    StaticsError
        When no unit pose carries the vehicle (too few supports: it would sink or pitch
        freely) or a suspension would have to pull.
    """
    units = loaded_units(v, load)
    index = {u.name: i for i, u in enumerate(v.units)}
    valves = valve_groups(v)
    na, nh, nu, nv = len(v.axles), len(v.hitches), len(v.units), len(valves)
    n = na + nh + 2 * nu + nv
    o_h, o_u, o_v = na, na + nh, na + nh + 2 * nu
    valve_of = {i: g for g, members in enumerate(valves) for i in members}

    def extension(x, i, ax):
        """The suspension's extension at rest (body point minus axle) and its gradient."""
        u = index[ax.unit]
        value = (x[o_u + 2 * u] - ax.x * x[o_u + 2 * u + 1]
                 + (x[i] + ax.unsprung_mass * g) / ax.tyre_stiffness)
        return value, {o_u + 2 * u: 1.0, o_u + 2 * u + 1: -ax.x, i: 1.0 / ax.tyre_stiffness}

    def residual_and_jacobian(x):
        r = [0.0] * n
        jac = [[0.0] * n for _ in range(n)]
        row = 0
        for j, u in enumerate(units):  # force and moment balance of each unit
            zr, mr = row, row + 1
            r[zr] -= u.mass * g
            r[mr] -= u.mass * g * u.x_cg
            for i, ax in enumerate(v.axles):
                if index[ax.unit] == j:
                    r[zr] += x[i]
                    r[mr] += x[i] * ax.x
                    jac[zr][i] += 1.0
                    jac[mr][i] += ax.x
            for h_i, h in enumerate(v.hitches):
                if h.rear == u.name:
                    r[zr] += x[o_h + h_i]
                    r[mr] += x[o_h + h_i] * h.x_rear
                    jac[zr][o_h + h_i] += 1.0
                    jac[mr][o_h + h_i] += h.x_rear
                if h.front == u.name:
                    r[zr] -= x[o_h + h_i]
                    r[mr] -= x[o_h + h_i] * h.x_front
                    jac[zr][o_h + h_i] -= 1.0
                    jac[mr][o_h + h_i] -= h.x_front
            row += 2
        for i, ax in enumerate(v.axles):
            if i in valve_of:  # an air spring carries its valve's pressure on its area
                g_i = valve_of[i]
                r[row] = x[i] - x[o_v + g_i] * ax.suspension.air_area
                jac[row][i] = 1.0
                jac[row][o_v + g_i] = -ax.suspension.air_area
            else:  # a steel spring: the body point has sunk by both springs' compressions
                e_t, grad = extension(x, i, ax)
                e_s, de = _spring_compression(ax, x[i])
                r[row] = e_t + e_s
                for j, value in grad.items():
                    jac[row][j] += value
                jac[row][i] += de if math.isfinite(de) else 1e12
            row += 1
        for members in valves:  # each valve holds its bellows' mean height (area-weighted)
            for i in members:
                ax = v.axles[i]
                area = ax.suspension.air_area
                e_t, grad = extension(x, i, ax)
                r[row] += area * e_t
                for j, value in grad.items():
                    jac[row][j] += area * value
            row += 1
        for h_i, h in enumerate(v.hitches):  # the kingpin meets the fifth wheel
            a, b = index[h.front], index[h.rear]
            r[row] = (x[o_u + 2 * a] - h.x_front * x[o_u + 2 * a + 1]
                      - x[o_u + 2 * b] + h.x_rear * x[o_u + 2 * b + 1])
            jac[row][o_u + 2 * a] = 1.0
            jac[row][o_u + 2 * a + 1] = -h.x_front
            jac[row][o_u + 2 * b] = -1.0
            jac[row][o_u + 2 * b + 1] = h.x_rear
            row += 1
        return r, jac

    # Newton's method from an even share of the weight (every compliance finite there);
    # linear springs and air converge in one step.
    weight = sum(u.mass for u in units) * g
    x = [weight / max(na, 1)] * na + [0.0] * (n - na)
    for _ in range(200):
        r, jac = residual_and_jacobian(x)
        step = _gauss(jac, [-ri for ri in r])
        if step is None:
            raise StaticsError(f"vehicle {v.name!r} has no static equilibrium: its units are "
                               f"not carried (a unit with fewer than two supports can sink or "
                               f"pitch freely)")
        x = [xi + si for xi, si in zip(x, step)]
        if max(abs(si) for si in step[:na]) <= 1e-13 * weight:
            break
    r, _ = residual_and_jacobian(x)
    # The first rows balance forces [N] and moments [N m], the rest are lengths [m] (and the
    # air axles' load rows, forces: held to the tighter of the two).
    if not (max(abs(ri) for ri in r[:2 * nu]) <= 1e-8 * max(weight, 1.0)
            and max((abs(ri) for ri in r[2 * nu:]), default=0.0) <= 1e-9):
        raise StaticsError(f"vehicle {v.name!r}: the static equilibrium did not converge")
    loads = tuple(x[:na])
    for ax, w in zip(v.axles, loads):
        # A steel spring may pull (it holds the axle up), an air spring may not; no tyre can.
        wheel = w + ax.unsprung_mass * g
        if wheel <= 0.0 or (w <= 0.0 and ax.suspension.spring == "air"):
            what = "its tyres off the road" if wheel <= 0.0 else \
                "its air spring below atmospheric pressure"
            raise StaticsError(f"vehicle {v.name!r}: at rest axle {ax.name!r} would have "
                               f"{what} (suspension load {w / 1e3:.3g} kN): move the load or "
                               f"the axles" + (", or let the unit's air axles share one valve"
                                               if ax.suspension.spring == "air" else ""))
    springs = tuple(-extension(x, i, ax)[0] if i in valve_of
                    else _spring_compression(ax, loads[i])[0]
                    for i, ax in enumerate(v.axles))
    tyres = tuple((w + ax.unsprung_mass * g) / ax.tyre_stiffness
                  for ax, w in zip(v.axles, loads))
    # The coordinates: the towing unit's CG bounce and every pitch, every axle's bounce.
    z_root = x[o_u] - units[0].x_cg * x[o_u + 1]
    q = (z_root, *(x[o_u + 2 * j + 1] for j in range(nu)), *(-t for t in tyres))
    return Statics(suspension_loads=loads,
                   wheel_loads=tuple(w + ax.unsprung_mass * g for ax, w in zip(v.axles, loads)),
                   hitch_loads=tuple(x[o_h:o_h + nh]), spring_compressions=springs,
                   tyre_compressions=tyres, q=q)


# -- the linearised equations -----------------------------------------------------------------

def air_spring_of(ax, load: float, n: float = 1.4) -> AirSpring:
    """The levelled :class:`~.air_spring.AirSpring` of axle ``ax`` carrying ``load`` [N]."""
    s = ax.suspension
    return AirSpring(s.air_area, s.air_area_slope, s.air_volume, s.air_reservoir,
                     s.air_pipe_diameter, s.air_pipe_length, n, load)


def tangent_stiffnesses(v: Vehicle, statics: Statics, air_n: float = 1.4,
                        preloaded: bool = True) -> tuple:
    """Per axle, its suspension's stiffness [N/m] at the static equilibrium: ``k + 3 k3 e0^2``
    of a steel spring (``k`` about the free length when not ``preloaded``: the study's paper
    mode, no gravity), an air spring's with its air held (``k_high``: the bellows alone, or
    with its reservoir shut off)."""
    out = []
    for ax, w, e in zip(v.axles, statics.suspension_loads, statics.spring_compressions):
        s = ax.suspension
        if s.spring == "air":
            out.append(air_spring_of(ax, w, air_n).stiffness_high())
        else:
            e = e if preloaded else 0.0
            out.append(s.k + 3.0 * s.k3 * e * e)
    return tuple(out)


@dataclass(frozen=True)
class LinearVehicle:
    """``M q'' + C q' + K q = B_k r + B_c r'``: the vehicle linearised about its static
    equilibrium (``q`` the deviation from it, ``r`` the road under each axle, up positive).

    Attributes
    ----------
    names : tuple of str
        The coordinates (:func:`coordinate_names`).
    mass, damping, stiffness : list of list of float
        ``M`` [kg, kg m], ``C`` [N s/m], ``K`` [N/m], square over the coordinates.
    road_stiffness, road_damping : list of list of float
        ``B_k`` [N/m], ``B_c`` [N s/m]: coordinates x axles.
    extension : list of list of float
        Per axle, its suspension's extension as a row over the coordinates.
    statics : Statics
        The equilibrium it is about.
    suspension_stiffness : tuple of float
        Per axle, the tangent stiffness used [N/m].
    """

    names: tuple
    mass: list
    damping: list
    stiffness: list
    road_stiffness: list
    road_damping: list
    extension: list
    statics: Statics
    suspension_stiffness: tuple


def linear_vehicle(v: Vehicle, load: float = 1.0, g: float = G, air_n: float = 1.4,
                   preloaded: bool = True) -> LinearVehicle:
    """The linearised equations of ``v`` at load fraction ``load`` (:class:`LinearVehicle`):
    springs at their tangent stiffness at the static equilibrium (at their free length when
    not ``preloaded``), passive dampers, linear tyres."""
    units = loaded_units(v, load)
    statics = static_equilibrium(v, load, g)
    k_s = tangent_stiffnesses(v, statics, air_n, preloaded)
    n = n_coordinates(v)
    poses = unit_poses(v, units)
    mass = [[0.0] * n for _ in range(n)]
    stiff = [[0.0] * n for _ in range(n)]
    damp = [[0.0] * n for _ in range(n)]

    def add(matrix, c, row):
        if c == 0.0:
            return
        for i, ri in enumerate(row):
            if ri != 0.0:
                for j, rj in enumerate(row):
                    matrix[i][j] += c * ri * rj

    for u in units:
        add(mass, u.mass, point_row(poses, u.name, u.x_cg))
        add(mass, u.inertia, poses[u.name][1])
    ext = extension_rows(v, units)
    b_k = [[0.0] * len(v.axles) for _ in range(n)]
    b_c = [[0.0] * len(v.axles) for _ in range(n)]
    for i, ax in enumerate(v.axles):
        j = 1 + len(v.units) + i
        mass[j][j] += ax.unsprung_mass
        add(stiff, k_s[i], ext[i])
        add(damp, ax.suspension.damping, ext[i])
        stiff[j][j] += ax.tyre_stiffness
        damp[j][j] += ax.tyre_damping
        b_k[j][i] = ax.tyre_stiffness
        b_c[j][i] = ax.tyre_damping
    return LinearVehicle(names=coordinate_names(v), mass=mass, damping=damp, stiffness=stiff,
                         road_stiffness=b_k, road_damping=b_c, extension=ext, statics=statics,
                         suspension_stiffness=k_s)
