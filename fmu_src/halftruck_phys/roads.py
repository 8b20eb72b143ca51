"""Road profiles seen by the front and rear wheels.

Three profiles (the ``road`` parameter):

1. **sine** -- ``y_rf = y_r sin(w t)`` for t >= 0 and ``y_rr = y_r sin(w (t - t_d))`` for
   t >= t_d, flat (0) before: the rear wheel meets the same sinusoid ``t_d = (a1 + a2)/V`` later.
2. **bump** -- one ``1 - cos`` hump of height H and length L starting ``bump_start`` metres
   ahead of the front wheel at t = 0; the rear wheel crosses it t_d later.
3. **random** -- a stationary Gaussian road from the study's first-order shape filter
   (eq. 9) ``dy/dx = -alpha y + white noise`` in space, i.e. ``dy/dt = -V alpha y + zeta`` in
   time, whose one-sided PSD is eq. 8. It is sampled exactly (AR(1) recursion) on a spatial grid
   ``dx`` from a seed and interpolated with C1 cubic Hermite (Catmull-Rom) segments, so that the
   FMU and any reference see the same continuous, differentiable profile. The innovations come
   from the standard library's Mersenne Twister (see :func:`standard_normals`), so the same seed
   gives the same road in every host, with or without numpy.

Evaluation fills a table (:func:`road_table`) at many times in one compiled loop: the integrator
asks for the road inputs at all its stage times once per communication step.
"""

from __future__ import annotations

import math
import random

from . import _jit
from ._jit import kernel
from .parameters import ROAD_BUMP, ROAD_RANDOM, ROAD_SINE

# Layout of the road-parameter vector passed to kernels.
RP_Y_R, RP_OMEGA, RP_V, RP_TD, RP_BUMP_H, RP_BUMP_L, RP_BUMP_X0, RP_DX = range(8)
N_ROAD_PARAMS = 8

#: Samples drawn per independently seeded block of the random road.
RANDOM_BLOCK = 4096


def road_param_vector(p: dict):
    """Pack the road parameters of a parameter dict into the kernel's vector."""
    rp = [0.0] * N_ROAD_PARAMS
    rp[RP_Y_R] = p["y_r"]
    rp[RP_OMEGA] = p["omega"]
    rp[RP_V] = p["V"]
    rp[RP_TD] = (p["a1"] + p["a2"]) / p["V"]
    rp[RP_BUMP_H] = p["bump_height"]
    rp[RP_BUMP_L] = p["bump_length"]
    rp[RP_BUMP_X0] = p["bump_start"]
    rp[RP_DX] = p["road_dx"]
    return _jit.array(rp)


