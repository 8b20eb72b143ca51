"""The time-domain model of any vehicle against the study's own model (for the study vehicle)
and against the independent reference (absolute coordinates, the hitches as Lagrange
multipliers, solve_ivp), on the bump and an ISO road, steel and air."""

from __future__ import annotations

import numpy as np
import pytest

from halftruck_phys import HalfTruckModel, catalogue
from halftruck_phys.parameters import defaults
from halftruck_phys.vehicle import variant
from halftruck_phys.vehicle_model import VehicleModel, VehicleModelError

from halftruck.model.vehicle_reference import VehicleReference


def _reference_loads(v, load, model, run, rtol=1e-9):
    """The reference's wheel loads at the model's step ends, on the model's own road (the
    road profile is shared input: each axle at the first one's position less its offset)."""
    offsets = np.array(v.axle_positions())
    speed = model.speed

    def road(t):
        values = [model.road_at(speed * t - d) for d in offsets]
        return (np.array([z for z, _ in values]), np.array([s * speed for _, s in values]))

    return VehicleReference(v, load).simulate(road, np.array(run.times), rtol=rtol)


def test_the_study_vehicle_runs_as_the_studys_model_does():
    """The general equations, assembled for the study vehicle, against the half truck's own
    kernel (preloaded, Table 4's cubic springs, the bump): the same contact loads."""
    p = {**defaults(), "gravity": True, "road": 2, "V": 50 / 3.6, "bump_start": 2.0}
    run = VehicleModel(catalogue.study_vehicle(p), 1.0, "bump", p).simulate(2.5)
    half = HalfTruckModel()
    half.update(p)
    half.initialize(0.0, 2.5)
    worst = 0.0
    for k in range(49, len(run.times), 50):
        half.advance(run.times[k])
        out = half.outputs()
        worst = max(worst, abs(out["P_f"] - run.wheel_loads[k][0]),
                    abs(out["P_r"] - run.wheel_loads[k][1]))
    peak = max(abs(p_ - w) for row in run.wheel_loads
               for p_, w in zip(row, run.static_wheel_loads))
    assert peak > 5e3  # the bump moves it
    assert worst <= 1e-9 * peak


@pytest.mark.parametrize("name,var,load", [("rigid2", "steel", 0.0), ("rigid2", "air", 1.0),
                                           ("rigid3", "steel", 1.0), ("rigid3", "air", 1.0),
                                           ("artic5", "steel", 1.0), ("artic5", "air", 0.0)])
def test_every_vehicle_on_the_bump_is_the_references(name, var, load):
    v = variant(catalogue.vehicle(name), var)
    model = VehicleModel(v, load, "bump", {"V": 30 / 3.6, "bump_start": 2.0,
                                           "bump_height": 0.04})
    run = model.simulate(2.0)
    ref = _reference_loads(v, load, model, run)
    got = np.array(run.wheel_loads)
    static = np.array(run.static_wheel_loads)
    peak = np.max(np.abs(ref["wheel_loads"] - static), axis=0)
    assert np.all(peak > 0.02 * static)  # every axle goes over it
    assert np.all(np.max(np.abs(got - ref["wheel_loads"]), axis=0) <= 1e-4 * peak)
    seat = np.array(run.seat_acceleration)
    assert np.max(np.abs(seat - ref["seat_acceleration"])) <= 1e-4 * np.max(
        np.abs(ref["seat_acceleration"]))


def test_the_5_axle_vehicle_on_an_iso_road_is_the_references():
    """ISO 8608 class C at 80 km/h: RK4 at 1 ms against DOP853, within the validation's
    tolerance of 1e-3 of each axle's peak dynamic load."""
    v = catalogue.vehicle("artic5")
    model = VehicleModel(v, 1.0, "iso", {"V": 80 / 3.6, "iso_class": 3})
    run = model.simulate(1.2)
    ref = _reference_loads(v, 1.0, model, run, rtol=1e-7)
    got = np.array(run.wheel_loads)
    peak = np.max(np.abs(ref["wheel_loads"] - np.array(run.static_wheel_loads)), axis=0)
    assert np.all(np.max(np.abs(got - ref["wheel_loads"]), axis=0) <= 1e-3 * peak)


def test_a_flat_road_leaves_every_vehicle_at_rest():
    for name in catalogue.NAMES[1:]:
        for var in ("steel", "air"):
            v = variant(catalogue.vehicle(name), var)
            run = VehicleModel(v, 0.0, "flat").simulate(0.3)
            assert max(abs(p - w) for row in run.wheel_loads
                       for p, w in zip(row, run.static_wheel_loads)) <= 1e-9 * max(
                run.static_wheel_loads)


def test_an_unladen_axle_that_leaves_the_road_counts_its_time_in_the_air():
    """The unladen rigid2's drive axle (3 t on the road) over an 8 cm bump at 80 km/h: its
    tyres leave the road; the contact force is never negative."""
    v = variant(catalogue.vehicle("rigid2"), "air")
    run = VehicleModel(v, 0.0, "bump", {"V": 80 / 3.6, "bump_start": 1.0}).simulate(1.5)
    assert run.indices["time_in_air_s"][1] > 0.0
    assert min(row[1] for row in run.wheel_loads) == 0.0


def test_a_reservoir_and_an_unknown_road_are_refused():
    v = variant(catalogue.vehicle("rigid2"), "air")
    import dataclasses

    axle = v.axles[1]
    with_tank = dataclasses.replace(v, axles=(v.axles[0], dataclasses.replace(
        axle, suspension=dataclasses.replace(axle.suspension, air_reservoir=0.02))))
    with pytest.raises(VehicleModelError, match="air_reservoir = 0.02 m3"):
        VehicleModel(with_tank)
    with pytest.raises(VehicleModelError, match="road = 'sine'; allowed: flat, bump, iso"):
        VehicleModel(v, road="sine")
