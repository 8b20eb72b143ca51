"""Free decay of the body above the driving axle: the measurement of Directive 96/53/EC Annex II.

Annex II (section 3) defines the damping ratio from the heights of successive peaks of the
free oscillation in the same direction, ``D = ln(A1 / A2) / (2 pi)``, estimated from as many
cycles as can be observed, and the frequency from the time of as many cycles as can be
observed. Here, from a trace ``x`` sampled every ``dt`` seconds (the body's vertical
displacement directly above the rear axle about its final static level, recorded by
:func:`halftruck_phys.kernel.integrate` as the run advances):

1. ``x`` goes through a zero-phase low-pass (2nd-order Butterworth at :data:`LOWPASS_HZ`, run
   forward and backward with even extension of :data:`PAD` samples at each end and the
   filter's steady state as initial condition: the convention of ``scipy.signal.filtfilt``).
   The Annex concerns the low-frequency oscillation of the sprung mass, so the wheel-hop ripple
   (~10 Hz) must not make compression peaks of its own. Its gain at 2 Hz is 0.975 and the same
   for every peak, so peak ratios (the damping) and peak times (the frequency) keep.
2. The compression peaks (minima below 0) of the filtered trace from the analysis start on:
   each interior minimum refined by the parabola through it and its two neighbours; a trace
   that starts at rest at a compression (a release test) counts its start as the first peak.
   One peak per compression half-cycle: a compression peak of an oscillation is separated
   from the previous one by a rebound to or above the static level, and by at least one
   period of the low-pass's cut-off (:data:`MIN_PEAK_SPACING`; the filter passes no body
   motion faster than that). A minimum without both belongs to the previous peak's
   compression (wheel-hop ripple, or a second mode's wiggle, on it), and the deeper of the two
   is that compression's peak. Peaks below :data:`PEAK_FLOOR` of the first are dropped: the
   oscillation has died there.
3. Frequency ``(n - 1) / (t_n - t_1)`` over the ``n`` peaks; the logarithmic decrement
   ``delta`` per cycle is the least-squares slope of ``-ln A`` over the peak number (with two
   peaks: ``ln(A1 / A2)`` exactly), ``D = delta / (2 pi)`` and the viscous damping ratio
   ``zeta = delta / sqrt(4 pi^2 + delta^2)``. Fewer than two peaks: the trace shows no
   oscillation to measure, and neither the frequency nor D is measured. The outputs then
   hold the placeholders 0 Hz, ``D = inf``, ``zeta = 1`` with ``peaks`` < 2, which the
   driver reads as "not measured" (``halftruck.standards.road_friendly``), never as values.

The kernels run on both backends of :mod:`halftruck_phys._jit`; the FMU gives the figures as
outputs (``decay_*``) after one ``doStep``, with no per-step call from its host.
"""

from __future__ import annotations

import math

from . import _jit
from ._jit import kernel

#: Cut-off of the zero-phase low-pass [Hz].
LOWPASS_HZ = 5.0
#: Peaks smaller than this fraction of the first are left out.
PEAK_FLOOR = 0.01
#: Shortest time [s] between two compression peaks of body motion: one period of the
#: low-pass's cut-off. An oscillation the filter passes has a longer period; two minima closer
#: than this are ripple on one compression, not two cycles.
MIN_PEAK_SPACING = 1.0 / LOWPASS_HZ
#: Samples of even extension at each end before filtering (3 x the filter's length, as
#: ``scipy.signal.filtfilt`` pads by default).
PAD = 9
#: Slack [s] when deciding whether a sample lies at or after the analysis start.
START_SLACK = 1e-12

#: Layout of :func:`analyse`'s result vector.
DC_PEAKS, DC_FREQUENCY, DC_DECREMENT = range(3)


def lowpass_coefficients(cutoff_hz: float, sample_rate_hz: float) -> list[float]:
    """``[b0, b1, b2, a1, a2]`` of the 2nd-order Butterworth low-pass by the bilinear
    transform with pre-warping (``a0 = 1``): ``H(z) = (b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 +
    a2 z^-2)`` with ``K = tan(pi fc / fs)``, ``b0 = K^2 / (1 + sqrt(2) K + K^2)``."""
    k = math.tan(math.pi * cutoff_hz / sample_rate_hz)
    norm = 1.0 + math.sqrt(2.0) * k + k * k
    b0 = k * k / norm
    return [b0, 2.0 * b0, b0, 2.0 * (k * k - 1.0) / norm,
            (1.0 - math.sqrt(2.0) * k + k * k) / norm]


