"""Exact spectral figures of linear designs, and ISO 8608 roads that converge to them."""

import numpy as np
import pytest

from halftruck.model.spectral import SpectralError, frequency_response, spectral_figures
from model_runs import outputs_of, sampled
from halftruck_phys.parameters import TABLE3_LINEAR, TABLE4_NONLINEAR

#: The issue's acceptance setting: linear Table 3 set (no tyre damping), class C, 80 km/h.
ISO_C_80 = {**TABLE3_LINEAR, "road": 4, "iso_class": 3, "V": 80 / 3.6}


@pytest.mark.parametrize("omega", [8.0, 41.2])
def test_frequency_response_is_the_kernels_steady_state_on_a_sine_road(omega):
    # The kernel's own equations (not the reference's matrices) at steady state: after the
    # start transient has died out the response to y_r sin(w t), the rear wheel t_d later, is
    # Im(H y_r e^(i w t)). 8 rad/s is the body's resonance region, 41.2 the study's sine.
    p = {**TABLE3_LINEAR, "c_sf": 2.0e4, "c_sr": 2.0e4, "c_tf": 700.0, "c_tr": 700.0,
         "y_r": 0.01, "omega": omega, "road": 1}
    _, (t, series) = sampled(p, 24.0, 2e-3)
    h = frequency_response(p, np.array([omega]))
    late = t >= 22.0
    for name in ("F_wf", "F_wr", "y_s", "theta", "defl_r"):
        exact = np.imag(h[name][0] * p["y_r"] * np.exp(1j * omega * t[late]))
        amp = abs(h[name][0]) * p["y_r"]
        assert np.max(np.abs(series[name][late] - exact)) < 1e-4 * amp, name
    a_s = np.imag(h["a_s"][0] * p["y_r"] * np.exp(1j * omega * t[late]))
    assert np.max(np.abs(series["a_s"][late] - a_s)) < 1e-4 * abs(h["a_s"][0]) * p["y_r"]


def test_spectral_figures_are_converged_and_quote_the_issue_numbers():
    coarse = spectral_figures(ISO_C_80)
    fine = spectral_figures(ISO_C_80, points_per_decade=8000)
    for name, value in coarse.figures.items():
        assert value == pytest.approx(fine.figures[name], rel=1e-9, abs=1e-15), name
    # The exact values quoted by the issue for this setting.
    assert coarse.figures["dlc_f"] == pytest.approx(0.0728, abs=1e-4)
    assert coarse.figures["ride_rms"] == pytest.approx(0.685, abs=1e-3)
    # Gaussian fourth moments.
    d = coarse.figures["dlc_r"]
    assert coarse.figures["road_stress_r"] == pytest.approx(1 + 6 * d**2 + 3 * d**4, rel=1e-15)
    assert coarse.figures["road_damage"] == pytest.approx(
        3 * (coarse.sigma["F_tf"] ** 4 + coarse.sigma["F_tr"] ** 4), rel=1e-15)


def test_spectral_figures_do_not_depend_on_the_mode_of_a_linear_design():
    a = spectral_figures({**ISO_C_80, "gravity": False}).figures
    b = spectral_figures({**ISO_C_80, "gravity": True}).figures
    assert a == b


def test_the_variance_scales_with_the_road_class():
    # Each class up is 4 x Gd, so every standard deviation doubles.
    c = spectral_figures(ISO_C_80)
    d = spectral_figures({**ISO_C_80, "iso_class": 4})
    for name in ("F_wf", "a_s", "a_w", "defl_r"):
        assert d.sigma[name] == pytest.approx(2 * c.sigma[name], rel=1e-12)


@pytest.mark.parametrize("params,field", [({**TABLE4_NONLINEAR, "road": 4}, "k2"),
                                          ({**TABLE3_LINEAR, "road": 2}, "road")])
def test_spectral_refuses_what_it_cannot_compute(params, field):
    with pytest.raises(SpectralError, match=field):
        spectral_figures(params)


def test_one_long_iso_realisation_converges_to_the_exact_figures():
    # Ergodicity: over 80 km every seed lies within 10 % of the exact stationary value and the
    # seeds' mean within 5 % (with 1024 fixed cosines seeds 1-4 gave dlc_f 0.042-0.055 against
    # 0.0728: the line count did not grow with the road).
    exact = spectral_figures(ISO_C_80).figures
    names = ("dlc_f", "dlc_r", "ride_rms", "ride_rms_w")
    length = 80_000.0
    runs = [outputs_of({**ISO_C_80, "road_seed": seed}, length / ISO_C_80["V"])
            for seed in (1, 2, 3, 4)]
    for name in names:
        values = np.array([r[name] for r in runs])
        assert np.all(np.abs(values / exact[name] - 1) < 0.10), (name, values, exact[name])
        assert abs(values.mean() / exact[name] - 1) < 0.05, name
    # And its Gaussian road stress, through the load on the road, matches too.
    for axle in "fr":
        mean = np.mean([r[f"road_stress_{axle}"] for r in runs])
        assert mean - 1 == pytest.approx(exact[f"road_stress_{axle}"] - 1, rel=0.1)


def test_a_short_realisation_scatters_by_about_its_statistical_error():
    # The standard error the validation report uses: 1 km at 80 km/h gives several per cent.
    exact = spectral_figures(ISO_C_80)
    se = exact.relative_std_error("dlc_f", 1000.0)
    assert 0.05 < se < 0.5
    assert exact.relative_std_error("dlc_f", 4000.0) == pytest.approx(se / 2, rel=1e-12)
    values = [outputs_of({**ISO_C_80, "road_seed": s}, 1000.0 / ISO_C_80["V"])["dlc_f"]
              for s in range(1, 9)]
    spread = np.std(values) / exact.figures["dlc_f"]
    assert spread < 2 * se  # the synthesis (random phases) scatters less than a Gaussian
