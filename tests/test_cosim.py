"""The co-simulation component's physics, without FMI: external road and damper inputs, input
derivatives, the controlled dampers, the road and controller components, units, the system's
wiring and its SSP file."""

import math
import re
import zipfile

import numpy as np
import pytest

from halftruck_phys.components import ControllerModel, RoadModel
from halftruck_phys.control import hybrid_coefficient
from halftruck_phys.interfaces import BASE_UNITS, interfaces
from halftruck_phys.model import INPUTS, HalfTruckModel, ModelError
from halftruck_phys.parameters import TABLE4_NONLINEAR
from halftruck_phys.roads import road_param_vector, road_table

from halftruck.model.realizations import OPTIMIZE_REALIZATIONS

ROAD_INPUTS = ("y_rf_in", "v_rf_in", "y_rr_in", "v_rr_in")


def _truck(extra=None, road=2, stop=3.0):
    m = HalfTruckModel()
    m.update({**TABLE4_NONLINEAR, "road": road, **(extra or {})})
    m.initialize(0.0, stop)
    return m


def _drive(road: int, h: float, derivatives: bool, stop: float = 3.0, extra=None):
    """The truck on an external road fed from the internal road ``road`` at every h."""
    source = _truck(extra, road=road, stop=stop)
    m = _truck({**(extra or {}), "road": 6}, road=road, stop=stop)
    for k in range(round(stop / h)):
        t = k * h
        row = road_table(road, source._rp, source._samples, [t])
        for name, value in zip(ROAD_INPUTS, row):
            m.set_input(name, float(value))
        if derivatives:
            eps = 1e-7
            later = road_table(road, source._rp, source._samples, [t + eps])
            m.set_input_derivative("y_rf_in", float(row[1]))
            m.set_input_derivative("y_rr_in", float(row[3]))
            m.set_input_derivative("v_rf_in", float((later[1] - row[1]) / eps))
            m.set_input_derivative("v_rr_in", float((later[3] - row[3]) / eps))
        m.advance((k + 1) * h)
    return m


def test_a_raised_external_road_lifts_the_whole_truck_by_as_much():
    # Paper mode, linear springs: a road raised by u is an equilibrium shifted by u everywhere.
    m = _truck({"road": 6, "k2": 0.0, "k4": 0.0, "c_sf": 8000.0, "c_sr": 8000.0}, stop=60.0)
    for name in ("y_rf_in", "y_rr_in"):
        m.set_input(name, 0.02)
    m.advance(60.0)
    o = m.outputs()
    for name in ("y_s", "y_uf", "y_ur"):
        assert o[name] == pytest.approx(0.02, abs=1e-7), name
    assert abs(o["theta"]) < 1e-8 and abs(o["F_tf"]) < 1e-3
    assert o["y_rf"] == 0.02 and o["y_rr"] == 0.02


def test_input_derivatives_make_a_ramp_exact_whatever_the_communication_step():
    # y = a t, v = a: with its derivative, one 1-s step sees the same road as 1000 steps of
    # 1 ms; held, the long step sees a flat road at 0.
    a = 0.01

    def run(h, derivative):
        m = _truck({"road": 6}, stop=1.0)
        for k in range(round(1.0 / h)):
            t = k * h
            m.set_input("y_rf_in", a * t)
            m.set_input("v_rf_in", a)
            if derivative:
                m.set_input_derivative("y_rf_in", a)
            m.advance((k + 1) * h)
        return m.outputs()

    fine, coarse, held = run(1e-3, True), run(1.0, True), run(1.0, False)
    for name in ("y_s", "y_uf", "F_tf", "road_damage"):
        assert coarse[name] == pytest.approx(fine[name], rel=1e-9, abs=1e-12), name
    assert coarse["y_rf"] == pytest.approx(a * 1.0, rel=1e-12)
    assert held["y_rf"] == 0.0 and abs(held["y_uf"] - fine["y_uf"]) > 1e-4


@pytest.mark.parametrize("derivatives,order", [(False, 1), (True, 2)])
def test_the_coupling_error_falls_with_the_step_at_the_order_of_the_input_scheme(derivatives,
                                                                                  order):
    # The state at the end: zero-order hold is first order in the communication step, linear
    # extrapolation second order.
    exact = _truck(stop=1.5)
    exact.advance(1.5)

    def error(h):
        m = _drive(2, h, derivatives, stop=1.5)
        return abs(m.outputs()["y_uf"] - exact.outputs()["y_uf"])

    ratio = error(10e-3) / error(5e-3)
    assert 2 ** order * 0.75 < ratio < 2 ** order * 1.3, ratio


