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

4. **iso** -- an ISO 8608 random road: displacement PSD ``Gd(n) = Gd(n0) (n / n0)^-w`` on the
   band ``[road_n_min, road_n_max]`` (cycle/m), zero outside. It is synthesised on the
   ``road_dx`` grid by overlap-added tiles (:func:`iso_road_samples`): tile ``m`` is an inverse
   FFT of :func:`iso_tile_length` samples (at least :data:`ISO_TILE_MIN_LENGTH` metres and
   :data:`ISO_TILE_MIN_WAVES` of the longest band wave), one cosine per FFT bin ``k / L`` of the
   band with the amplitude ``sqrt(2 int Gd dn)`` of its bin's interval (clipped to the band) and
   a random phase; consecutive tiles overlap by half and are weighted by ``sin(pi i / N)``,
   whose squares add up to exactly 1, so the variance is the band integral of Gd everywhere.
   Tiles are independent, so the number of lines grows with the road: one realisation's
   statistics converge to the PSD's as the road gets longer (ergodic), which a fixed set of
   cosines does not do. Tile ``m`` depends only on the seed and ``m``, so a longer realisation
   extends a shorter one. Cached per process (an optimisation uses one road throughout) and
   interpolated as the random road is.
5. **profile** -- a measured longitudinal profile read from ``road_file`` (CSV of distance
   [m], elevation [m]; the format of :mod:`.profile_file`), resampled linearly onto the ``road_dx`` grid from
   its first distance and interpolated as above. Elevations are taken relative to the first
   point, so that the run starts level.

In every sampled road the rear wheel runs on the front wheel's track ``t_d = (a1 + a2)/V``
later, and the profile is flat (0) behind the start.

