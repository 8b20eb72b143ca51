"""The Annex II free-decay analysis in the physics package (halftruck_phys.decay) and the
trace the kernel records for it, against scipy's definitions and closed forms."""

import math

import numpy as np
import pytest
from scipy import signal

from halftruck_phys import HalfTruckModel, ModelError
from halftruck_phys import decay as D
from halftruck_phys.parameters import TABLE4_NONLINEAR

DT = 2e-3


def test_lowpass_coefficients_are_scipys_butterworth():
    b, a = signal.butter(2, D.LOWPASS_HZ, fs=1.0 / DT)
    c = D.lowpass_coefficients(D.LOWPASS_HZ, 1.0 / DT)
    assert c == pytest.approx([*b, *a[1:]], rel=1e-13)


@pytest.mark.parametrize("n", [10, 11, 257, 6001])
def test_zero_phase_lowpass_is_scipys_filtfilt_with_even_padding(n):
    rng = np.random.default_rng(n)
    x = np.cumsum(rng.normal(size=n)) * 1e-3 + 0.01 * np.sin(np.arange(n) * 0.4)
    b, a = signal.butter(2, D.LOWPASS_HZ, fs=1.0 / DT)
    expected = signal.filtfilt(b, a, x, padtype="even")
    y = np.zeros(n + 2 * D.PAD)
    D.zero_phase_lowpass(x, n, np.array(D.lowpass_coefficients(D.LOWPASS_HZ, 1 / DT)), y)
    assert np.max(np.abs(y[D.PAD:D.PAD + n] - expected)) <= 1e-12 * np.max(np.abs(x))


@pytest.mark.parametrize("zeta,f_d", [(0.02, 1.1), (0.1, 1.5), (0.25, 1.8)])
def test_a_damped_single_mode_gives_its_frequency_and_decrement(zeta, f_d):
    """x = -A exp(-zeta w_n t) cos(w_d t): compression peaks every 1/f_d, each exp(-delta) of
    the one before, delta = 2 pi zeta / sqrt(1 - zeta^2), D = zeta / sqrt(1 - zeta^2)."""
    t = np.arange(0.0, 12.0 + DT / 2, DT)
    w_d = 2 * math.pi * f_d
    w_n = w_d / math.sqrt(1 - zeta ** 2)
    x = -0.05 * np.exp(-zeta * w_n * t) * np.cos(w_d * t)
    # From half a period on (an extension there): every peak is an interior minimum, 1 / f_d
    # apart, each exp(-delta) of the one before.
    got = D.decay_test(x, len(x), 0.0, DT, 0.5 / f_d, keep=True)
    delta = 2 * math.pi * zeta / math.sqrt(1 - zeta ** 2)
    assert got["peaks"] >= 3
    # The zero-phase low-pass scales a damped exponential by one complex factor: the same for
    # every peak, so it changes neither spacing nor ratio; only a peak within a filter time of
    # the record's end feels the end's padding (the lightly damped case has one there).
    assert got["frequency"] == pytest.approx(f_d, rel=5e-4)
    assert got["damping"] == pytest.approx(zeta / math.sqrt(1 - zeta ** 2), rel=1e-3)
    assert got["damping_ratio"] == pytest.approx(zeta, rel=1e-3)
    assert np.diff(got["peak_times"])[:-1] == pytest.approx(1 / f_d, rel=1e-4)
    ratios = np.array(got["peak_depths"][1:]) / np.array(got["peak_depths"][:-1])
    assert ratios[:-1] == pytest.approx(math.exp(-delta), rel=1e-3)


def test_a_release_trace_counts_its_start_as_the_first_peak():
    """From t = 0 the start is the first compression; the next ones are the interior minima
    at w_d t = 2 pi k - atan(sigma / w_d): frequency (n - 1) w_d / (2 pi (n - 1) - phi)."""
    zeta, f_d = 0.1, 1.5
    t = np.arange(0.0, 12.0 + DT / 2, DT)
    w_d = 2 * math.pi * f_d
    sigma = zeta * w_d / math.sqrt(1 - zeta ** 2)
    x = -0.05 * np.exp(-sigma * t) * np.cos(w_d * t)
    got = D.decay_test(x, len(x), 0.0, DT, 0.0, keep=True)
    n = int(got["peaks"])
    # The even padding mirrors the start: the low-pass rounds that corner off a little.
    assert got["peak_times"][0] == 0.0 and got["peak_depths"][0] == pytest.approx(0.05, rel=0.05)
    phi = math.atan(sigma / w_d)
    assert got["frequency"] == pytest.approx((n - 1) * w_d / (2 * math.pi * (n - 1) - phi),
                                             rel=1e-4)


