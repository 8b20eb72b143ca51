"""The analysed window (``lead_in``): indices count only after the lead-in, the run goes on
through it, and the independent reference takes the same window."""

import math

import numpy as np
import pytest

from halftruck.model.reference import simulate_reference
from halftruck_phys import HalfTruckModel
from halftruck_phys.parameters import TABLE3_LINEAR, TABLE4_NONLINEAR

#: Runs whose window starts on the 1-ms step grid (lead_in / V = 2 s) and off it.
ON_GRID = {**TABLE4_NONLINEAR, "road": 4, "gravity": True, "V": 20.0, "lead_in": 40.0}
OFF_GRID = {**ON_GRID, "lead_in": 37.3137}


def run(params, t_end, steps=1):
    m = HalfTruckModel()
    m.update(params)
    m.initialize(0.0, t_end)
    for t in np.linspace(0.0, t_end, steps + 1)[1:]:
        m.advance(float(t))
    return m


def test_window_integrals_are_the_differences_of_the_runs_integrals():
    # The same trajectory without a window, read at t_a = 2 s and at T = 6 s: a time-mean over
    # the window is (T I(T) - t_a I(t_a)) / (T - t_a) of the run's own means from the start.
    t_a, t_end = 2.0, 6.0
    windowed = run(ON_GRID, t_end).indices()
    whole = run({**ON_GRID, "lead_in": 0.0}, t_end, steps=3)  # steps end at 2, 4, 6 s
    head = run({**ON_GRID, "lead_in": 0.0}, t_a).indices()
    tail = whole.indices()

    def window_mean(name, power=1):
        total = t_end * tail[name] ** power - t_a * head[name] ** power
        return (total / (t_end - t_a)) ** (1.0 / power)

    assert windowed["road_damage"] == pytest.approx(window_mean("road_damage"), rel=1e-9)
    for name in ("ride_rms", "ride_rms_w", "travel_rms_f", "travel_rms_r"):
        assert windowed[name] == pytest.approx(window_mean(name, 2), rel=1e-9), name
    for name in ("road_stress_f", "road_stress_r", "liftoff_f", "liftoff_r"):
        assert windowed[name] == pytest.approx(window_mean(name), rel=1e-9, abs=1e-15), name
    # a dose is a fourth power's integral, not a mean: the window's is the difference
    for name in ("vdv", "vdv_w"):
        dose = tail[name] ** 4 - head[name] ** 4
        assert windowed[name] == pytest.approx(dose ** 0.25, rel=1e-9), name
    # the lead-in is driven, not skipped: the motion at T is the same with and without it
    assert run(ON_GRID, t_end).signals()["y_s"] == whole.signals()["y_s"]


def test_a_lead_in_changes_the_indices_of_a_run_from_rest():
    # Table 3 at c = 1 kN s/m: the body's 0.47-Hz mode builds up over tens of seconds, so the
    # first 500 m from rest under-estimate the DLC that the same 500 m give after driving.
    p = {**TABLE3_LINEAR, "c_sf": 1000.0, "c_sr": 1000.0, "road": 4, "V": 80 / 3.6}
    t = 500.0 / p["V"]
    cold = run(p, t).indices()
    warm = run({**p, "lead_in": 1000.0}, t + 1000.0 / p["V"]).indices()
    assert warm["dlc_f"] > 1.05 * cold["dlc_f"]


def test_indices_do_not_depend_on_the_hosts_communication_steps_across_the_window():
    t_end = 4.0
    one = run(OFF_GRID, t_end).indices()
    stepped = run(OFF_GRID, t_end, steps=400).indices()
    for name, value in one.items():
        assert stepped[name] == pytest.approx(value, rel=1e-12, abs=1e-300), name


def test_before_the_window_no_index_poses_as_a_result():
    # Was: zeros (and unit stress factors) before the window, which read as results of an
    # empty window; now NaN with one warning (a run to 1.0 s alone is refused at initialise).
    m = HalfTruckModel()
    m.update(OFF_GRID)
    m.initialize(0.0, 4.0)
    m.advance(1.0)  # the window starts at 1.866 s
    ind = m.indices()
    assert all(math.isnan(ind[n]) for n in ("road_damage", "dlc_f", "travel_rms_f",
                                              "road_stress_f")), ind
    assert len(m.warnings) == 1


def test_a_snapshot_inside_the_lead_in_and_inside_the_window_resumes_exactly():
    t_end = 4.0
    straight = run(OFF_GRID, t_end).indices()
    for cut in (1.0, 3.0):
        m = HalfTruckModel()
        m.update(OFF_GRID)
        m.initialize(0.0, t_end)
        m.advance(cut)
        other = HalfTruckModel()
        other.set_snapshot(m.get_snapshot())
        other.advance(t_end)
        for name, value in straight.items():
            assert other.indices()[name] == pytest.approx(value, rel=1e-12, abs=1e-300), \
                (cut, name)


@pytest.mark.parametrize("params,t_end", [
    ({**TABLE4_NONLINEAR, "road": 2, "gravity": True, "lead_in": 5.0}, 4.0),  # bump straddles
    (OFF_GRID, 5.0),
])
def test_the_reference_takes_the_same_window(params, t_end):
    fmu = run(params, t_end).indices()
    ref = simulate_reference(params, t_end).indices
    for name in ("road_damage", "ride_rms", "ride_rms_w", "dlc_f", "dlc_r", "road_stress_f",
                 "travel_rms_f", "travel_rms_r", "max_defl_f", "vdv", "mtvv"):
        assert fmu[name] == pytest.approx(ref[name], rel=2e-4), name
    assert not math.isclose(fmu["road_damage"],
                            run({**params, "lead_in": 0.0}, t_end).indices()["road_damage"],
                            rel_tol=1e-3)
