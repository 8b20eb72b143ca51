"""Exact spectral figures of any linear vehicle: the study's own spectral figures for the study
vehicle, and a long time-domain run of a 5-axle vehicle on one ISO road realisation (each axle
on the same road, delayed) inside the figures' statistical interval."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal
from scipy.interpolate import CubicSpline
from scipy.linalg import null_space

from halftruck_phys import catalogue
from halftruck_phys.parameters import defaults
from halftruck_phys.roads import iso_road_samples
from halftruck_phys.vehicle import variant

from halftruck.model.spectral import spectral_figures
from halftruck.model.vehicle_reference import VehicleReference
from halftruck.model.vehicle_spectral import vehicle_spectral_figures

ISO_C = {**defaults(), "road": 4, "iso_class": 3}


@pytest.mark.parametrize("changes", [{}, {"load": 0.0, "V": 12.0}, {"iso_class": 5}])
def test_the_study_vehicles_figures_are_the_studys_spectral_figures(changes):
    p = {**ISO_C, "k2": 0.0, "k4": 0.0, "V": 80 / 3.6, **changes}
    want = spectral_figures(p).figures
    got = vehicle_spectral_figures(catalogue.study_vehicle(p), p, p["V"], float(p["load"]))
    assert got.dlc == pytest.approx((want["dlc_f"], want["dlc_r"]), rel=1e-9)
    assert got.road_stress == pytest.approx((want["road_stress_f"], want["road_stress_r"]),
                                            rel=1e-9)
    assert got.ride_rms == pytest.approx(want["ride_rms"], rel=1e-9)
    assert got.ride_rms_w == pytest.approx(want["ride_rms_w"], rel=1e-9)
    assert got.travel_rms_m == pytest.approx((want["travel_rms_f"], want["travel_rms_r"]),
                                             rel=1e-9)


def test_a_cubic_spring_is_refused():
    p = {**ISO_C, "V": 20.0}
    with pytest.raises(ValueError, match="cubic spring"):
        vehicle_spectral_figures(catalogue.study_vehicle(p), p, 20.0)


@pytest.mark.parametrize("name,var", [("artic5", "steel"), ("rigid3", "air")])
def test_a_long_run_on_one_road_lies_within_the_exact_figures_interval(name, var):
    """lsim of the reference's constrained linear system (no spectral code) on 6 km of one ISO
    class C realisation at 80 km/h, each axle on the same road its distance later: every
    axle's DLC and the seat's r.m.s. acceleration within 4 standard errors of the exact
    figures (1 / (2 sqrt(B_e L)) of the r.m.s.)."""
    v = variant(catalogue.vehicle(name), var)
    speed = 80 / 3.6
    exact = vehicle_spectral_figures(v, ISO_C, speed)
    ref = VehicleReference(v, 1.0)
    m, c, k = ref.matrices()
    basis = null_space(ref.hitch_rows) if len(ref.hitch_rows) else np.eye(ref.n)
    mr, cr, kr = (basis.T @ x @ basis for x in (m, c, k))
    kt = np.array([a.tyre_stiffness for a in v.axles])
    ct = np.array([a.tyre_damping for a in v.axles])
    b_k = basis.T @ ref.axle_dof.T * kt  # (reduced, axles)
    b_c = basis.T @ ref.axle_dof.T * ct
    nr, na = len(mr), len(v.axles)
    minv = np.linalg.inv(mr)
    a_mat = np.block([[np.zeros((nr, nr)), np.eye(nr)], [-minv @ kr, -minv @ cr]])
    b_mat = np.block([[np.zeros((nr, 2 * na))], [minv @ b_k, minv @ b_c]])
    # Outputs: each axle's dynamic wheel load and the seat's acceleration.
    z_u = ref.axle_dof @ basis  # (axles, reduced)
    seat = ref.seat_row() @ basis
    c_mat = np.vstack([np.hstack([-kt[:, None] * z_u, -ct[:, None] * z_u]),
                       np.hstack([[-seat @ minv @ kr], [-seat @ minv @ cr]])])
    d_mat = np.vstack([np.hstack([np.diag(kt), np.diag(ct)]),
                       np.hstack([[seat @ minv @ b_k], [seat @ minv @ b_c]])])
    length, settle, dt = 6000.0, 300.0, 2e-3
    offsets = np.array(v.axle_positions())
    p = {**ISO_C, "road_seed": 7, "V": speed}
    dx = float(p["road_dx"])
    samples = np.asarray(iso_road_samples(p, int((length + offsets[-1]) / dx) + 8))
    road = CubicSpline(np.arange(samples.size) * dx, samples)
    t = np.arange(0.0, length / speed, dt)
    x_first = offsets[-1] + speed * t  # the last axle starts on the road's first metre
    pos = x_first[:, None] - offsets[None, :]
    u = np.hstack([road(pos), speed * road(pos, 1)])
    _, y, _ = signal.lsim(signal.StateSpace(a_mat, b_mat, c_mat, d_mat), u, t)
    keep = t * speed >= settle
    used = length - settle
    for i in range(na):
        got = np.std(y[keep, i]) / exact.wheel_loads_n[i]
        se = exact.relative_std_error(f"F_w {v.axles[i].name}", used)
        assert abs(got / exact.dlc[i] - 1) < 4 * se, (v.axles[i].name, got, exact.dlc[i], se)
    got = np.std(y[keep, na])
    se = exact.relative_std_error("a_seat", used)
    assert abs(got / exact.ride_rms - 1) < 4 * se, (got, exact.ride_rms, se)
    assert 0.005 < se < 0.2 and math.isfinite(se)  # an interval that can fail


def test_the_spectral_command_takes_a_vehicle_and_refuses_its_suspension_as_parameters(
        tmp_path):
    import json
    import subprocess
    import sys

    out = tmp_path / "s"
    proc = subprocess.run([sys.executable, "-m", "halftruck", "spectral", "--vehicle", "rigid2",
                           "--variant", "air", "--road", "iso:C", "--speed", "80", "--load",
                           "0", "--out", str(out)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    point = json.loads((out / "spectral.json").read_text())["points"][0]
    want = vehicle_spectral_figures(variant(catalogue.vehicle("rigid2"), "air"), ISO_C,
                                    80 / 3.6, 0.0)
    assert point["dlc"] == pytest.approx(list(want.dlc), rel=1e-12)
    assert f"{want.dlc[1]:10.4f}" in proc.stdout
    for args, needle in ((["--set", "k1=5"], "--set k1: --vehicle rigid2 takes its suspension"),
                         (["--setup", "table3"], "--setup: --vehicle rigid2 takes its design"),
                         (["--road", "bump"], "--road bump: exact spectral figures need")):
        proc = subprocess.run([sys.executable, "-m", "halftruck", "spectral", "--vehicle",
                               "rigid2", *args], capture_output=True, text=True)
        assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
        assert needle in proc.stderr