def test_a_bad_input_is_refused_with_its_name():
    m = _truck({"road": 6})
    for value in (math.nan, math.inf, "x", True):
        with pytest.raises(ModelError, match="y_rf_in"):
            m.set_input("y_rf_in", value)
    with pytest.raises(ModelError, match="unknown input"):
        m.set_input("y_rf", 0.0)
    with pytest.raises(ModelError, match="takes no derivative"):
        m.set_input_derivative("c_sf_in", 1.0)
    with pytest.raises(ModelError, match="not a finite"):
        m.set_input_derivative("v_rf_in", math.nan)


def test_external_dampers_are_the_passive_ones_at_the_same_coefficient_and_clip():
    passive = _truck({"c_sf": 2500.0, "c_sr": 1800.0})
    passive.advance(3.0)
    ext = _truck({"damping": 1})
    ext.set_input("c_sf_in", 2500.0)
    ext.set_input("c_sr_in", 1800.0)
    ext.advance(3.0)
    assert ext.outputs()["road_damage"] == passive.outputs()["road_damage"]
    assert ext.outputs()["c_f"] == 2500.0
    saturated = _truck({"c_sf": 20000.0, "c_sr": 300.0})
    saturated.advance(3.0)
    clipped = _truck({"damping": 1})
    clipped.set_input("c_sf_in", 1e9)
    clipped.set_input("c_sr_in", 0.0)
    clipped.advance(3.0)
    assert clipped.outputs()["road_damage"] == saturated.outputs()["road_damage"]


def test_the_hybrid_law_against_its_definition():
    # c v_rel is the sum of the ideal sky-hook and ground-hook forces where a damper can give
    # it; otherwise c_min (it would have to feed energy in) or c_max (saturated).
    for g_sky, g_gnd, v_s, v_u in [(3000.0, 0.0, 0.2, -0.1), (0.0, 4000.0, 0.1, -0.3),
                                   (2000.0, 2000.0, -0.2, 0.1), (1e4, 0.0, 0.5, 0.49)]:
        c = hybrid_coefficient(g_sky, g_gnd, v_s, v_u, 100.0, 8000.0)
        ideal = g_sky * v_s - g_gnd * v_u
        v_rel = v_s - v_u
        if ideal * v_rel <= 0:
            assert c == 100.0
        else:
            assert c == pytest.approx(min(max(ideal / v_rel, 100.0), 8000.0))
    assert hybrid_coefficient(1e3, 1e3, 0.1, 0.1, 100.0, 8000.0) == 100.0  # v_rel = 0
    assert hybrid_coefficient(0.0, 0.0, 0.3, -0.3, 100.0, 8000.0) == 100.0


@pytest.mark.parametrize("lag", [0.0, 0.015])
def test_the_controlled_truck_is_the_sampled_controller_as_the_sample_shrinks(lag):
    gains = {"G_gnd_f": 5000.0, "G_gnd_r": 5000.0, "G_sky_f": 2000.0, "G_sky_r": 2000.0,
             "c_min": 300.0, "c_max": 10000.0, "damper_lag": lag}
    inside = _truck({**gains, "damping": 2})
    inside.advance(3.0)
    assert inside.outputs()["c_f"] >= 300.0

    def sampled(h):
        m = _truck({**gains, "damping": 1})
        c = ControllerModel()
        c.update(gains)
        c.initialize(0.0, 3.0)
        for k in range(round(3.0 / h)):
            o = m.outputs()
            for name in ("v_sf", "v_sr", "v_uf", "v_ur"):
                c.set_input(name, o[name])
            c_sf, c_sr = c.output_values(("c_sf", "c_sr"))
            m.set_input("c_sf_in", c_sf)
            m.set_input("c_sr_in", c_sr)
            m.advance((k + 1) * h)
            c.advance((k + 1) * h)  # the valve follows the held command through its lag
        return m.outputs()["road_damage"]

    target = inside.outputs()["road_damage"]
    errors = [abs(sampled(h) / target - 1) for h in (4e-3, 2e-3, 1e-3)]
    if lag == 0.0:  # a memoryless law: the sample-and-hold error shrinks with the sample
        assert errors[0] > errors[1] > errors[2] and errors[2] < 2e-3, errors
    else:
        # The valve's lag smooths the held command: already at a 4-ms sample the sampled
        # controller (its lag exact) is the law inside the truck (its lag by RK4) to 3e-4.
        assert max(errors) < 1e-3, errors