@kernel(inline=True)
def _extended(x, n, i):
    """Sample ``i`` of ``x[0:n]`` evenly extended by :data:`PAD` at each end (``i`` from 0 to
    ``n + 2 PAD - 1``)."""
    j = i - PAD
    if j < 0:
        return x[-j]
    if j >= n:
        return x[2 * (n - 1) - j]
    return x[j]


@kernel
def zero_phase_lowpass(x, n, c, y):
    """Write the zero-phase low-pass of ``x[0:n]`` (coefficients ``c`` of
    :func:`lowpass_coefficients`) into ``y[0:n + 2 PAD]``, the filtered samples at
    ``y[PAD:PAD + n]``. Needs ``n > PAD``."""
    b0, b1, b2, a1, a2 = c[0], c[1], c[2], c[3], c[4]
    # Steady state of the transposed direct form II for a unit input (scipy's lfilter_zi).
    dc = (b0 + b1 + b2) / (1.0 + a1 + a2)
    zi1 = b2 - a2 * dc
    zi0 = zi1 + b1 - a1 * dc
    m = n + 2 * PAD
    u0 = _extended(x, n, 0)
    z0 = zi0 * u0
    z1 = zi1 * u0
    for i in range(m):
        u = _extended(x, n, i)
        out = z0 + b0 * u
        z0 = z1 + b1 * u - a1 * out
        z1 = b2 * u - a2 * out
        y[i] = out
    u0 = y[m - 1]
    z0 = zi0 * u0
    z1 = zi1 * u0
    for i in range(m - 1, -1, -1):
        u = y[i]
        out = z0 + b0 * u
        z0 = z1 + b1 * u - a1 * out
        z1 = b2 * u - a2 * out
        y[i] = out


@kernel
def compression_peaks(x, first, n, t_first, dt, pt, ph):
    """Compression peaks of ``x[first:n]`` (sample ``first`` at ``t_first`` [s], ``dt`` apart)
    into ``pt`` (times [s]) and ``ph`` (depths [m], positive); returns how many were kept
    (those of at least :data:`PEAK_FLOOR` of the first). ``pt`` and ``ph`` need room for
    ``(n - first) // 2 + 1`` entries.

    One peak per compression half-cycle: a minimum counts as a new peak only when the trace has
    rebounded to or above the static level since the last peak kept and lies at least
    :data:`MIN_PEAK_SPACING` after it; otherwise it belongs to the last peak's half-cycle, and
    the deeper of the two stands (ripple riding on the body's compression makes no peak).
    """
    count = 0
    floor = 0.0
    rebounded = False  # the trace has been at or above the level since the last peak kept
    if n - first > 1 and x[first] < 0.0 and x[first + 1] >= x[first]:
        pt[0] = t_first
        ph[0] = -x[first]
        floor = PEAK_FLOOR * ph[0]
        count = 1
    for i in range(first + 1, n - 1):
        b = x[i]
        if b >= 0.0:
            rebounded = True
        elif b < x[i - 1] and b <= x[i + 1]:
            a = x[i - 1]
            c = x[i + 1]
            den = a - 2.0 * b + c
            shift = 0.5 * (a - c) / den if den != 0.0 else 0.0
            depth = -(b - 0.25 * (a - c) * shift)
            time = t_first + (i - first) * dt + shift * dt
            if count > 0 and (not rebounded or time - pt[count - 1] < MIN_PEAK_SPACING):
                # The same compression as the last peak: the deeper minimum is its peak.
                if depth > ph[count - 1]:
                    pt[count - 1] = time
                    ph[count - 1] = depth
                    if count == 1:
                        floor = PEAK_FLOOR * depth
                rebounded = False
            else:
                if count == 0:
                    floor = PEAK_FLOOR * depth
                if depth >= floor:
                    pt[count] = time
                    ph[count] = depth
                    count += 1
                    rebounded = False
    return count


