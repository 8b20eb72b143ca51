"""Static deflection of a cubic spring and the static equilibrium of the half truck.

An air spring (``spring_f`` / ``spring_r`` = 1) is levelled: at the static equilibrium it
stands at its design height (no static deflection) whatever its load; held elsewhere long
enough, its quasi-static curve is :meth:`halftruck_phys.air_spring.AirSpring.static_force`.
Every function here reads the load case's body (:func:`halftruck_phys.loading.with_load`).
"""

from __future__ import annotations

import math

from .air_spring import axle_spring
from .loading import with_load
from .parameters import G, SPRING_AIR

#: Per axle: the steel spring's linear and cubic stiffness, and the spring type's parameter.
_STEEL = {"f": ("k1", "k2"), "r": ("k3", "k4")}


def cubic_spring_deflection(k_lin: float, k_cub: float, load: float) -> float:
    """Deflection d >= 0 of a spring ``k_lin*d + k_cub*d**3 = load``.

    Parameters
    ----------
    k_lin : float
        Linear stiffness [N/m], >= 0.
    k_cub : float
        Cubic stiffness [N/m^3], >= 0.
    load : float
        Static load [N], >= 0.

    Returns
    -------
    float
        The unique non-negative root [m]; ``inf`` when both stiffnesses are zero and load > 0.
    """
    if load <= 0.0:
        return 0.0
    if k_cub == 0.0:
        return load / k_lin if k_lin > 0.0 else math.inf
    if k_lin == 0.0:
        return (load / k_cub) ** (1.0 / 3.0)
    # f(d) = k_lin d + k_cub d^3 - load is increasing and convex for d >= 0, so Newton from the
    # smaller of the two one-term roots (a point with f <= 0) converges monotonically.
    d = min(load / k_lin, (load / k_cub) ** (1.0 / 3.0))
    for _ in range(100):
        f = k_lin * d + k_cub * d**3 - load
        step = f / (k_lin + 3.0 * k_cub * d * d)
        d -= step
        if abs(step) <= 1e-15 * max(d, 1e-300):
            break
    return d


def axle_loads(m_s: float, a1: float, a2: float, g: float = G) -> tuple[float, float]:
    """Static loads on the front and rear suspension [N] from moment balance about the CG."""
    weight = m_s * g
    wheelbase = a1 + a2
    return weight * a2 / wheelbase, weight * a1 / wheelbase


def is_air(p: dict, axle: str) -> bool:
    """Whether axle ``axle`` (``"f"``, ``"r"``) of ``p`` has an air spring."""
    return int(p.get(f"spring_{axle}", 0)) == SPRING_AIR


def has_air(p: dict) -> bool:
    """Whether either axle of ``p`` has an air spring."""
    return is_air(p, "f") or is_air(p, "r")


def suspension_loads(p: dict, g: float = G) -> tuple[float, float]:
    """Static loads [N] of the front and rear suspension of ``p`` at its load case."""
    q = with_load(p)
    return axle_loads(q["m_s"], q["a1"], q["a2"], g)


def air_springs(p: dict, g: float = G) -> tuple:
    """The front and rear :class:`~halftruck_phys.air_spring.AirSpring` of ``p``, levelled for
    the load case (None for a steel axle)."""
    loads = suspension_loads(p, g)
    return tuple(axle_spring(p, axle, w) if is_air(p, axle) else None
                 for axle, w in zip("fr", loads))


def axle_static_force(p: dict, axle: str, compression: float, g: float = G) -> float:
    """Quasi-static force [N] of axle ``axle``'s spring at ``compression`` [m] from its
    unloaded length (steel) or from its design height (air)."""
    if is_air(p, axle):
        return air_springs(p, g)["fr".index(axle)].static_force(compression)
    k_lin, k_cub = _STEEL[axle]
    return spring_force(p[k_lin], p[k_cub], compression)


def axle_static_compression(p: dict, axle: str, load: float, g: float = G) -> float:
    """Compression [m] at which axle ``axle``'s spring carries ``load`` [N] quasi-statically
    (measured as :func:`axle_static_force` measures it)."""
    if is_air(p, axle):
        return air_springs(p, g)["fr".index(axle)].static_compression(load)
    k_lin, k_cub = _STEEL[axle]
    return signed_spring_deflection(p[k_lin], p[k_cub], load)


def static_suspension_deflections(p: dict, g: float = G) -> tuple[float, float]:
    """Static compressions of the front and rear suspension springs [m], both >= 0 (0 for a
    levelled air spring)."""
    loads = suspension_loads(p, g)
    return tuple(0.0 if is_air(p, axle) else
                 cubic_spring_deflection(p[_STEEL[axle][0]], p[_STEEL[axle][1]], w)
                 for axle, w in zip("fr", loads))


def static_wheel_loads(p: dict, g: float = G) -> tuple[float, float]:
    """Static loads of the front and rear wheels on the road [N]: the suspension's share of
    the sprung weight plus the unsprung weight (whatever the mode: it is the load the tyre
    carries at rest)."""
    w_f, w_r = suspension_loads(p, g)
    return w_f + p["m_uf"] * g, w_r + p["m_ur"] * g


def spring_force(k_lin: float, k_cub: float, compression: float) -> float:
    """Force [N] of a spring ``k_lin d + k_cub d^3`` at signed compression ``d`` [m]."""
    return k_lin * compression + k_cub * compression**3


def signed_spring_deflection(k_lin: float, k_cub: float, load: float) -> float:
    """Compression [m] (negative: extension) of an odd cubic spring carrying ``load`` [N]."""
    d = cubic_spring_deflection(k_lin, k_cub, abs(load))
    return d if load >= 0.0 else -d


def rear_held_deviation(p: dict, force: float, g: float = G) -> dict[str, float]:
    """Static deviation from the equilibrium when a vertical force ``force`` [N] (up positive)
    holds the body directly above the rear axle (Directive 96/53/EC Annex II pull-down/lift).

    A force on the rear suspension's line changes only the rear suspension load (by
    ``-force``) and the rear tyre load (likewise); the front stays as it is. Returns the
    initial-deviation parameters ``y_s0, theta0, y_uf0, y_ur0`` and the rear suspension
    deflection change ``defl_r`` [m] (extension positive).
    """
    p = with_load(p)
    _, w_r = suspension_loads(p, g)
    c_r = axle_static_compression(p, "r", w_r, g)
    c_held = axle_static_compression(p, "r", w_r - force, g)
    y_ur = force / p["k_tr"]
    y_sr = y_ur + (c_r - c_held)
    wheelbase = p["a1"] + p["a2"]
    # Front body point stays: y_sf = y_s + a1 theta = 0 and y_sr = y_s - a2 theta.
    return {"y_s0": p["a1"] * y_sr / wheelbase, "theta0": -y_sr / wheelbase, "y_uf0": 0.0,
            "y_ur0": y_ur, "defl_r": y_sr - y_ur}


def rear_lift_force(p: dict, extension: float, g: float = G) -> float:
    """Upward force [N] above the rear axle that extends the rear suspension by ``extension``
    [m] from its static position (the Annex II drop test's 80 mm lift)."""
    _, w_r = suspension_loads(p, g)
    c_r = axle_static_compression(p, "r", w_r, g)
    return w_r - axle_static_force(p, "r", c_r - extension, g)