def test_a_snapshot_holds_the_inputs_and_their_derivatives():
    m = _truck({"road": 6})
    m.set_input("y_rf_in", 0.01)
    m.set_input_derivative("y_rf_in", 0.05)
    m.advance(0.5)
    snap = m.get_snapshot()
    m.advance(1.0)
    first = m.outputs()["y_uf"]
    other = HalfTruckModel()
    other.set_snapshot(snap)
    other.advance(1.0)
    assert other.outputs()["y_uf"] == first


def test_the_road_component_is_the_trucks_road_with_the_rear_a_wheelbase_later():
    for road, extra in ((1, {}), (2, {"bump_start": 1.0}), (4, {"road_seed": 5})):
        r = RoadModel()
        r.update({"road": road, "V": 20.0, **extra})
        r.initialize(0.0, 5.0)
        truck = _truck({"V": 20.0, **extra}, road=road, stop=5.0)
        td = (r.params["a1"] + r.params["a2"]) / 20.0
        for t in (0.3, 1.7, 2.9):
            r.advance(t)
            got = r.output_values(("y_rf", "v_rf", "y_rr", "v_rr"))
            table = road_table(road, road_param_vector(truck.params), truck._samples, [t])
            assert got == pytest.approx(list(table), rel=1e-12, abs=1e-15)
            later = RoadModel()
            later.update({"road": road, "V": 20.0, **extra})
            later.initialize(0.0, 5.0)
            later.advance(t - td)
            assert got[2] == pytest.approx(later.output("y_rf"), abs=1e-12)
    with pytest.raises(ModelError, match="external"):
        r = RoadModel()
        r.set("road", 6)
        r.initialize(0.0, 1.0)


def test_the_road_components_derivatives_are_its_velocity_and_acceleration():
    r = RoadModel()
    r.update({"road": 1, "y_r": 0.02, "omega": 30.0})
    r.initialize(0.0, 5.0)
    r.advance(0.4)
    assert r.output_derivative("y_rf") == r.output("v_rf")
    assert r.output_derivative("v_rf") == pytest.approx(-0.02 * 900.0 * math.sin(12.0), rel=1e-6)


def test_every_real_variable_has_a_unit_whose_base_units_follow_from_its_symbol():
    base = {"kg": {"kg": 1}, "m": {"m": 1}, "s": {"s": 1}, "rad": {"rad": 1},
            "N": {"kg": 1, "m": 1, "s": -2}, "Pa": {"kg": 1, "m": -1, "s": -2}, "Hz": {"s": -1}, "1": {}}

    def exponents(symbol):
        total = {}
        for sign, part in zip([1] + [(-1 if c == "/" else 1) for c in re.findall("[./]", symbol)],
                              re.split("[./]", symbol)):
            name, power = re.fullmatch(r"([A-Za-z]+|1)(\d*)", part).groups()
            for unit, e in base[name].items():
                total[unit] = total.get(unit, 0) + sign * e * int(power or 1)
        return {k: v for k, v in total.items() if v}

    for iface in interfaces().values():
        for v in iface.variables:
            if v.kind != "real":
                continue
            assert v.unit in BASE_UNITS, (iface.name, v.name)
            if BASE_UNITS[v.unit] is not None:
                assert BASE_UNITS[v.unit] == exponents(v.unit), v.unit
    assert BASE_UNITS["m/s1.75"] is None  # no integer exponents


