"""The standards' own numbers: ISO 8608 road PSDs, ISO 2631-1 Wk and its indices, DLC and the
fourth-power law, against closed forms and the standards' tables (not against our own output)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from halftruck_phys import HalfTruckModel, ModelError
from halftruck_phys import kernel as K
from halftruck_phys.comfort import evaluation_method, wk_magnitude_phase
from halftruck_phys.parameters import TABLE3_LINEAR, defaults
from halftruck_phys.profile_file import read_profile
from halftruck_phys.roads import iso_road_samples

# -- ISO 8608 ------------------------------------------------------------------------------------

#: ISO 8608 Table 1, geometric mean Gd(n0) per class A..H [1e-6 m^3].
ISO_TABLE1 = {"A": 16, "B": 64, "C": 256, "D": 1024, "E": 4096, "F": 16384, "G": 65536,
              "H": 262144}


def iso_params(**kw):
    p = defaults()
    p.update({"road": 4, **kw})
    return p


def test_class_table_is_iso_8608_table_1():
    from halftruck_phys.parameters import ISO_CLASSES, ISO_GD_N0

    for i, letter in enumerate(ISO_CLASSES, 1):
        assert ISO_GD_N0[i] == pytest.approx(ISO_TABLE1[letter] * 1e-6, rel=1e-12)


@pytest.mark.parametrize("waviness", [2.0, 2.5])
def test_iso_road_psd_follows_gd_over_the_band(waviness):
    dx = 0.05
    p = iso_params(iso_class=3, road_waviness=waviness, road_seed=7, road_dx=dx)
    z = np.asarray(iso_road_samples(p, 400_000))  # 20 km
    n, psd = signal.welch(z, fs=1.0 / dx, nperseg=8192, detrend="constant")  # one-sided, m^3
    gd_n0 = ISO_TABLE1["C"] * 1e-6
    inside = (n >= 2 * 0.011) & (n <= 0.9 * 2.83)
    expected = gd_n0 * (n[inside] / 0.1) ** -waviness
    ratio = psd[inside] / expected
    assert abs(np.median(ratio) - 1.0) < 0.10, np.median(ratio)
    slope = np.polyfit(np.log(n[inside]), np.log(psd[inside]), 1)[0]
    assert abs(slope + waviness) < 0.1, slope


def test_iso_road_variance_is_the_band_integral():
    p = iso_params(iso_class=4, road_seed=3)
    z = np.asarray(iso_road_samples(p, 2_000_000))  # 100 km: many of the longest waves
    gd = ISO_TABLE1["D"] * 1e-6
    n0, lo, hi = 0.1, 0.011, 2.83
    band = gd * n0**2 * (1.0 / lo - 1.0 / hi)  # integral of Gd(n0) (n/n0)^-2 dn
    assert np.var(z) == pytest.approx(band, rel=0.03)


def test_same_seed_same_road_classes_scale_and_prefix_extends():
    a = np.asarray(iso_road_samples(iso_params(iso_class=3, road_seed=11), 5000)).copy()
    b = np.asarray(iso_road_samples(iso_params(iso_class=3, road_seed=11), 9000))
    c = np.asarray(iso_road_samples(iso_params(iso_class=3, road_seed=12), 5000))
    assert np.array_equal(a, b[:5000])  # same seed: the same road, and a longer one extends it
    assert not np.allclose(a, c)
    # Each class up has 4x the PSD: with the same phases, exactly 2x the elevation.
    stds = [np.std(np.asarray(iso_road_samples(iso_params(iso_class=k, road_seed=11), 20000)))
            for k in range(1, 9)]
    assert np.allclose(np.array(stds[1:]) / np.array(stds[:-1]), 2.0, rtol=1e-9)
    explicit = np.asarray(iso_road_samples(iso_params(road_gd_n0=256e-6, road_seed=11), 5000))
    assert np.allclose(explicit, a, rtol=1e-12, atol=1e-15)


def test_iso_road_is_the_overlap_added_inverse_dft_of_its_lines_whatever_its_length():
    """The synthesis against its definition, written here with numpy's FFT: tile ``m`` is
    ``Re(sum_k A_k e^(i phi_mk) e^(2 pi i j k / N))`` windowed by ``sin(pi j / N)`` and added from
    sample ``(m - 1) N / 2``; then shifted to start level. Two tiles share one complex transform
    in the FMU's code, so the prefix of a realisation must not depend on how many tiles (odd or
    even) a request needed: requests across a pair boundary agree to the last bit."""
    from halftruck_phys import roads

    p = iso_params(iso_class=3, road_seed=5)
    size = roads.iso_tile_length(p["road_dx"], p["road_n_min"])
    hop = size // 2
    n = 3 * hop + 1000  # five tiles: the last one without a partner of its own
    bins, amps = roads.iso_lines(roads.iso_gd_n0(p), p["road_waviness"], p["road_n_min"],
                                 p["road_n_max"], size * p["road_dx"])
    window = np.sin(np.pi * np.arange(size) / size)
    z = np.zeros(n + size)
    for m in range((n - 1) // hop + 2):
        phases = np.asarray(roads.iso_tile_phases(5, m, len(bins)))
        spectrum = np.zeros(size, dtype=complex)
        spectrum[bins] = np.asarray(amps) * np.exp(1j * phases)
        tile = np.real(np.fft.ifft(spectrum)) * size
        first = (m - 1) * hop
        lo = max(0, -first)
        z[first + lo:first + size] += (window * tile)[lo:]
    z = z[:n] - z[0]
    roads._iso_cache.clear()
    got = np.asarray(roads.iso_road_samples(p, n)).copy()
    assert np.max(np.abs(got - z)) < 1e-12 * np.std(z)
    roads._iso_cache.clear()
    shorter = np.asarray(roads.iso_road_samples(p, 2 * hop - 10)).copy()  # three tiles
    assert np.array_equal(shorter, got[:len(shorter)])


def test_rear_wheel_follows_the_front_track_delayed():
    m = HalfTruckModel()
    m.update({"road": 4, "V": 20.0})
    m.initialize(0.0, 5.0)
    td = (m.params["a1"] + m.params["a2"]) / 20.0
    t = np.array([1.0, 2.0, 3.0])
    front = np.reshape(m._road_at(t), (-1, 4))[:, 0]
    rear = np.reshape(m._road_at(t + td), (-1, 4))[:, 2]
    assert np.allclose(front, rear, rtol=0, atol=1e-15)


def test_iso_band_and_grid_are_checked():
    m = HalfTruckModel()
    m.update({"road": 4, "road_n_min": 3.0, "road_n_max": 2.0})
    with pytest.raises(ModelError, match="road_n_min"):
        m.initialize(0.0, 1.0)
    m = HalfTruckModel()
    m.update({"road": 4, "road_dx": 0.5})
    with pytest.raises(ModelError, match="road_dx"):
        m.initialize(0.0, 1.0)


# -- measured profiles ---------------------------------------------------------------------------

def test_profile_is_read_with_header_and_interpolated(tmp_path):
    f = tmp_path / "p.csv"
    f.write_text("distance_m,elevation_m\n" + "".join(f"{0.1 * k:.1f},{0.01 * math.sin(k)}\n"
                                                     for k in range(3000)))
    xs, zs = read_profile(str(f))
    assert len(xs) == 3000 and xs[1] == pytest.approx(0.1)
    m = HalfTruckModel()
    m.update({"road": 5, "road_file": str(f), "V": 10.0, "road_dx": 0.1})
    m.initialize(0.0, 20.0)
    m.advance(20.0)
    out = m.outputs()
    # Front wheel at 200 m = sample 2000; elevations are relative to the first.
    assert out["y_rf"] == pytest.approx(0.01 * math.sin(2000) - 0.0, abs=1e-12)
    assert math.isfinite(out["road_damage"]) and out["road_damage"] > 0


@pytest.mark.parametrize("text,needle", [
    (None, "file not found"),
    ("0,0\n1,0\n1,0.1\n", "does not increase"),
    ("0,0\n1,1e999\n", "a value is not finite"),
    ("0,0\n1,abc\n", "line 2: a field is not a decimal number"),
    ("0,0\n", "at least 2"),
    ("0,0\n1,0\n", "covers 1 m but the run needs"),
])
def test_bad_profiles_fail_at_initialization_with_the_reason(tmp_path, text, needle):
    f = tmp_path / "bad.csv"
    if text is not None:
        f.write_text(text)
    m = HalfTruckModel()
    m.update({"road": 5, "road_file": str(f)})
    with pytest.raises(ModelError, match=needle):
        m.initialize(0.0, 10.0)


def test_profile_road_needs_a_file():
    m = HalfTruckModel()
    m.set("road", 5)
    with pytest.raises(ModelError, match="road_file"):
        m.initialize(0.0, 1.0)


# -- ISO 2631-1 Wk -------------------------------------------------------------------------------

#: ISO 2631-1:1997 Table 3, Wk x 1000 at the one-third-octave bands 0.1 .. 100 Hz (its values
#: are those of the transfer function at the nominal band frequencies).
WK_TABLE3 = {0.1: 31.2, 0.125: 48.6, 0.16: 79.0, 0.2: 121, 0.25: 182, 0.315: 263, 0.4: 352,
             0.5: 418, 0.63: 459, 0.8: 477, 1: 482, 1.25: 484, 1.6: 494, 2: 531, 2.5: 631,
             3.15: 804, 4: 967, 5: 1039, 6.3: 1054, 8: 1036, 10: 988, 12.5: 902, 16: 768,
             20: 636, 25: 513, 31.5: 405, 40: 314, 50: 246, 63: 186, 80: 132, 100: 88.7}


def test_wk_magnitude_matches_iso_2631_table_3():
    for f, tabulated in WK_TABLE3.items():
        mag, _ = wk_magnitude_phase(f)
        # The table gives three significant figures: agreement to its rounding (0.6 of a unit
        # in the last digit, or 0.1 %), far inside ISO 8041's tolerance on an instrument's
        # weighting (+-0.5 dB, i.e. +-6 %, in the main band).
        last_digit = 10.0 ** (math.floor(math.log10(tabulated)) - 2)
        assert abs(1000 * mag - tabulated) <= max(0.6 * last_digit, 1e-3 * tabulated), (f, mag)


def test_wk_phase_matches_the_standards_transfer_function():
    # ISO 8041 defines Wk by its transfer function; evaluate the standard's four factors
    # independently here and compare the phase of the kernel's sections with it.
    w = lambda f: 2 * math.pi * f  # noqa: E731
    for f in WK_TABLE3:
        s = 1j * w(f)
        hh = s**2 / (s**2 + s * w(0.4) * math.sqrt(2) + w(0.4) ** 2)
        hl = w(100) ** 2 / (s**2 + s * w(100) * math.sqrt(2) + w(100) ** 2)
        ht = (1 + s / w(12.5)) / (1 + s / (0.63 * w(12.5)) + s**2 / w(12.5) ** 2)
        hs = ((1 + s / (0.91 * w(2.37)) + s**2 / w(2.37) ** 2)
              / (1 + s / (0.91 * w(3.35)) + s**2 / w(3.35) ** 2) * (2.37 / 3.35) ** 2)
        h = hh * hl * ht * hs
        mag, phase = wk_magnitude_phase(f)
        assert mag == pytest.approx(abs(h), rel=1e-9)
        assert phase == pytest.approx(math.degrees(np.angle(h)), abs=1e-6)


#: Raised-cosine onset of the test sine [s]: slow against every time constant of Wk, so that
#: a_w follows the input's envelope and no start transient adds a peak.
RAMP = 20.0


def _weigh_sine(amplitude, freq, duration, h=1e-3):
    """Run the kernel's Wk states on a sine with a raised-cosine onset over :data:`RAMP`;
    return (ride_rms_w, vdv_w, mtvv, crest)."""
    p = K.param_vector(defaults())
    b = np.linspace(0.0, duration, int(round(duration / h)) + 1)
    t = np.asarray(K.stage_times(b))
    envelope = np.where(t < RAMP, 0.5 * (1 - np.cos(np.pi * t / RAMP)), 1.0)
    u = amplitude * envelope * np.sin(2 * math.pi * freq * t)
    s = np.zeros(K.N_STATE)
    peaks = np.zeros(K.N_PEAKS)
    K.weigh_signal(s, b, p, u, peaks, K.work_arrays())
    rms = math.sqrt(s[K.S_QW2] / duration)
    return rms, s[K.S_QW4] ** 0.25, math.sqrt(peaks[K.PK_EW]), peaks[K.PK_AW] / rms


@pytest.mark.parametrize("freq", [1.0, 5.0, 16.0])
def test_weighted_indices_of_a_pure_sine_have_their_closed_forms(freq):
    amplitude, duration = 2.0, 300.0
    rms, vdv, mtvv, crest = _weigh_sine(amplitude, freq, duration)
    a = amplitude * wk_magnitude_phase(freq)[0]  # steady amplitude of a_w
    # Time averages of sin^2 and sin^4 are 1/2 and 3/8; over the onset the envelope w carries
    # int w^2 = 3 RAMP / 8 and int w^4 = 35 RAMP / 128 instead of RAMP.
    t2 = duration - RAMP + 3 * RAMP / 8
    t4 = duration - RAMP + 35 * RAMP / 128
    assert rms == pytest.approx(a * math.sqrt(t2 / (2 * duration)), rel=2e-3)
    assert vdv == pytest.approx(a * (3 * t4 / 8) ** 0.25, rel=2e-3)
    # Exponential running mean square of a^2 sin^2(wt):
    # a^2/2 (1 - cos(2wt + phi) / sqrt(1 + (2 w tau)^2)), tau = 1 s.
    two_w_tau = 2 * 2 * math.pi * freq * 1.0
    assert mtvv == pytest.approx(a / math.sqrt(2) * math.sqrt(1 + 1 / math.hypot(1, two_w_tau)),
                                 rel=2e-3)
    assert crest == pytest.approx(a / (a * math.sqrt(t2 / (2 * duration))), rel=2e-3)


def test_evaluation_method_follows_iso_2631_limits():
    assert evaluation_method(3.0, 1.0, 1.2, 1.2 * 10**0.25, 10.0)["method"] == "basic"
    high = evaluation_method(9.5, 1.0, 1.2, 1.0, 10.0)
    assert high["method"].startswith("additional") and "crest factor" in high["reasons"][0]
    assert evaluation_method(3.0, 1.0, 1.6, 1.0, 10.0)["method"].startswith("additional")


# -- dynamic load and the fourth-power law --------------------------------------------------------

def test_road_stress_of_a_gaussian_wheel_load_is_1_plus_6dlc2_plus_3dlc4():
    # A linear vehicle on a Gaussian (ISO, many cosines) road has a Gaussian wheel load.
    m = HalfTruckModel()
    m.update({**TABLE3_LINEAR, "c_tf": 700.0, "c_tr": 700.0, "road": 4, "iso_class": 4,
              "V": 80 / 3.6, "road_seed": 5})
    m.initialize(0.0, 300.0)
    m.advance(300.0)
    out = m.outputs()
    for axle in "fr":
        dlc = out[f"dlc_{axle}"]
        assert 0.03 < dlc < 0.5
        gauss = 1 + 6 * dlc**2 + 3 * dlc**4
        assert out[f"road_stress_{axle}"] - 1 == pytest.approx(gauss - 1, rel=0.05)


def test_dlc_uses_the_static_wheel_load_with_the_unsprung_weight():
    p = defaults()
    g = 9.80665
    w_front = p["m_s"] * g * p["a2"] / (p["a1"] + p["a2"]) + p["m_uf"] * g
    m = HalfTruckModel()
    m.update({"road": 2})
    m.initialize(0.0, 3.0)
    m.advance(3.0)
    assert m.wheel_loads[0] == pytest.approx(w_front, rel=1e-12)


def test_a_smooth_ride_has_unit_road_stress_and_zero_dlc():
    m = HalfTruckModel()
    m.update({"road": 1, "y_r": 0.0})
    m.initialize(0.0, 2.0)
    m.advance(2.0)
    out = m.outputs()
    assert out["road_stress_f"] == 1.0 and out["road_stress_r"] == 1.0
    assert out["dlc_f"] == 0.0 and out["ride_rms_w"] == 0.0


def test_fmu_model_and_reference_ride_the_same_iso_road():
    from halftruck.model.reference import simulate_reference

    params = {"road": 4, "iso_class": 5, "road_seed": 21, "V": 25.0}
    t = np.linspace(0.0, 1.0, 11)
    ref = simulate_reference(params, 1.0, t)
    m = HalfTruckModel()
    m.update(params)
    m.initialize(0.0, 1.0)
    road = np.reshape(m._road_at(t), (-1, 4))
    assert np.array_equal(ref.series["y_rf"], road[:, 0])
    assert np.array_equal(ref.series["y_rr"], road[:, 2])
    assert np.ptp(road[:, 0]) > 1e-3  # a class E road, not a flat one