@kernel
def decrement(ph, count):
    """Least-squares slope of ``-ln ph[k]`` over ``k = 0 .. count - 1`` (``count >= 2``): the
    logarithmic decrement per cycle."""
    k_mean = 0.5 * (count - 1)
    y_mean = 0.0
    for k in range(count):
        y_mean += math.log(ph[k])
    y_mean /= count
    sxy = 0.0
    sxx = 0.0
    for k in range(count):
        d = k - k_mean
        sxy += d * (math.log(ph[k]) - y_mean)
        sxx += d * d
    return -sxy / sxx


@kernel
def analyse(x, n, first, t_first, dt, c, y, pt, ph, out):
    """Filter ``x[0:n]`` into ``y``, find the compression peaks from sample ``first`` on into
    ``pt``/``ph`` and write the peak count, frequency [Hz] and decrement into ``out`` (see the
    module's steps). ``y`` holds ``n + 2 PAD``, ``pt``/``ph`` ``n // 2 + 1`` entries."""
    out[DC_PEAKS] = 0.0
    out[DC_FREQUENCY] = 0.0
    out[DC_DECREMENT] = math.inf
    if n <= PAD or first >= n:
        return
    zero_phase_lowpass(x, n, c, y)
    count = compression_peaks(y, PAD + first, PAD + n, t_first, dt, pt, ph)
    out[DC_PEAKS] = count
    if count >= 2:
        out[DC_FREQUENCY] = (count - 1) / (pt[count - 1] - pt[0])
        out[DC_DECREMENT] = decrement(ph, count)


def first_sample(start_time: float, interval: float, analysis_start: float) -> int:
    """Index of the first sample (taken at ``start_time + i interval`` [s]) at or after
    ``analysis_start`` [s]."""
    at = analysis_start - START_SLACK
    i = max(0, math.ceil((at - start_time) / interval))
    # The sample times as the trace has them, not the division's rounding, decide.
    while i > 0 and start_time + (i - 1) * interval >= at:
        i -= 1
    while start_time + i * interval < at:
        i += 1
    return i


def figures(decrement_value: float, peaks: int, frequency: float) -> dict[str, float]:
    """The Annex's figures from the decrement: frequency [Hz], ``D = delta / (2 pi)`` and the
    viscous ratio ``zeta``, with the number of peaks behind them."""
    if peaks < 2:
        return {"frequency": 0.0, "damping": math.inf, "damping_ratio": 1.0,
                "peaks": float(peaks)}
    d = decrement_value
    return {"frequency": frequency, "damping": d / (2.0 * math.pi),
            "damping_ratio": d / math.sqrt(4.0 * math.pi ** 2 + d * d), "peaks": float(peaks)}


def decay_test(trace, n: int, start_time: float, interval: float, analysis_start: float,
               keep: bool = False) -> dict:
    """The Annex II figures of the trace ``trace[0:n]`` (sampled at ``start_time + i interval``
    [s]) from ``analysis_start`` [s] on: ``frequency`` [Hz], ``damping`` (D), ``damping_ratio``
    and ``peaks``; with ``keep``, also ``filtered`` (the low-passed trace from the analysis
    start), ``peak_times`` [s] and ``peak_depths`` [m] as lists."""
    first = first_sample(start_time, interval, analysis_start)
    y = _jit.zeros(max(n, 1) + 2 * PAD)
    pt = _jit.zeros(max(n, 1) // 2 + 1)
    ph = _jit.zeros(max(n, 1) // 2 + 1)
    out = _jit.zeros(3)
    analyse(_jit.as_array(trace), n, first, start_time + first * interval, interval,
            _jit.array(lowpass_coefficients(LOWPASS_HZ, 1.0 / interval)), y, pt, ph, out)
    peaks = int(out[DC_PEAKS])
    result = figures(float(out[DC_DECREMENT]), peaks, float(out[DC_FREQUENCY]))
    if keep:
        result["filtered"] = _jit.tolist(y[PAD + first:PAD + n]) if n > PAD else []
        result["peak_times"] = _jit.tolist(pt[:peaks])
        result["peak_depths"] = _jit.tolist(ph[:peaks])
    return result
