"""Vehicles as data: the catalogue, the TOML form, the one assembly of the equations and its
statics, against closed forms (the lever rule, a rigid beam on springs), the study's own model
and the independent reference in absolute coordinates (Lagrange multipliers)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from halftruck_phys import catalogue
from halftruck_phys.assembly import (StaticsError, coordinate_names, linear_vehicle,
                                     static_equilibrium)
from halftruck_phys.parameters import G, defaults
from halftruck_phys.statics import suspension_loads
from halftruck_phys.vehicle import VehicleError, variant, vehicle_from_table

from halftruck.model.reference import ReferenceModel
from halftruck.model.vehicle_reference import VehicleReference
from halftruck.model.vehicles import modes, resolve_vehicle, summary

CASES = [(name, var, load) for name in catalogue.NAMES
         for var in catalogue.vehicle(name).variants for load in (1.0, 0.0, 0.4)]


def _two_axle_table(**changes):
    """A two-axle rigid truck as TOML would give it (the tests edit one field at a time)."""
    table = {
        "title": "test truck",
        "units": [{"name": "body", "mass": 6000.0, "inertia": 20000.0, "x_cg": 2.0,
                   "payload": {"mass": 8000.0, "length": 6.0, "x": 3.5}}],
        "axles": [
            {"name": "steer", "unit": "body", "x": 0.0, "unsprung_mass": 700.0,
             "tyre_stiffness": 1.75e6, "tyre_damping": 1e4, "tyres": 2,
             "suspension": {"spring": "steel", "k": 4e5, "damping": 2e4}},
            {"name": "drive", "unit": "body", "x": 5.0, "unsprung_mass": 1100.0,
             "tyre_stiffness": 3.5e6, "tyre_damping": 1e4, "tyres": 4, "drive": True,
             "suspension": {"spring": "steel", "k": 1e6, "k3": 1e7, "damping": 4e4}}],
        "seat": {"unit": "body", "x": 0.0},
    }
    table.update(changes)
    return table


# -- statics against closed forms ------------------------------------------------------------

@pytest.mark.parametrize("load", [1.0, 0.0, 0.3])
def test_the_study_vehicle_has_the_lever_rule_loads_of_the_parameter_table(load):
    p = {**defaults(), "load": load}
    s = static_equilibrium(catalogue.study_vehicle(p), load)
    want = suspension_loads(p)  # moment balance about the CG of the loaded body
    assert s.suspension_loads == pytest.approx(want, rel=1e-12)
    assert s.wheel_loads[0] == pytest.approx(want[0] + p["m_uf"] * G, rel=1e-12)


@pytest.mark.parametrize("var", ["steel", "air"])
@pytest.mark.parametrize("load", [1.0, 0.0])
def test_a_two_axle_truck_has_the_lever_rule_loads(var, load):
    v = variant(catalogue.vehicle("rigid2"), var)
    u = v.units[0]
    p = u.payload
    m = u.mass + load * p.mass
    x_c = (u.mass * u.x_cg + load * p.mass * p.x) / m  # the loaded CG, by hand
    x_f, x_r = (a.x for a in v.axles)
    want_r = m * G * (x_c - x_f) / (x_r - x_f)
    s = static_equilibrium(v, load)
    assert s.suspension_loads[1] == pytest.approx(want_r, rel=1e-9)
    assert s.suspension_loads[0] == pytest.approx(m * G - want_r, rel=1e-9)


def test_an_articulated_truck_with_a_single_axle_trailer_has_the_lever_rule_loads():
    """Statically determinate: the semitrailer on its kingpin and one axle, the tractor on two
    axles and the kingpin's load; the lever rule gives all of it."""
    table = _two_axle_table(
        units=[{"name": "tractor", "mass": 5000.0, "inertia": 5000.0, "x_cg": 1.2},
               {"name": "trailer", "mass": 4000.0, "inertia": 60000.0, "x_cg": 5.0,
                "payload": {"mass": 12000.0, "length": 10.0, "x": 4.5}}],
        hitches=[{"name": "kingpin", "front": "tractor", "x_front": 3.2, "rear": "trailer",
                  "x_rear": 0.0}])
    for axle in table["axles"]:
        axle["unit"] = "tractor"
    table["seat"]["unit"] = "tractor"
    table["axles"].append({**table["axles"][1], "name": "trailer axle", "unit": "trailer",
                           "x": 8.0, "drive": False})
    v = vehicle_from_table(table, "artic3")
    s = static_equilibrium(v, 1.0)
    m_t = 16000.0
    x_t = (4000.0 * 5.0 + 12000.0 * 4.5) / m_t
    w_axle = m_t * G * x_t / 8.0
    kingpin = m_t * G - w_axle
    w_drive = (5000.0 * G * 1.2 + kingpin * 3.2) / 5.0
    assert s.suspension_loads[2] == pytest.approx(w_axle, rel=1e-9)
    assert s.hitch_loads[0] == pytest.approx(kingpin, rel=1e-9)
    assert s.suspension_loads[1] == pytest.approx(w_drive, rel=1e-9)
    assert s.suspension_loads[0] == pytest.approx(5000.0 * G + kingpin - w_drive, rel=1e-9)


