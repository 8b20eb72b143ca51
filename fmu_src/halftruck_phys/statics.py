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