Evaluation fills a table (:func:`road_table`) at many times in one compiled loop: the integrator
asks for the road inputs at all its stage times once per communication step.
"""

from __future__ import annotations

import math
import random
import threading

from . import _jit
from ._jit import kernel
from .parameters import (ISO_N0, ROAD_BUMP, ROAD_EXTERNAL, ROAD_ISO, ROAD_PROFILE, ROAD_RANDOM,
                         ROAD_SINE, SAMPLED_ROADS, iso_gd_n0)

# Layout of the road-parameter vector passed to kernels.
RP_Y_R, RP_OMEGA, RP_V, RP_TD, RP_BUMP_H, RP_BUMP_L, RP_BUMP_X0, RP_DX = range(8)
N_ROAD_PARAMS = 8

#: Samples drawn per independently seeded block of the random road.
RANDOM_BLOCK = 4096
#: Shortest ISO 8608 synthesis tile [m]: its frequency resolution 1/L (0.0003 cycle/m at the
#: default grid's 3.3-km tiles) is far below any PSD feature a vehicle resolves.
ISO_TILE_MIN_LENGTH = 1000.0
#: A tile holds at least this many of the band's longest waves, so that the sine window's
#: spectral smearing (+-1.5/L) stays a few per cent of the lowest frequency.
ISO_TILE_MIN_WAVES = 20.0
#: Most samples of one tile (2^20: 8 MB per FFT buffer).
ISO_TILE_MAX = 2**20
#: Seed offset of the ISO road's random stream, apart from the random road's blocks.
_ISO_STREAM = 2**63
#: Realisations kept per process (key: the road's parameters).
_ISO_CACHE_SIZE = 8
_iso_cache: dict = {}
_random_cache: dict = {}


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


def iso_band_integral(gd_n0: float, waviness: float, lo: float, hi: float) -> float:
    """Closed-form integral of Gd(n) dn over ``[lo, hi]`` [m^2]: the variance it carries."""
    if abs(waviness - 1.0) < 1e-12:
        return gd_n0 * ISO_N0 * math.log(hi / lo)
    e = 1.0 - waviness
    return gd_n0 * ISO_N0 ** waviness * (hi**e - lo**e) / e


def iso_tile_length(dx: float, n_min: float) -> int:
    """Samples of one ISO synthesis tile on grid ``dx`` [m]: the power of two that covers
    :data:`ISO_TILE_MIN_LENGTH` metres and :data:`ISO_TILE_MIN_WAVES` waves of ``n_min``
    [cycle/m], at most :data:`ISO_TILE_MAX`."""
    need = max(ISO_TILE_MIN_LENGTH, ISO_TILE_MIN_WAVES / n_min) / dx
    n = 16
    while n < need and n < ISO_TILE_MAX:
        n *= 2
    return n


def iso_lines(gd_n0: float, waviness: float, n_min: float, n_max: float, length: float):
    """FFT bins and amplitudes [m] of one tile of ``length`` metres.

    Bin ``k`` stands for the interval ``[(k - 1/2)/L, (k + 1/2)/L]`` clipped to the band; its
    cosine carries that interval's exact PSD integral, amplitude ``sqrt(2 int Gd dn)``, so the
    lines' variances add up to the band integral exactly.
    """
    bins, amps = [], []
    k = max(1, int(math.floor(n_min * length - 0.5)))
    while (k - 0.5) / length < n_max:
        lo = max((k - 0.5) / length, n_min)
        hi = min((k + 0.5) / length, n_max)
        if hi > lo:
            bins.append(k)
            amps.append(math.sqrt(2.0 * iso_band_integral(gd_n0, waviness, lo, hi)))
        k += 1
    return bins, amps


_line_cache: dict = {}
#: Each thread's numpy Mersenne Twister for :func:`iso_tile_phases`.
_generators = threading.local()
_table_cache: dict = {}


def _iso_line_arrays(gd_n0, waviness, n_min, n_max, length):
    """:func:`iso_lines` as backend arrays, cached per process: they depend on the road's PSD
    and tile only, not on its seed, and a study draws many seeds of one road."""
    key = (gd_n0, waviness, n_min, n_max, length)
    hit = _line_cache.get(key)
    if hit is None:
        bins, amps = iso_lines(gd_n0, waviness, n_min, n_max, length)
        hit = _keep(_line_cache, key, (_jit.array(bins), _jit.array(amps)))
    return hit


def _tile_tables(size: int):
    """The FFT twiddles and the window of a tile of ``size`` samples, cached per process
    (every realisation of a road uses the same ones)."""
    hit = _table_cache.get(size)
    if hit is None:
        tw_re, tw_im, window = _jit.zeros(size), _jit.zeros(size), _jit.zeros(size)
        fft_twiddles(size, tw_re, tw_im)
        _fill_window(window)
        hit = _keep(_table_cache, size, (tw_re, tw_im, window))
    return hit


def iso_tile_phases(seed: int, tile: int, count: int):
    """The ``count`` phases [rad] of tile ``tile``: ``2 pi u`` with ``u`` the uniforms of
    ``random.Random(2**63 + seed * 2**21 + tile)`` (the Mersenne Twister stream the standard
    library keeps stable for integer seeds; a road has fewer than 2^21 tiles, see
    ``model.MAX_ROAD_SAMPLES``)."""
    key = _ISO_STREAM + int(seed) * 2**21 + int(tile)
    two_pi = 2.0 * math.pi
    if _jit._np is not None:
        # numpy's Mersenne Twister seeded by the same key words gives the same doubles
        # (init_by_array, genrand_res53; tested), three times faster than a Python loop.
        n_words = max(1, (key.bit_length() + 31) // 32)
        words = [(key >> (32 * i)) & 0xFFFFFFFF for i in range(n_words)]
        # Re-seeding a kept generator costs 17 us, making one 300 us; one per thread, since
        # seeding and drawing are two calls that another thread's tile must not come between.
        state = getattr(_generators, "state", None)
        if state is None:
            state = _generators.state = _jit._np.random.RandomState()
        state.seed(_jit._np.array(words, dtype=_jit._np.uint32))
        return two_pi * state.random_sample(count)
    uniform = random.Random(key).random
    return [two_pi * uniform() for _ in range(count)]


@kernel
def fft_twiddles(n, out_re, out_im):
    """The twiddles of every radix-2 stage of an ``n``-point inverse DFT, stage by stage: the
    stage of butterfly span ``2 h`` holds ``exp(2 pi i k / (2 h))``, ``k < h``, at entries
    ``h + k`` (so each stage reads its twiddles in order, not strided through one table).
    Each is evaluated directly as ``exp(2 pi i j / n)``, ``j = k n / (2 h)``: no rounding
    accumulates, and every stage sees the same values as one table of ``n / 2`` would give."""
    half = 1
    while half < n:
        stride = n // (2 * half)
        for k in range(half):
            angle = 2.0 * math.pi * (k * stride) / n
            out_re[half + k] = math.cos(angle)
            out_im[half + k] = math.sin(angle)
        half *= 2


@kernel
def inverse_fft(re, im, tw_re, tw_im):
    """In place, unnormalised inverse DFT ``x_j = sum_k X_k exp(+2 pi i j k / n)`` of the
    complex array ``re + i im`` (``n`` a power of two; iterative radix-2, twiddles from
    :func:`fft_twiddles`)."""
    n = len(re)
    j = 0
    for i in range(1, n):  # bit-reversal permutation
        bit = n >> 1
        while j & bit:
            j ^= bit
            bit >>= 1
        j |= bit
        if i < j:
            t = re[i]
            re[i] = re[j]
            re[j] = t
            t = im[i]
            im[i] = im[j]
            im[j] = t
    # The stages whose butterflies stay inside aligned blocks of FFT_BLOCK samples run block by
    # block, each block finished while it is in cache; then the rest stage by stage. The same
    # butterflies on the same inputs: the same numbers as stage by stage throughout.
    block = min(n, FFT_BLOCK)
    for base in range(0, n, block):
        size = 2
        while size <= block:
            _butterflies(re, im, tw_re, tw_im, size, base, base + block)
            size *= 2
    size = 2 * block
    while size <= n:
        _butterflies(re, im, tw_re, tw_im, size, 0, n)
        size *= 2


#: Samples (complex) of an FFT block that stays in the L1 cache: 32 KB of doubles.
FFT_BLOCK = 2048


@kernel(inline=True)
def _butterflies(re, im, tw_re, tw_im, size, first, end):
    """The radix-2 butterflies of stage ``size`` on the groups from ``first`` to ``end``."""
    half = size // 2
    for start in range(first, end, size):
        for k in range(half):
            wr = tw_re[half + k]
            wi = tw_im[half + k]
            a = start + k
            b = a + half
            xr = re[b] * wr - im[b] * wi
            xi = re[b] * wi + im[b] * wr
            re[b] = re[a] - xr
            im[b] = im[a] - xi
            re[a] = re[a] + xr
            im[a] = im[a] + xi


@kernel
def _fill_tile_pair(re, im, bins, amps, phases_a, phases_b):
    """The spectrum whose inverse DFT is tile A in ``re`` and tile B in ``im``.

    Tile X is the real part of the one-sided sum of lines ``amps[i] e^(i phases_x[i])`` at bins
    ``bins[i]``, i.e. the inverse DFT of its Hermitian half ``H_X[k] = X_k / 2``,
    ``H_X[N - k] = conj(X_k) / 2`` (so that ``re(x)`` is all there is). Two real sequences share
    one complex transform: ``Z = H_A + i H_B``.
    """
    n = len(re)
    for k in range(n):
        re[k] = 0.0
        im[k] = 0.0
    for i in range(len(bins)):
        b = int(bins[i])
        ca = 0.5 * amps[i] * math.cos(phases_a[i])
        sa = 0.5 * amps[i] * math.sin(phases_a[i])
        re[b] += ca
        im[b] += sa
        re[n - b] += ca
        im[n - b] -= sa
        cb = 0.5 * amps[i] * math.cos(phases_b[i])
        sb = 0.5 * amps[i] * math.sin(phases_b[i])
        re[b] -= sb
        im[b] += cb
        re[n - b] += sb
        im[n - b] += cb


@kernel
def _fill_window(out):
    """The tiles' window ``sin(pi i / N)``, ``N = len(out)``."""
    n = len(out)
    for i in range(n):
        out[i] = math.sin(math.pi * i / n)