def standard_normals(seed: int, block: int) -> list[float]:
    """The ``RANDOM_BLOCK`` standard-normal innovations of block ``block`` of seed ``seed``.

    Uniforms come from ``random.Random(seed * 2**32 + block).random()``: the one sequence the
    standard library promises to keep the same across Python versions for an integer seed (its
    Mersenne Twister). They are turned into normals by the Box-Muller transform written out here
    (not ``random.gauss``, whose algorithm carries no such promise)::

        z0 = sqrt(-2 ln(1 - u1)) cos(2 pi u2),   z1 = sqrt(-2 ln(1 - u1)) sin(2 pi u2)

    ``1 - u1`` lies in (0, 1], so the logarithm is always finite.
    """
    uniform = random.Random(int(seed) * 2**32 + int(block)).random
    out = []
    two_pi = 2.0 * math.pi
    for _ in range(RANDOM_BLOCK // 2):
        radius = math.sqrt(-2.0 * math.log(1.0 - uniform()))
        angle = two_pi * uniform()
        out.append(radius * math.cos(angle))
        out.append(radius * math.sin(angle))
    return out


def random_road_samples(sigma: float, alpha: float, dx: float, seed: int, n: int):
    """Exact AR(1) samples of the spatial shape-filter road at ``x_k = k dx``, ``k < n``.

    Parameters
    ----------
    sigma : float
        Standard deviation of the stationary road [m].
    alpha : float
        Shape coefficient [1/m].
    dx : float
        Grid spacing [m].
    seed : int
        Seed, 0 <= seed < 2**31; block ``b`` of ``RANDOM_BLOCK`` innovations is
        :func:`standard_normals` ``(seed, b)``, so a longer realisation extends a shorter one.
    n : int
        Number of samples.

    Returns
    -------
    array (backend type, see ``_jit``)
        ``z[0] = 0`` (the vehicle starts on a flat, level point), then
        ``z[k+1] = phi z[k] + sigma sqrt(1 - phi^2) w[k]`` with ``phi = exp(-alpha dx)`` and
        ``w`` standard normal: the exact discretisation, whose stationary variance is sigma^2.
    """
    n = int(n)
    n_blocks = max(1, -(-(n - 1) // RANDOM_BLOCK))
    w = []
    for b in range(n_blocks):
        w += standard_normals(seed, b)
    phi = math.exp(-alpha * dx)
    gain = sigma * math.sqrt(1.0 - phi * phi)
    z = _jit.zeros(n)
    _ar1(z, _jit.array(w), phi, gain)
    return z


@kernel
def _ar1(z, w, phi, gain):
    z[0] = 0.0
    for k in range(len(z) - 1):
        z[k + 1] = phi * z[k] + gain * w[k]


def random_road_length_needed(t_end: float, p: dict) -> int:
    """Samples needed so that the front wheel stays on the grid up to ``t_end`` (with margin)."""
    return int(math.ceil((p["V"] * t_end) / p["road_dx"])) + 4


def road_psd(omega: float, sigma: float, alpha: float, V: float) -> float:
    """One-sided temporal PSD of the random road, the study's eq. 8 [m^2 s/rad].

    ``Phi(w) = (2 alpha V sigma^2 / pi) / (alpha^2 V^2 + w^2)``; its integral over
    ``w`` in [0, inf) is sigma^2. Plain arithmetic: it also accepts numpy arrays.
    """
    return (2.0 * alpha * V * sigma**2 / math.pi) / ((alpha * V) ** 2 + omega**2)


@kernel(inline=True)
def _hermite(samples, dx, x):
    """Catmull-Rom value [m] and slope [-] of the sampled profile at position ``x`` [m].

    Flat (0) before x = 0; the slope at the first knot is 0, so the profile is C1 everywhere.
    The caller guarantees ``x < (len(samples) - 2) dx``.
    """
    if x <= 0.0:
        return 0.0, 0.0
    u = x / dx
    k = int(math.floor(u))
    s = u - k
    z0 = samples[k]
    z1 = samples[k + 1]
    m0 = 0.0 if k == 0 else 0.5 * (z1 - samples[k - 1])
    m1 = 0.5 * (samples[k + 2] - z0)
    s2 = s * s
    s3 = s2 * s
    value = ((2.0 * s3 - 3.0 * s2 + 1.0) * z0 + (s3 - 2.0 * s2 + s) * m0
             + (-2.0 * s3 + 3.0 * s2) * z1 + (s3 - s2) * m1)
    slope = ((6.0 * s2 - 6.0 * s) * z0 + (3.0 * s2 - 4.0 * s + 1.0) * m0
             + (-6.0 * s2 + 6.0 * s) * z1 + (3.0 * s2 - 2.0 * s) * m1) / dx
    return value, slope


@kernel(inline=True)
def _bump(rp, x):
    """Height [m] and slope [-] of the 1-cos hump at road position ``x`` [m]."""
    x0 = rp[RP_BUMP_X0]
    length = rp[RP_BUMP_L]
    if x < x0 or x > x0 + length:
        return 0.0, 0.0
    arg = 2.0 * math.pi * (x - x0) / length
    height = rp[RP_BUMP_H]
    return 0.5 * height * (1.0 - math.cos(arg)), height * math.pi / length * math.sin(arg)


@kernel
def fill_road_table(kind, rp, samples, t, left_limit_last, out):
    """Write y_rf, y_rf', y_rr, y_rr' at each time ``t[i]`` into ``out[4i:4i+4]``.

    Where the input jumps (the rear wheel meeting the sine at ``t_d``: its slope jumps), values
    are right limits, except the last row when ``left_limit_last``: an integration step that
    ends on the jump must see the input from before it.
    """
    last = len(t) - 1
    td = rp[RP_TD]
    v = rp[RP_V]
    amp = rp[RP_Y_R]
    w = rp[RP_OMEGA]
    dx = rp[RP_DX]
    # Rear phase of the sine by angle addition: half the transcendental calls.
    sd = math.sin(w * td)
    cd = math.cos(w * td)
    for i in range(len(t)):
        ti = t[i]
        if kind == ROAD_SINE:
            sn = math.sin(w * ti)
            cs = math.cos(w * ti)
            if ti >= 0.0:
                out[4 * i] = amp * sn
                out[4 * i + 1] = amp * w * cs
            else:
                out[4 * i] = 0.0
                out[4 * i + 1] = 0.0
            if ti > td or (ti == td and not (left_limit_last and i == last)):
                out[4 * i + 2] = amp * (sn * cd - cs * sd)
                out[4 * i + 3] = amp * w * (cs * cd + sn * sd)
            else:
                out[4 * i + 2] = 0.0
                out[4 * i + 3] = 0.0
        elif kind == ROAD_BUMP:
            y, sl = _bump(rp, v * ti)
            out[4 * i] = y
            out[4 * i + 1] = v * sl
            y, sl = _bump(rp, v * (ti - td))
            out[4 * i + 2] = y
            out[4 * i + 3] = v * sl
        else:
            y, sl = _hermite(samples, dx, v * ti)
            out[4 * i] = y
            out[4 * i + 1] = v * sl
            y, sl = _hermite(samples, dx, v * (ti - td))
            out[4 * i + 2] = y
            out[4 * i + 3] = v * sl


def road_table(kind: int, rp, samples, t, left_limit_last: bool = False):
    """Road displacement and velocity under both wheels at times ``t`` [s].

    ``t`` is a scalar, a sequence or a backend array (see ``_jit``); ``left_limit_last``:
    evaluate the last time as a left limit (see :func:`fill_road_table`).

    Returns
    -------
    array (backend type)
        Flat, four entries per time: y_rf [m], dy_rf/dt [m/s], y_rr [m], dy_rr/dt [m/s]
        (``numpy.reshape(out, (-1, 4))`` gives one row per time).
    """
    t = _jit.as_array(t)
    kind = int(kind)
    if kind not in (ROAD_SINE, ROAD_BUMP, ROAD_RANDOM):
        raise ValueError(f"road = {kind!r} is not one of 1 (sine), 2 (bump), 3 (random)")
    if kind == ROAD_RANDOM and len(t):
        reach = rp[RP_V] * _jit.largest(t)
        if reach >= (len(samples) - 2) * rp[RP_DX]:
            raise ValueError(f"random road evaluated at x = {reach:.6g} m, beyond its generated "
                             f"length {(len(samples) - 2) * rp[RP_DX]:.6g} m")
    out = _jit.zeros(4 * len(t))
    fill_road_table(kind, rp, samples, t, bool(left_limit_last), out)
    return out


def input_breakpoints(kind: int, rp) -> tuple[float, ...]:
    """Times [s] where the road input is not C1 in time: the rear wheel meeting the sine.

    The bump (1 - cos) and the Hermite random road are C1, so a fixed-step integrator loses no
    order on them; the sine's rear onset is a jump in slope (and, through tyre damping, in
    force), so integration steps must end exactly there.
    """
    if int(kind) == ROAD_SINE:
        return (float(rp[RP_TD]),)
    return ()