def test_a_trace_that_does_not_oscillate_is_zero_hz_and_critically_damped():
    t = np.arange(0.0, 12.0, DT)
    x = -0.05 * np.exp(-3.0 * t)  # overdamped creep back to the level: one compression
    got = D.decay_test(x, len(x), 0.0, DT, 0.0)
    assert got == {"frequency": 0.0, "damping": math.inf, "damping_ratio": 1.0, "peaks": 1.0}
    assert D.decay_test(x, 5, 0.0, DT, 0.0)["peaks"] == 0.0  # too short to filter


def test_peaks_start_at_the_analysis_start_and_below_one_per_cent_of_the_first_are_left_out():
    t = np.arange(0.0, 30.0, DT)
    x = -0.05 * np.exp(-0.5 * t) * np.cos(2 * math.pi * t)  # 1 Hz, decays to < 1 % in 9 s
    got = D.decay_test(x, len(x), 0.0, DT, 2.0, keep=True)
    assert min(got["peak_times"]) >= 2.0 - 1e-12
    depths = np.array(got["peak_depths"])
    assert depths.min() >= D.PEAK_FLOOR * depths[0]
    assert len(depths) < 28  # the record has 28 compressions after 2 s; the faint ones go
    assert D.first_sample(0.0, DT, 2.0) == 1000 and D.first_sample(0.0, DT, 2.0005) == 1001


def _release(**extra):
    p = {**TABLE4_NONLINEAR, "gravity": True, "road": 1, "y_r": 0.0, "y_s0": -0.03,
         "decay_interval": DT, **extra}
    m = HalfTruckModel()
    m.update(p)
    return m, p


def test_the_kernel_records_the_body_above_the_rear_axle_at_every_sample_time():
    m, _ = _release(decay_level=0.001)
    m.initialize(0.0, 1.0)
    stepped, _ = _release(decay_level=0.001)
    stepped.initialize(0.0, 1.0)
    a2 = stepped.params["a2"]
    expected = [stepped.signals()["y_s"] - a2 * stepped.signals()["theta"] - 0.001]
    for k in range(1, 501):
        stepped.advance(k * DT)
        s = stepped.signals()
        expected.append(s["y_s"] - a2 * s["theta"] - 0.001)
    m.advance(1.0)
    assert len(m.trace()) == 501
    assert m.trace() == pytest.approx(expected, rel=1e-12, abs=1e-15)
    assert stepped.decay() == pytest.approx(m.decay(), rel=1e-9)


def test_the_decay_outputs_do_not_depend_on_how_the_run_is_cut_or_resumed():
    whole, _ = _release(decay_start=0.5)
    whole.initialize(0.0, 6.0)
    whole.advance(6.0)
    pieces, _ = _release(decay_start=0.5)
    pieces.initialize(0.0, 6.0)
    pieces.advance(2.0)
    snap = pieces.get_snapshot()
    resumed = HalfTruckModel()
    resumed.set_snapshot(snap)
    resumed.advance(6.0)
    assert resumed.trace() == whole.trace()
    assert resumed.outputs() == whole.outputs()
    assert whole.outputs()["decay_peaks"] >= 3 and whole.outputs()["decay_frequency"] > 0.5


def test_without_a_trace_the_decay_outputs_are_zero():
    m = HalfTruckModel()
    m.initialize(0.0, 1.0)
    m.advance(1.0)
    assert all(m.outputs()[n] == 0.0 for n in ("decay_frequency", "decay_damping",
                                                "decay_damping_ratio", "decay_peaks"))
    assert m.trace() == []


def test_a_decay_interval_off_the_step_grid_is_refused_with_its_name():
    m, _ = _release(decay_interval=1.5e-3)
    with pytest.raises(ModelError, match=r"decay_interval = 0.0015 s must be a whole multiple "
                                         r"of solver_step = 0.001 s"):
        m.initialize(0.0, 1.0)
    m = HalfTruckModel()
    with pytest.raises(ModelError, match=r"decay_interval = 2.0 is outside the allowed range"):
        m.set("decay_interval", 2.0)