@kernel
def _add_windowed(z, tile, window, first):
    """``z[first + i] += window[i] tile[i]`` where ``0 <= first + i < len(z)``."""
    n = len(tile)
    lo = 0 if first >= 0 else -first
    hi = min(n, len(z) - first)
    for i in range(lo, hi):
        z[first + i] += window[i] * tile[i]


@kernel
def _shift(z, offset):
    for k in range(len(z)):
        z[k] -= offset


def iso_road_samples(p: dict, n: int):
    """The first ``n`` grid samples [m] (spacing ``road_dx``) of the ISO road of ``p``.

    Tile ``m`` (``N`` samples, :func:`iso_tile_length`) starts at sample ``(m - 1) N / 2``, so
    every sample from 0 on lies in exactly two tiles, whose window squares add up to 1.
    ``z[0] = 0`` (the run starts level). Cached per process: a shorter request reuses a
    longer realisation, a longer one extends it (twice as long, so growth is cheap).
    """
    gd = iso_gd_n0(p)
    dx = float(p["road_dx"])
    key = (gd, float(p["road_waviness"]), float(p["road_n_min"]), float(p["road_n_max"]),
           int(p["road_seed"]), dx)
    hit = _iso_cache.get(key)
    if hit is not None and len(hit) >= n:
        return hit
    n = max(int(n), 2 * len(hit) if hit is not None else 0)
    size = iso_tile_length(dx, p["road_n_min"])
    hop = size // 2
    bins_a, amps_a = _iso_line_arrays(gd, float(p["road_waviness"]), float(p["road_n_min"]),
                                      float(p["road_n_max"]), size * dx)
    tw_re, tw_im, window = _tile_tables(size)
    re, im = _jit.empty(size), _jit.empty(size)
    z = _jit.zeros(n)
    tiles = (n - 1) // hop + 2
    # Two real tiles per complex transform, always tiles 2j and 2j + 1 together: rounding mixes
    # a pair's two tiles, so a tile's last bits depend on its partner, and a shorter request
    # must pair as a longer one does (a realisation's prefix never changes with its length).
    # Tile (n - 1) // hop + 2, when it is a partner, starts past the end: adding it is a no-op.
    for tile in range(0, tiles, 2):
        phases_a = _jit.as_array(iso_tile_phases(p["road_seed"], tile, len(bins_a)))
        phases_b = _jit.as_array(iso_tile_phases(p["road_seed"], tile + 1, len(bins_a)))
        _fill_tile_pair(re, im, bins_a, amps_a, phases_a, phases_b)
        inverse_fft(re, im, tw_re, tw_im)
        _add_windowed(z, re, window, (tile - 1) * hop)
        _add_windowed(z, im, window, tile * hop)
    _shift(z, z[0])
    return _keep(_iso_cache, key, z)