def test_a_rigid_body_on_three_linear_supports_shares_its_load_by_their_compliance():
    """Statically indeterminate: three axles under one body. With linear springs and tyres in
    series (stiffness k_i) and the body rigid, the supports' compressions lie on a line:
    W_i = k_i (a + b x_i), with a and b from the force and moment balance (closed form)."""
    table = _two_axle_table()
    table["axles"][1]["suspension"]["k3"] = 0.0
    table["axles"].insert(1, {**table["axles"][1], "name": "middle", "x": 3.6,
                              "suspension": {"spring": "steel", "k": 7e5}})
    v = vehicle_from_table(table, "tri")
    s = static_equilibrium(v, 1.0)
    m = 14000.0
    x_c = (6000.0 * 2.0 + 8000.0 * 3.5) / m
    k = np.array([1 / (1 / a.suspension.k + 1 / a.tyre_stiffness) for a in v.axles])
    x = np.array([a.x for a in v.axles])
    m_u = np.array([a.unsprung_mass for a in v.axles])
    # Each support's compression c_i = a + b x_i carries W_i on the spring and W_i + m_u g
    # on the tyre: c_i = W_i / k_i + m_u g / k_t,i.
    k_t = np.array([a.tyre_stiffness for a in v.axles])
    off = m_u * G / k_t
    lhs = np.array([[np.sum(k), np.sum(k * x)], [np.sum(k * x), np.sum(k * x * x)]])
    rhs = np.array([m * G + np.sum(k * off), m * G * x_c + np.sum(k * off * x)])
    a, b = np.linalg.solve(lhs, rhs)
    want = k * (a + b * x - off)
    assert s.suspension_loads == pytest.approx(want, rel=1e-9)
    assert s.suspension_loads[1] != pytest.approx(s.suspension_loads[2], rel=0.05)


@pytest.mark.parametrize("name,var,load", CASES)
def test_every_catalogue_vehicle_rests_on_its_weight_as_the_reference_finds(name, var, load):
    """The force method (the physics) against minimum potential energy with the hitches and
    the levelling valves as Lagrange multipliers (the reference), for every vehicle."""
    v = variant(catalogue.vehicle(name), var)
    s = static_equilibrium(v, load)
    r = VehicleReference(v, load).statics()
    gross = sum(u.mass + load * u.payload.mass for u in v.units) + sum(
        a.unsprung_mass for a in v.axles)
    assert sum(s.wheel_loads) == pytest.approx(gross * G, rel=1e-12)
    assert np.array(s.wheel_loads) == pytest.approx(r.wheel_loads, rel=1e-9)
    assert np.array(s.hitch_loads) == pytest.approx(r.hitch_loads, rel=1e-9)
    assert min(s.wheel_loads) > 0.0


def test_the_air_axles_of_one_valve_share_one_pressure():
    v = variant(catalogue.vehicle("artic5"), "air")
    s = static_equilibrium(v, 1.0)
    tridem = [w / a.suspension.air_area for a, w in zip(v.axles, s.suspension_loads)
              if a.valve == "tridem"]
    assert len(tridem) == 3 and max(tridem) == pytest.approx(min(tridem), rel=1e-12)
    r = VehicleReference(v, 1.0).statics()
    assert tridem[0] in [pytest.approx(p, rel=1e-9) for p in r.valve_pressures]