def test_the_system_wires_every_input_to_one_output_of_the_same_unit(tmp_path):
    from halftruck.cosim.system import CONTROLLER, ROAD, TRUCK, internal_equivalent, truck_system

    s = truck_system({"road": 2}, controller={"G_gnd_f": 1000.0})
    units = {(i.name, v.name): (v.causality, v.unit) for i in interfaces().values()
             for v in i.variables}
    inputs = {(n, v.name) for n in s.elements for v in interfaces()[n].variables
              if v.causality == "input"}
    ends = [(c.end_element, c.end_connector) for c in s.connections]
    assert sorted(ends) == sorted(inputs)  # each input exactly once
    for c in s.connections:
        start, end = units[(c.start_element, c.start_connector)], units[(c.end_element,
                                                                         c.end_connector)]
        assert start[0] == "output" and end[0] == "input" and start[1] == end[1], c
    assert s.parameters[TRUCK]["road"] == 6 and s.parameters[TRUCK]["damping"] == 1
    assert s.parameters[ROAD]["road"] == 2 and s.parameters[CONTROLLER]["G_gnd_f"] == 1000.0
    from halftruck.cosim.system import stepping_order

    assert stepping_order(s, "gauss-seidel") == [TRUCK, CONTROLLER, ROAD]
    assert stepping_order(s, "jacobi") == s.elements
    alone = internal_equivalent(s)
    assert alone["road"] == 2 and alone["damping"] == 2 and alone["G_gnd_f"] == 1000.0


def test_the_ssp_file_passes_the_ssp_schema(tmp_path):
    from halftruck.cosim.ssp import validate, write_ssp
    from halftruck.cosim.system import truck_system

    s = truck_system({"road": 2, "V": 15.0}, controller={"G_sky_f": 500.0})
    fmus = {}
    for name in s.elements:  # stand-ins: the schema check does not open them
        fmus[name] = tmp_path / f"{name}.fmu"
        fmus[name].write_bytes(b"PK")
    ssp = write_ssp(s, fmus, tmp_path / "HalfTruck.ssp", stop_time=4.0)
    assert validate(ssp) == []
    with zipfile.ZipFile(ssp) as z:
        ssd = z.read("SystemStructure.ssd").decode()
        assert 'kind="input"' in ssd and '<ssc:Real unit="m/s" />' in ssd
        assert '<ssc:Unit name="N.s/m">' in ssd
        broken = ssd.replace('kind="input"', 'kind="sideways"', 1)
    bad = tmp_path / "bad.ssp"
    with zipfile.ZipFile(bad, "w") as z:
        z.writestr("SystemStructure.ssd", broken)
    assert validate(bad) and "sideways" in " ".join(validate(bad))
    # Reading it back checks it against the FMUs themselves: see
    # tests/integration/test_hardening_round3_fmu.py (test_the_good_ssp_reads_back).


def test_inputs_have_start_values_the_model_starts_from():
    m = HalfTruckModel()
    assert m.inputs == {name: spec[2] for name, spec in INPUTS.items()}
    assert np.all(np.asarray(m._held) == 0.0)


def test_the_paired_change_of_a_pooled_figure_and_its_interval():
    from halftruck.studies.semiactive import paired_change, verdict

    # Semi-active exactly 0.8 of passive on every road: the change is -20 % with no spread.
    b = [0.05, 0.06, 0.055, 0.07]
    exact = paired_change([0.8 * v for v in b], b, "rms")
    assert exact["change"] == pytest.approx(-0.2) and exact["ci95"] == pytest.approx([-0.2, -0.2])
    assert verdict(exact) == "agrees"
    # r.m.s. pooling: the ratio of the pooled mean squares, mapped back by the square root.
    a = [0.04, 0.05, 0.05, 0.06]
    got = paired_change(a, b, "rms")["change"]
    assert got == pytest.approx(math.sqrt(sum(x * x for x in a) / sum(y * y for y in b)) - 1)
    assert verdict({"change": -0.05, "ci95": [-0.07, -0.03]}) == "a smaller reduction"
    assert verdict({"change": 0.0, "ci95": [-0.02, 0.02]}) == "no significant change"
    assert verdict({"change": 0.1, "ci95": [0.05, 0.15]}) == "an increase, not a reduction"