def _keep(cache: dict, key, value):
    """``cache[key] = value``, dropping the oldest entry when :data:`_ISO_CACHE_SIZE` are
    held; returns ``value``."""
    if len(cache) >= _ISO_CACHE_SIZE and key not in cache:
        cache.pop(next(iter(cache)))
    cache[key] = value
    return value


def profile_samples(xs: list[float], zs: list[float], dx: float, n: int):
    """``n`` samples [m] of the profile at ``xs[0] + k dx`` by linear interpolation, relative
    to the first elevation. The caller checks that the grid stays inside the file."""
    out = _jit.zeros(n)
    j = 0
    x0, z0 = xs[0], zs[0]
    last = len(xs) - 1
    for k in range(n):
        x = x0 + k * dx
        while j < last - 1 and xs[j + 1] < x:
            j += 1
        u = (x - xs[j]) / (xs[j + 1] - xs[j])
        out[k] = zs[j] + min(max(u, 0.0), 1.0) * (zs[j + 1] - zs[j]) - z0
    return out


def sampled_road(p: dict, n: int, profile=None):
    """The first ``n`` grid samples [m] of the sampled road ``p["road"]`` (3, 4 or 5).

    For a profile (5), ``profile`` is its ``(distances, elevations)``; :class:`ValueError`
    when the file is shorter than the grid.
    """
    kind = int(p["road"])
    if kind == ROAD_RANDOM:
        # Cached like the ISO road, so that a study's runs share one road (and step plan).
        key = (float(p["road_sigma"]), float(p["road_alpha"]), float(p["road_dx"]),
               int(p["road_seed"]), int(n))
        hit = _random_cache.get(key)
        if hit is None:
            hit = _keep(_random_cache, key, random_road_samples(
                p["road_sigma"], p["road_alpha"], p["road_dx"], p["road_seed"], n))
        return hit
    if kind == ROAD_ISO:
        return iso_road_samples(p, n)
    if kind == ROAD_PROFILE:
        xs, zs = profile
        length = (n - 1) * p["road_dx"]
        if xs[-1] - xs[0] < length:
            raise ValueError(
                f"road_file {p['road_file']!r} covers {xs[-1] - xs[0]:.6g} m but the run "
                f"needs {length:.6g} m (V = {p['V']:g} m/s, with a {4 * p['road_dx']:g}-m "
                f"margin): shorten the run or extend the file")
        return profile_samples(xs, zs, p["road_dx"], n)
    raise ValueError(f"road = {kind} is not a sampled road")