def test_a_steel_tandem_without_load_sharing_loads_its_axles_unequally():
    """rigid3's independent tandem (this issue's): the leading axle carries more (the body
    pitches on the soft steer spring), which is what the next issue's groups address."""
    s = static_equilibrium(catalogue.vehicle("rigid3"), 1.0)
    assert s.wheel_loads[1] > 1.1 * s.wheel_loads[2]


# -- the linearised equations ---------------------------------------------------------------

@pytest.mark.parametrize("changes", [{}, {"load": 0.35}, {"gravity": True},
                                     {"gravity": True, "load": 0.0}])
def test_the_study_vehicles_equations_are_the_study_models(changes):
    """The assembly of the study vehicle against the independent scipy reference's own matrices
    (written from the study's equations): about the static equilibrium in preloaded mode, about
    the springs' free length in paper mode (no gravity)."""
    p = {**defaults(), **changes}
    v = catalogue.study_vehicle(p)
    lin = linear_vehicle(v, float(p["load"]), preloaded=bool(p["gravity"]))
    rm = ReferenceModel(p)
    assert coordinate_names(v) == ("z_body", "theta_body", "z_front", "z_rear")
    assert np.asarray(lin.mass) == pytest.approx(rm.M, rel=1e-12, abs=1e-9)
    assert np.asarray(lin.damping) == pytest.approx(rm.C, rel=1e-12, abs=1e-9)
    q = rm.static_equilibrium() if p["gravity"] else np.zeros(4)
    assert np.asarray(lin.stiffness) == pytest.approx(rm.tangent_stiffness(q), rel=1e-9)


@pytest.mark.parametrize("name,var,load", CASES)
def test_every_catalogue_vehicles_modes_are_the_references(name, var, load):
    """The eliminated hitch (physics) against the null space of the hitch constraint in
    absolute coordinates (reference): the same eigenvalues."""
    v = variant(catalogue.vehicle(name), var)
    lin = linear_vehicle(v, load)
    m, c, k = (np.asarray(x) for x in (lin.mass, lin.damping, lin.stiffness))
    n = len(m)
    a = np.block([[np.zeros((n, n)), np.eye(n)],
                  [-np.linalg.solve(m, k), -np.linalg.solve(m, c)]])
    lam = np.linalg.eigvals(a)
    lam = np.sort_complex(lam[lam.imag >= 0.0])
    want = VehicleReference(v, load).eigenvalues()
    assert len(lam) == len(want)
    assert np.max(np.abs(lam - want) / np.abs(want)) < 1e-9
    assert n == 1 + len(v.units) + len(v.axles)  # a hitch removes one coordinate


def test_real_tyres_put_the_wheel_hop_modes_near_10_hz_and_the_body_modes_near_1_to_2_hz():
    """The issue's figures for real tyres: body modes of 1-2 Hz, wheel hop of about 9-13 Hz."""
    for name in ("rigid2", "rigid3", "artic5"):
        ms = modes(linear_vehicle(catalogue.vehicle(name), 1.0))
        n_units = len(catalogue.vehicle(name).units)
        body, hop = ms[:1 + n_units], ms[1 + n_units:]
        assert all(0.9 < m.frequency_hz < 2.2 for m in body), (name, body)
        assert all(8.0 < m.frequency_hz < 13.5 for m in hop), (name, hop)


# -- the description and its errors ----------------------------------------------------------

@pytest.mark.parametrize("edit,needle", [
    (lambda t: t["axles"][0].update(tyre_stiffness=-1.0),
     "axles[0].tyre_stiffness = -1.0 is outside its range; allowed (0, 1e+09] N/m"),
    (lambda t: t["units"][0].update(mass="heavy"), "units[0].mass = 'heavy' is not a number"),
    (lambda t: t["axles"][1].update(tyres=2.5), "axles[1].tyres = 2.5 is not an integer"),
    (lambda t: t["axles"][1]["suspension"].update(spring="rubber"),
     "axles[1].suspension.spring = 'rubber'; allowed: steel or air"),
    (lambda t: t["axles"][0].update(unit="cab"), "axles[0].unit = 'cab' is not a unit"),
    (lambda t: t["axles"][0].update(colour="red"), "axles[0].colour is not a field"),
    (lambda t: t["axles"][0].pop("x"), "axles[0].x is missing"),
    (lambda t: t.pop("seat"), "seat is missing"),
    (lambda t: t["units"][0]["payload"].update(length=99.0),
     "units[0].payload.length = 99.0 is outside its range; allowed [0, 50] m"),
    (lambda t: t["axles"][1].update(air_suspension={"spring": "air", "air_area": 0.0}),
     "axles[1].air_suspension.air_area = 0.0 is outside its range; allowed [0.001, 1] m2"),
])
def test_a_bad_description_is_one_line_naming_the_field_and_its_range(edit, needle):
    table = _two_axle_table()
    edit(table)
    with pytest.raises(VehicleError) as err:
        vehicle_from_table(table, "mine")
    assert needle in str(err.value)


