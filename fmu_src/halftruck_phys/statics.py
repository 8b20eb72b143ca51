"""Static deflection of a cubic spring and the static equilibrium of the half truck."""

from __future__ import annotations

import math

from .parameters import G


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


def static_suspension_deflections(p: dict, g: float = G) -> tuple[float, float]:
    """Static compressions of the front and rear suspension springs [m], both >= 0."""
    w_f, w_r = axle_loads(p["m_s"], p["a1"], p["a2"], g)
    return (cubic_spring_deflection(p["k1"], p["k2"], w_f),
            cubic_spring_deflection(p["k3"], p["k4"], w_r))


def static_wheel_loads(p: dict, g: float = G) -> tuple[float, float]:
    """Static loads of the front and rear wheels on the road [N]: the suspension's share of
    the sprung weight plus the unsprung weight (whatever the mode: it is the load the tyre
    carries at rest)."""
    w_f, w_r = axle_loads(p["m_s"], p["a1"], p["a2"], g)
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
    _, w_r = axle_loads(p["m_s"], p["a1"], p["a2"], g)
    c_r = signed_spring_deflection(p["k3"], p["k4"], w_r)
    c_held = signed_spring_deflection(p["k3"], p["k4"], w_r - force)
    y_ur = force / p["k_tr"]
    y_sr = y_ur + (c_r - c_held)
    wheelbase = p["a1"] + p["a2"]
    # Front body point stays: y_sf = y_s + a1 theta = 0 and y_sr = y_s - a2 theta.
    return {"y_s0": p["a1"] * y_sr / wheelbase, "theta0": -y_sr / wheelbase, "y_uf0": 0.0,
            "y_ur0": y_ur, "defl_r": y_sr - y_ur}


def rear_lift_force(p: dict, extension: float, g: float = G) -> float:
    """Upward force [N] above the rear axle that extends the rear suspension by ``extension``
    [m] from its static position (the Annex II drop test's 80 mm lift)."""
    _, w_r = axle_loads(p["m_s"], p["a1"], p["a2"], g)
    c_r = signed_spring_deflection(p["k3"], p["k4"], w_r)
    return w_r - spring_force(p["k3"], p["k4"], c_r - extension)