#: Most random-road samples one run holds (80 MB as float64): 500 km of road on the default
#: 5-cm grid, two hours at 70 m/s.
MAX_ROAD_SAMPLES = 10_000_000


def grown_samples(p: dict, samples, t_end: float, profile=None):
    """The sampled road ``p["road"]`` long enough for the front wheel up to ``t_end`` [s]:
    ``samples`` itself when it already is, else a longer realisation (the same road: a
    realisation is a pure function of the seed and the grid, so regenerating never changes
    what was already used). ``profile`` is a profile road's ``(distances, elevations)``.

    Raises
    ------
    ValueError
        When the road would exceed :data:`MAX_ROAD_SAMPLES` or the profile is too short.
    """
    needed = random_road_length_needed(t_end, p)
    if needed > MAX_ROAD_SAMPLES:
        raise ValueError(
            f"the sampled road to t = {t_end:g} s needs {needed} samples (V = {p['V']:g} m/s, "
            f"road_dx = {p['road_dx']:g} m); at most {MAX_ROAD_SAMPLES} are held: "
            f"shorten the run or raise road_dx")
    if len(samples) >= needed:
        return samples
    # Grow geometrically so that open-ended runs regenerate rarely; a file's length is what
    # it is: ask it for no more than the run needs.
    n = needed if int(p["road"]) == ROAD_PROFILE else min(max(needed, 2 * len(samples)),
                                                           MAX_ROAD_SAMPLES)
    return sampled_road(p, n, profile)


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

    The external road (6) takes its four columns from ``samples[3j:3j+3]``: the input's value
    at time ``samples[3j+2]`` and its time derivative (0: the held value).
    """
    last = len(t) - 1
    td = rp[RP_TD]
    v = rp[RP_V]
    amp = rp[RP_Y_R]
    w = rp[RP_OMEGA]
    inv_dx = 1.0 / rp[RP_DX]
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
        elif kind == ROAD_EXTERNAL:
            # ``samples`` holds the inputs: value, time derivative and the time they were set
            # at, per column (see HalfTruckModel.set_input).
            for j in range(4):
                out[4 * i + j] = samples[3 * j] + samples[3 * j + 1] * (ti - samples[3 * j + 2])
        else:
            _fill_sampled(samples, inv_dx, v, td, t, out)
            return


@kernel(inline=True)
def _segment(samples, k):
    """The Catmull-Rom cubic ``z0 + m0 s + c2 s^2 + c3 s^3`` of grid interval ``k`` (``s`` in
    [0, 1) across it): the Hermite cubic through the samples ``k`` and ``k + 1`` with the
    central-difference slopes, 0 at the first knot so that the profile is C1 from the flat
    road before it."""
    z0 = samples[k]
    z1 = samples[k + 1]
    m0 = 0.0 if k == 0 else 0.5 * (z1 - samples[k - 1])
    m1 = 0.5 * (samples[k + 2] - z0)
    d = z1 - z0
    return z0, m0, 3.0 * d - 2.0 * m0 - m1, m0 + m1 - 2.0 * d


@kernel
def _fill_sampled(samples, inv_dx, v, td, t, out):
    """:func:`fill_road_table` of a sampled road: the Catmull-Rom profile (:func:`_segment`),
    flat before x = 0, under both wheels, the rear on the front's track ``td`` later. The
    caller guarantees every position lies below ``(len(samples) - 2) dx``. Consecutive times
    mostly fall in the same grid interval, so each wheel keeps its interval's coefficients
    until it leaves it."""
    rate = v * inv_dx
    kf = -1
    kr = -1
    zf = mf = af = bf = 0.0
    zr = mr = ar = br = 0.0
    for i in range(len(t)):
        u = v * t[i] * inv_dx
        if u <= 0.0:
            out[4 * i] = 0.0
            out[4 * i + 1] = 0.0
        else:
            k = int(u)  # u > 0: truncation is the floor
            if k != kf:
                kf = k
                zf, mf, af, bf = _segment(samples, k)
            s = u - k
            out[4 * i] = zf + s * (mf + s * (af + s * bf))
            out[4 * i + 1] = (mf + s * (2.0 * af + 3.0 * s * bf)) * rate
        u = v * (t[i] - td) * inv_dx
        if u <= 0.0:
            out[4 * i + 2] = 0.0
            out[4 * i + 3] = 0.0
        else:
            k = int(u)
            if k != kr:
                kr = k
                zr, mr, ar, br = _segment(samples, k)
            s = u - k
            out[4 * i + 2] = zr + s * (mr + s * (ar + s * br))
            out[4 * i + 3] = (mr + s * (2.0 * ar + 3.0 * s * br)) * rate


def road_table(kind: int, rp, samples, t, left_limit_last: bool = False,
               ascending: bool = False):
    """Road displacement and velocity under both wheels at times ``t`` [s].

    ``t`` is a scalar, a sequence or a backend array (see ``_jit``); ``left_limit_last``:
    evaluate the last time as a left limit (see :func:`fill_road_table`); ``ascending``: the
    caller guarantees sorted times, so the last is the largest.

    Returns
    -------
    array (backend type)
        Flat, four entries per time: y_rf [m], dy_rf/dt [m/s], y_rr [m], dy_rr/dt [m/s]
        (``numpy.reshape(out, (-1, 4))`` gives one row per time).
    """
    t = _jit.as_array(t)
    kind = int(kind)
    if kind not in (ROAD_SINE, ROAD_BUMP, *SAMPLED_ROADS, ROAD_EXTERNAL):
        raise ValueError(f"road = {kind!r} is not one of 1 (sine), 2 (bump), 3 (random), "
                         f"4 (iso), 5 (profile), 6 (external)")
    if kind in SAMPLED_ROADS and len(t):
        reach = rp[RP_V] * (t[len(t) - 1] if ascending else _jit.largest(t))
        if reach >= (len(samples) - 2) * rp[RP_DX]:
            raise ValueError(f"sampled road evaluated at x = {reach:.6g} m, beyond its generated "
                             f"length {(len(samples) - 2) * rp[RP_DX]:.6g} m")
    out = _jit.empty(4 * len(t))
    fill_road_table(kind, rp, samples, t, bool(left_limit_last), out)
    return out


def input_breakpoints(kind: int, rp) -> tuple[float, ...]:
    """Times [s] where the road input is not C1 in time: the rear wheel meeting the sine.

    The bump (1 - cos) and the Hermite sampled roads are C1, so a fixed-step integrator loses no
    order on them; the sine's rear onset is a jump in slope (and, through tyre damping, in
    force), so integration steps must end exactly there.
    """
    if int(kind) == ROAD_SINE:
        return (float(rp[RP_TD]),)
    return ()


def sampled_elevation(samples, inv_dx: float, x: float) -> tuple[float, float]:
    """Elevation [m] and slope [1] of a sampled road (grid spacing ``1 / inv_dx``) at position
    ``x`` [m]: the C1 Catmull-Rom profile the kernel reads (:func:`_segment`), flat before 0.
    Plain Python, one position (the vehicle model's road, :mod:`.vehicle_model`)."""
    u = x * inv_dx
    if u <= 0.0:
        return 0.0, 0.0
    k = int(u)
    # The kernel's own arithmetic, as plain Python (a compiled call from here would cost a
    # compilation at first use and a dispatch at every call).
    z0, m0, c2, c3 = _SEGMENT(samples, k)
    s = u - k
    return z0 + s * (m0 + s * (c2 + s * c3)), (m0 + s * (2.0 * c2 + 3.0 * s * c3)) * inv_dx


_SEGMENT = getattr(_segment, "py_func", _segment)