def test_a_unit_that_no_axle_carries_is_refused():
    table = _two_axle_table(
        units=[*_two_axle_table()["units"],
               {"name": "trailer", "mass": 4000.0, "inertia": 6e4, "x_cg": 5.0}],
        hitches=[{"name": "h", "front": "body", "x_front": 5.5, "rear": "trailer",
                  "x_rear": 0.0}])
    v = vehicle_from_table(table, "mine")  # the kingpin alone holds it: it can pitch freely
    with pytest.raises(StaticsError, match="not carried"):
        static_equilibrium(v, 1.0)


def test_a_load_ahead_of_the_front_axle_that_lifts_the_rear_is_refused():
    table = _two_axle_table()
    table["units"][0]["payload"]["x"] = -12.0
    table["units"][0]["payload"]["length"] = 1.0
    with pytest.raises(StaticsError, match="axle 'drive' would have its tyres off the road"):
        static_equilibrium(vehicle_from_table(table, "mine"), 1.0)


def test_the_catalogue_files_are_vehicles_with_sources_for_their_values():
    for name in catalogue.NAMES[1:]:
        v = catalogue.vehicle(name)
        assert v.variants == ("steel", "air")
        for key in ("axles.tyre_stiffness", "axles.suspension.k", "axles.suspension.damping",
                    "axles.air_suspension"):
            assert key in v.sources, (name, key)
        assert sum(a.drive for a in v.axles) >= 1


def test_the_vehicle_command_prints_and_writes_json(tmp_path):
    out = subprocess.run([sys.executable, "-m", "halftruck", "vehicle", "artic5", "--json"],
                         capture_output=True, text=True, check=True).stdout
    import json
    data = json.loads(out)
    assert data["name"] == "artic5"
    case = next(c for c in data["cases"] if c["variant"] == "steel" and c["load"] == 1.0)
    assert sum(a["wheel_load_n"] for a in case["axles"]) == pytest.approx(
        case["gross_mass_kg"] * G, rel=1e-12)
    assert len(case["hitch_loads_n"]) == 1
    text = subprocess.run([sys.executable, "-m", "halftruck", "vehicle", "rigid3"],
                          capture_output=True, text=True, check=True).stdout
    assert "drive 2" in text and "modes:" in text
    bad = tmp_path / "bad.toml"
    bad.write_text('title = "x"\n[[units]]\nname = "b"\nmass = -5.0\n')
    proc = subprocess.run([sys.executable, "-m", "halftruck", "vehicle", str(bad)],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "units[0].mass = -5.0" in proc.stderr


def test_the_summary_of_a_variant_it_lacks_is_refused():
    with pytest.raises(Exception, match="has no 'air' variant"):
        summary(resolve_vehicle("study"), variants=["air"])


@pytest.mark.parametrize("command", ["simulate", "speeds", "optimize", "pareto", "sensitivity",
                                     "road-friendly", "compare-suspensions", "semiactive"])
def test_a_command_that_runs_only_the_study_refuses_another_vehicle_in_one_line(command, capsys,
                                                                              tmp_path):
    from halftruck.cli import main

    required = {"optimize": ["--suspension", "linear", "--road", "sine", "--s", "0.15"],
                "pareto": ["--suspension", "linear", "--road", "sine", "--s", "0.15"]}
    assert main([command, *required.get(command, []), "--vehicle", "rigid2", "--out",
                 str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert f"--vehicle rigid2: {command} runs only the study's half truck so far" in err
    assert not (tmp_path / "o").exists()