# -- one compression peak per half-cycle (ripple on a compression makes no peak) -------------
def _peaks_of(x, dt=DT):
    """The compression peaks the kernel keeps on an already filtered trace ``x``."""
    x = np.asarray(x, dtype=float)
    pt, ph = np.zeros(len(x) // 2 + 1), np.zeros(len(x) // 2 + 1)
    count = D.compression_peaks(x, 0, len(x), 0.0, dt, pt, ph)
    return pt[:count], ph[:count]


def test_a_minimum_without_a_rebound_since_the_last_peak_is_the_same_compression():
    """A 1-Hz decay whose first compression carries a narrow hump: two minima in one
    compression, the trace never back at the level between them. One compression is one
    peak (the deeper minimum), and the peaks stay one period apart."""
    t = np.arange(0.0, 6.0, DT)
    x = -0.05 * np.exp(-0.3 * t) * np.cos(2 * math.pi * (t - 0.5))  # compressions at 0.5 + k
    x += 0.03 * np.exp(-((t - 0.45) / 0.02) ** 2)  # a hump inside the first compression
    assert x[(t > 0.3) & (t < 0.7)].max() < 0.0  # no rebound inside it
    pt, ph = _peaks_of(x)
    assert np.diff(pt) == pytest.approx(1.0, abs=0.06)
    # the minima of exp(-s t) cos(w (t - 0.5)): atan(s / w) / w before each compression
    shift = math.atan(0.3 / (2 * math.pi)) / (2 * math.pi)
    assert pt[1:] == pytest.approx(0.5 + np.arange(1, len(pt)) - shift, abs=1e-4)
    assert ph[0] == pytest.approx(-x[(t > 0.3) & (t < 0.7)].min(), rel=1e-3)


def test_minima_closer_than_the_low_passes_period_are_one_compression():
    """The same decay with a spike that crosses the level inside the first compression: a
    rebound, but the two minima are 0.06 s apart, under one period of the 5-Hz cut-off
    (0.2 s), so no body motion the filter passes can have made them: one peak."""
    t = np.arange(0.0, 6.0, DT)
    x = -0.05 * np.exp(-0.3 * t) * np.cos(2 * math.pi * (t - 0.5))
    x += 0.07 * np.exp(-((t - 0.47) / 0.01) ** 2)
    assert x[(t > 0.46) & (t < 0.48)].max() > 0.0  # it does cross the level
    pt, ph = _peaks_of(x)
    assert D.MIN_PEAK_SPACING == pytest.approx(1.0 / D.LOWPASS_HZ)
    assert np.diff(pt).min() > D.MIN_PEAK_SPACING
    assert np.diff(pt) == pytest.approx(1.0, abs=0.06)


def test_wheel_hop_ripple_through_the_low_pass_does_not_raise_the_frequency():
    """A 1.6-Hz body decay (zeta 0.08) under a 9.4-Hz wheel hop of 1.5 x its amplitude
    (zeta 0.02): the 5-Hz low-pass leaves 7 % of the hop, enough for extra minima on the
    compressions (a stiff steel design on real tyres read 2.03 Hz instead of 1.74 that way).
    The figures are the body mode's within the hop's shift of the peak times."""
    zeta, f_d, f_w = 0.08, 1.6, 9.4
    t = np.arange(0.0, 12.0 + DT / 2, DT)
    w_d = 2 * math.pi * f_d
    sigma = zeta * w_d / math.sqrt(1 - zeta ** 2)
    w_w = 2 * math.pi * f_w
    x = (-0.05 * np.exp(-sigma * t) * np.cos(w_d * t)
         - 0.075 * np.exp(-0.02 * w_w * t) * np.cos(w_w * t + 0.7))
    got = D.decay_test(x, len(x), 0.0, DT, 0.5 / f_d, keep=True)
    delta = 2 * math.pi * zeta / math.sqrt(1 - zeta ** 2)
    assert got["frequency"] == pytest.approx(f_d, rel=0.01)
    assert got["damping"] == pytest.approx(delta / (2 * math.pi), rel=0.05)
    assert np.diff(got["peak_times"]).min() > 0.9 / f_d
