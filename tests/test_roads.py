"""Road profiles against their own definitions, and the random road against eq. 8."""

import math

import numpy as np
import pytest
from scipy.signal import welch

from halftruck_phys.parameters import ROAD_RANDOM, defaults
from halftruck_phys.roads import (random_road_length_needed, random_road_samples,
                                  road_param_vector, road_psd, road_table, standard_normals)


def road_profile(t, p, samples=None):
    """(n, 4) road inputs at times ``t`` for parameters ``p`` (random road drawn if needed)."""
    t = np.atleast_1d(np.asarray(t, dtype=float))
    if samples is None:
        samples = np.zeros(4)
        if p["road"] == ROAD_RANDOM:
            samples = random_road_samples(p["road_sigma"], p["road_alpha"], p["road_dx"],
                                          p["road_seed"], random_road_length_needed(t.max(), p))
    return np.reshape(road_table(p["road"], road_param_vector(p), samples, t), (-1, 4))


def params(**kw):
    p = defaults()
    p.update(kw)
    return p


def test_sine_road_front_and_delayed_rear():
    p = params(road=1)
    td = (p["a1"] + p["a2"]) / p["V"]
    t = np.linspace(0.0, 3.0, 3001)
    r = road_profile(t, p)
    w, a = p["omega"], p["y_r"]
    np.testing.assert_allclose(r[:, 0], a * np.sin(w * t), atol=1e-15)
    np.testing.assert_allclose(r[:, 1], a * w * np.cos(w * t), atol=1e-14)
    rear = t >= td
    np.testing.assert_allclose(r[rear, 2], a * np.sin(w * (t[rear] - td)), atol=1e-15)
    np.testing.assert_allclose(r[rear, 3], a * w * np.cos(w * (t[rear] - td)), atol=1e-13)
    assert np.all(r[~rear, 2:] == 0.0)


def test_bump_road_shape_and_delay():
    p = params(road=2, bump_height=0.08, bump_length=3.7, bump_start=7.0)
    v = p["V"]
    td = (p["a1"] + p["a2"]) / v
    t_mid = (7.0 + 1.85) / v
    r = road_profile([0.0, 7.0 / v - 1e-6, t_mid, t_mid + td, (7.0 + 3.7) / v + 1e-6], p)
    assert r[0, 0] == 0.0 and r[1, 0] == 0.0 and r[4, 0] == 0.0
    assert r[2, 0] == pytest.approx(0.08, rel=1e-14)
    assert r[3, 2] == pytest.approx(0.08, rel=1e-12)
    # slope is the time derivative of the height
    t = np.linspace(7.2 / v, 10.5 / v, 200)
    h = 1e-7
    fd = (road_profile(t + h, p)[:, 0] - road_profile(t - h, p)[:, 0]) / (2 * h)
    np.testing.assert_allclose(road_profile(t, p)[:, 1], fd, rtol=1e-6, atol=1e-9)


def test_random_road_is_reproducible_and_extends_itself():
    a = random_road_samples(0.01, 0.15, 0.05, seed=7, n=5000)
    b = random_road_samples(0.01, 0.15, 0.05, seed=7, n=12000)
    c = random_road_samples(0.01, 0.15, 0.05, seed=8, n=5000)
    assert np.array_equal(a, b[:5000])
    assert not np.allclose(a, c)
    assert a[0] == 0.0


def test_innovations_are_standard_normal_and_independent_per_block():
    w = np.concatenate([standard_normals(5, b) for b in range(64)])
    n = w.size
    assert abs(w.mean()) < 4 / math.sqrt(n)  # 4 standard errors
    assert w.var() == pytest.approx(1.0, abs=4 * math.sqrt(2 / n))
    # kurtosis of a normal is 3 (standard error sqrt(24/n))
    assert np.mean(w**4) / w.var() ** 2 == pytest.approx(3.0, abs=4 * math.sqrt(24 / n))
    lag1 = np.corrcoef(w[:-1], w[1:])[0, 1]
    assert abs(lag1) < 4 / math.sqrt(n)
    # other seeds and blocks draw other numbers; the same ones draw the same
    assert standard_normals(5, 0) == standard_normals(5, 0)
    assert standard_normals(5, 1) != standard_normals(5, 0)
    assert standard_normals(6, 0) != standard_normals(5, 0)


def test_random_road_interpolates_its_samples_with_consistent_slope():
    p = params(road=3, road_seed=3, road_dx=0.05)
    z = random_road_samples(p["road_sigma"], p["road_alpha"], 0.05, 3, 400)
    v = p["V"]
    knots = np.arange(1, 300) * 0.05 / v
    np.testing.assert_allclose(road_profile(knots, p, z)[:, 0], z[1:300], atol=1e-15)
    t = np.linspace(0.01, 1.0, 500)
    h = 1e-7
    fd = (road_profile(t + h, p, z)[:, 0] - road_profile(t - h, p, z)[:, 0]) / (2 * h)
    np.testing.assert_allclose(road_profile(t, p, z)[:, 1], fd, rtol=1e-5, atol=1e-9)


def test_random_road_psd_matches_eq8():
    """Sample PSD (Welch) of a long realisation within 10 % of eq. 8 per octave band.

    The exact AR(1) discretisation's spectrum is eq. 8 aliased at the grid's Nyquist rate; below
    a tenth of that rate the aliasing adds well under 1 %, so the band test checks eq. 8 itself.
    """
    sigma, alpha, dx, v = 0.005, 0.15, 0.05, 50 / 3.6
    n = 2**22
    z = random_road_samples(sigma, alpha, dx, seed=11, n=n)[1000:]  # past the flat start
    assert np.var(z) == pytest.approx(sigma**2, rel=0.05)
    fs = v / dx  # temporal sampling rate at speed v [1/s]
    f, pxx = welch(z, fs=fs, nperseg=2**14)  # one-sided PSD in m^2 / Hz
    omega = 2 * np.pi * f
    phi_sample = pxx / (2 * np.pi)  # per rad/s, one-sided like eq. 8
    edges = 2.0 ** np.arange(-1, 7)  # 0.5 .. 64 rad/s octave bands
    nyquist_omega = math.pi * fs
    assert edges[-1] < 0.1 * nyquist_omega
    for lo, hi in zip(edges[:-1], edges[1:]):
        band = (omega >= lo) & (omega < hi)
        ratio = phi_sample[band].mean() / road_psd(omega[band], sigma, alpha, v).mean()
        assert ratio == pytest.approx(1.0, abs=0.10), (lo, hi, ratio)


def test_iso_phases_are_the_standard_librarys_mersenne_twister_stream():
    """With numpy the tile phases come from numpy's MT19937 seeded by the same key words:
    the very doubles random.Random(key).random() gives (the plain-Python path)."""
    import math
    import random

    from halftruck_phys import roads

    for seed, tile in ((0, 0), (1, 5), (2**31 - 1, 1234)):
        key = roads._ISO_STREAM + seed * 2**21 + tile
        uniform = random.Random(key).random
        expected = [2.0 * math.pi * uniform() for _ in range(500)]
        assert [float(v) for v in roads.iso_tile_phases(seed, tile, 500)] == expected