def test_the_semiactive_problem_keeps_the_springs_and_varies_only_the_gains():
    from halftruck.optim.semiactive_problem import GAINS, SemiActiveProblem

    springs = {"k1": 3e5, "k2": 0.0, "k3": 2.6e5, "k4": 0.0, "c_sf": 6e4, "c_sr": 4.6e4}
    problem = SemiActiveProblem(springs, (5e3, 6e4), "iso:C", 0.15,
                                base_params={"gravity": True, "V": 80 / 3.6})
    assert problem.names == GAINS
    p = problem.to_params([1e3, 2e3, 3e3, 4e3])
    assert p["damping"] == 2 and p["c_min"] == 5e3 and p["c_max"] == 6e4
    assert p["k1"] == 3e5 and p["G_gnd_r"] == 4e3
    d_f, d_r = problem.static_deflections([0, 0, 0, 0])
    assert d_f == pytest.approx(problem.loads[0] / 3e5)
    again = SemiActiveProblem.from_description(problem.describe())
    assert again.describe() == problem.describe()
    assert problem.record_plan is not None and problem.record_plan.lead_in_m > 0
    # The controlled truck is not its own linear twin: it takes the realisations of any
    # nonlinear design (its record is planned on passive, linear trucks), not just one.
    assert problem.realizations == OPTIMIZE_REALIZATIONS > 1
    # At equal travel: the r.m.s. travel limits are constraints, met when g <= 0.
    fair = SemiActiveProblem(springs, (5e3, 6e4), "iso:C", 0.15, travel_rms=(6e-3, 7e-3),
                             base_params={"gravity": True, "V": 80 / 3.6, "damper_lag": 0.02})
    assert fair.constraint_names[-2:] == ("travel_rms_front", "travel_rms_rear")
    assert fair.run_constraints({"travel_rms_f": 6.6e-3, "travel_rms_r": 7e-3}) == \
        pytest.approx({"travel_rms_front": 0.1, "travel_rms_rear": 0.0})
    back = SemiActiveProblem.from_description(fair.describe())
    assert back.travel_rms == (6e-3, 7e-3) and back.base_params["damper_lag"] == 0.02


def test_a_corner_falls_short_where_its_dlc_gain_is_lost_or_under_its_share():
    from halftruck.studies.semiactive import KEPT_SHARE, _dlc_gain_short

    design = {"dlc_f": {"change": -0.15}, "dlc_r": {"change": -0.14}}

    def corner(front, rear):
        return {"dlc_f": {"change": front[0], "ci95": list(front[1])},
                "dlc_r": {"change": rear[0], "ci95": list(rear[1])}}

    assert not _dlc_gain_short(corner((-0.14, (-0.15, -0.13)), (-0.13, (-0.14, -0.12))), design)
    # The interval meets no change on one axle.
    assert _dlc_gain_short(corner((-0.14, (-0.15, -0.13)), (-0.01, (-0.03, 0.01))), design)
    # Under KEPT_SHARE of the design point's reduction on the front axle.
    front = -0.15 * KEPT_SHARE + 0.005
    assert _dlc_gain_short(corner((front, (front - 0.01, front + 0.01)),
                                  (-0.13, (-0.14, -0.12))), design)


def test_the_road_component_reads_a_measured_profile_as_the_truck_does():
    from halftruck.model.profiles import example_profile_path

    params = {"road": 5, "road_file": str(example_profile_path()), "V": 20.0}
    r = RoadModel()
    r.update(params)
    r.initialize(0.0, 10.0)
    truck = _truck(params, road=5, stop=10.0)
    for t in (1.0, 4.5, 9.9):
        r.advance(t)
        table = road_table(5, road_param_vector(truck.params), truck._samples, [t])
        assert r.output_values(("y_rf", "v_rf", "y_rr", "v_rr")) == pytest.approx(
            list(table), rel=1e-12, abs=1e-15)
    long = RoadModel()
    long.update(params)
    with pytest.raises(ModelError, match="covers"):
        long.initialize(0.0, 1e4)  # the file is shorter than the run


def test_a_build_whose_pythonfmu_has_no_binaries_is_refused(monkeypatch, tmp_path):
    # pythonfmu copies its binaries from its own folder: the copy an FMU ships has none, and
    # a build through it must fail with the reason, not write an FMU no host can load.
    import sys

    from pythonfmu import FmuBuilder

    from halftruck.fmu import build

    def without_binaries(script, dest, project_files):
        with zipfile.ZipFile(dest, "w") as z:
            z.writestr("modelDescription.xml", "<fmiModelDescription/>")
        return dest

    monkeypatch.setattr(FmuBuilder, "build_FMU", staticmethod(without_binaries))
    if not sys.platform.startswith("linux"):
        pytest.skip("the linux64 binary is checked on Linux")
    with pytest.raises(RuntimeError, match="without a linux64 binary"):
        build.build_components({"Controller": tmp_path / "C.fmu"}, quiet=True)
    assert not (tmp_path / "C.fmu").exists()
