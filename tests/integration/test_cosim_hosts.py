"""The co-simulation component through real hosts: the three FMUs' model descriptions, the
shim's input and output derivatives and its guards, and HalfTruck.ssp in the Python master, the
C master and libcosim against HalfTruck.fmu alone on its internal road."""

import json
import math
import subprocess
import sys
from ctypes import c_double, c_int, c_uint

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from halftruck.cosim import hosts
from halftruck.cosim.master import CosimSettings
from halftruck.cosim.ssp import validate, write_ssp
from halftruck.cosim.system import truck_system

GROUND_HOOK = {"G_gnd_f": 5000.0, "G_gnd_r": 5000.0}


@pytest.fixture(scope="module")
def bump_ssp(component_fmus, tmp_path_factory):
    system = truck_system({"road": 2})
    path = tmp_path_factory.mktemp("ssp") / "HalfTruck.ssp"
    return system, write_ssp(system, component_fmus, path, 5.0)


def test_every_fmu_validates_and_every_real_variable_has_its_unit(component_fmus, has_shim):
    # Each FMU its own GUID: hosts key their FMU caches by it (libcosim took one for another).
    guids = {read_model_description(str(p)).guid for p in component_fmus.values()}
    assert len(guids) == len(component_fmus)
    for name, path in component_fmus.items():
        assert validate_fmu(str(path)) == [], name
        md = read_model_description(str(path))
        units = {u.name for u in md.unitDefinitions}
        for v in md.modelVariables:
            if v.type == "Real":
                assert v.unit in units, (name, v.name)
        if name == "HalfTruck":
            by = {v.name: v for v in md.modelVariables}
            assert by["V"].unit == "m/s" and by["V"].displayUnit == "km/h"
            assert by["k1"].unit == "N/m" and by["road_damage"].unit == "N4"
            assert by["y_rf_in"].causality == "input" and by["y_rf_in"].variability == "continuous"
            assert by["c_sf_in"].variability == "discrete"
            kmh = next(d for u in md.unitDefinitions if u.name == "m/s" for d in u.displayUnits)
            assert kmh.name == "km/h" and kmh.factor == 3.6
        cosim = md.coSimulation
        assert cosim.canInterpolateInputs == (has_shim and name == "HalfTruck")
        assert int(cosim.maxOutputDerivativeOrder or 0) == (1 if has_shim and name == "Road" else 0)


def _instance(path, tmp_path):
    md = read_model_description(str(path))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path), str(tmp_path)),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="t")
    fmu.instantiate(loggingOn=False)
    return fmu, {v.name: v.valueReference for v in md.modelVariables}


def _status(fmu, function, *args):
    return fmu._functions[function](fmu.component, *args)


def test_the_shim_hands_derivatives_on_and_refuses_what_it_cannot_honour(component_fmus, shim,
                                                                         tmp_path):
    fmu, vr = _instance(component_fmus["HalfTruck"], tmp_path / "truck")
    fmu.setupExperiment(startTime=0.0, stopTime=1.0)
    fmu.enterInitializationMode()
    fmu.setInteger([vr["road"]], [6])
    fmu.exitInitializationMode()

    def derivative(name, value, order=1):
        return _status(fmu, "fmi2SetRealInputDerivatives", (c_uint * 1)(vr[name]), 1,
                       (c_int * 1)(order), (c_double * 1)(value))

    assert derivative("y_rf_in", 0.5) == 0  # honoured: a ramp from 0 at 0.5 m/s
    assert derivative("y_rf_in", 0.5, order=2) == 3  # only order 1
    assert derivative("k1", 1.0) == 3  # a parameter
    assert derivative("c_sf_in", 1.0) == 3  # a discrete input
    assert derivative("y_rf_in", math.nan) == 3
    assert _status(fmu, "fmi2SetReal", (c_uint * 1)(vr["v_rf_in"]), 1,
                   (c_double * 1)(math.inf)) == 3
    assert _status(fmu, "fmi2GetRealOutputDerivatives", (c_uint * 1)(vr["y_s"]), 1,
                   (c_int * 1)(1), (c_double * 1)()) == 3
    fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.2)  # still usable
    assert fmu.getReal([vr["y_rf"]])[0] == pytest.approx(0.1, rel=1e-12)
    fmu.terminate()
    assert derivative("y_rf_in", 0.5) == 3
    fmu.freeInstance()

    road, rvr = _instance(component_fmus["Road"], tmp_path / "road")
    road.setupExperiment(startTime=0.0, stopTime=2.0)
    road.enterInitializationMode()
    road.setInteger([rvr["road"]], [1])
    road.exitInitializationMode()
    road.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.3)
    buf = (c_double * 2)()
    assert _status(road, "fmi2GetRealOutputDerivatives", (c_uint * 2)(rvr["y_rf"], rvr["v_rf"]),
                   2, (c_int * 2)(1, 1), buf) == 0
    y_r, w = 0.0198, 41.2  # the sine's defaults: derivatives of y_r sin(w t)
    assert buf[0] == pytest.approx(y_r * w * math.cos(w * 0.3), rel=1e-12)
    assert buf[1] == pytest.approx(-y_r * w * w * math.sin(w * 0.3), rel=1e-6)
    road.terminate()
    road.freeInstance()


def test_the_ssp_runs_alike_in_the_python_master_the_c_master_and_libcosim(bump_ssp,
                                                                           component_fmus,
                                                                           shim):
    pytest.importorskip("libcosimpy")
    system, ssp = bump_ssp
    assert validate(ssp) == []
    settings = CosimSettings(stop=5.0, step=1e-3)
    found = {host: hosts.run_ssp_in_host(host, ssp, settings).indices for host in hosts.HOSTS}
    reference = hosts.internal_reference(system, component_fmus["HalfTruck"], 5.0)
    for host, indices in found.items():
        # One algorithm (Jacobi, held inputs), one FMU: the three hosts agree to rounding.
        for name in hosts.COMPARED:
            assert indices[name] == pytest.approx(found["python"][name], rel=1e-12), (host, name)
        # The documented coupling error (docs/fmu.md): held road inputs at 1 ms on the bump.
        for name, err in hosts.coupling_error(indices, reference).items():
            assert abs(err) < 1e-4, (host, name, err)


@pytest.mark.parametrize("derivatives", [False, True])
def test_an_iso_road_through_road_fmu_matches_the_internal_road(component_fmus, shim,
                                                                derivatives):
    system = truck_system({"road": 4, "V": 50 / 3.6, "road_seed": 3})
    settings = CosimSettings(stop=10.0, step=1e-3, method="gauss-seidel",
                             derivatives=derivatives)
    reference = hosts.internal_reference(system, component_fmus["HalfTruck"], 10.0)
    c = hosts.run_in_host("c", system, component_fmus, settings)
    py = hosts.run_in_host("python", system, component_fmus, settings, record=("y_s",))
    for name in hosts.COMPARED:
        assert c.indices[name] == pytest.approx(py.indices[name], rel=1e-12), name
    for name, err in hosts.coupling_error(py.indices, reference).items():
        assert abs(err) < 1e-3, (name, err)


@pytest.mark.parametrize("lag", [0.0, 0.015])
def test_the_ground_hook_system_converges_to_the_law_inside_the_truck(component_fmus, shim,
                                                                      lag):
    system = truck_system({"road": 2}, controller={**GROUND_HOOK, "damper_lag": lag})
    reference = hosts.internal_reference(system, component_fmus["HalfTruck"], 5.0)
    errors = []
    for step in (4e-3, 2e-3, 1e-3):
        settings = CosimSettings(stop=5.0, step=step, method="gauss-seidel")
        result = hosts.run_in_host("python", system, component_fmus, settings, record=("y_s",))
        errors.append(abs(hosts.coupling_error(result.indices, reference)["road_damage"]))
    if lag == 0.0:  # a memoryless law: the sample-and-hold error shrinks with the step
        assert errors[0] > errors[1] > errors[2] and errors[2] < 3e-3, errors
    else:
        # Controller.fmu's valve lags exactly, the truck's law by RK4: within 1e-2 at a 4-ms
        # step (a quarter of the lag) and 1e-3 at 1 ms.
        assert errors[0] < 1e-2 and errors[2] < 1e-3, errors


def test_cosim_command_writes_outputs_and_indices(bump_ssp, tmp_path, shim):
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "halftruck", "cosim", str(bump_ssp[1]),
                           "--out", str(out), "--step", "0.002"], capture_output=True,
                          text=True)
    assert proc.returncode == 0, proc.stderr
    data = json.loads((out / "indices.json").read_text())
    assert data["settings"]["step"] == 0.002 and data["settings"]["method"] == "jacobi"
    assert abs(data["coupling_error"]["road_damage"]) < 1e-3
    header = (out / "outputs.csv").read_text().splitlines()[0].split(",")
    assert header[:3] == ["time", "y_s", "theta"] and "road_damage" in header
    assert len((out / "outputs.csv").read_text().splitlines()) == 2502  # header, 0..5 s by 2 ms
    assert "largest coupling error" in proc.stdout


def test_validation_runs_the_ssp_case_and_the_ground_hook_case(fmu_path, tmp_path, cache_dir,
                                                               monkeypatch, shim):
    from halftruck.cli import main

    monkeypatch.setenv("HALFTRUCK_CACHE_DIR", str(cache_dir))
    out = tmp_path / "val"
    assert main(["validate", "--fmu", str(fmu_path), "--out", str(out), "--case",
                 "cosim_ssp_bump", "--case", "preloaded_ground_hook_bump"]) == 0
    metrics = {c["name"]: c for c in json.loads((out / "metrics.json").read_text())["cases"]}
    for name in ("cosim_ssp_bump", "preloaded_ground_hook_bump"):
        case = metrics[name]
        assert case["passed"], case["failures"]
        # The co-simulation against the reference on the road it passed, the coefficient law
        # against the force law: both far inside the tolerances.
        assert case["max_abs_error"] < 1e-5 * case["peak"], name
        assert abs(case["index_rel_diff"]["road_damage"]) < 2e-4, name
    assert "cosim_ssp_bump" in (out / "report.md").read_text()


def test_semiactive_compares_on_common_roads_and_reports_its_numbers(fmu_path, tmp_path,
                                                                     cache_dir, monkeypatch):
    from halftruck.cli import main
    from halftruck.reports.semiactive import _change

    monkeypatch.setenv("HALFTRUCK_CACHE_DIR", str(cache_dir))
    out = tmp_path / "sa"
    assert main(["semiactive", "--fmu", str(fmu_path), "--out", str(out), "--population", "4",
                 "--generations", "1", "--realizations", "4", "--speeds", "80",
                 "--map-roads", "C", "--map-speeds", "80", "--map-realizations", "4",
                 "--lags", "0,15", "--reoptimize", "1", "--workers", "2"]) == 0
    data = json.loads((out / "semiactive.json").read_text())
    row = data["speeds"][0]
    passive, semi = row["figures"]["passive"], row["figures"]["semiactive"]
    assert passive["dlc_f"]["realizations"] == 4 == semi["dlc_f"]["realizations"]
    for name in ("dlc_f", "dlc_r", "road_stress_f", "ride_rms_w", "travel_rms_r", "road_damage",
                 "damper_force_rms_f"):
        c = row["change"]["semiactive"][name]
        assert c["ci95"][0] <= c["change"] <= c["ci95"][1], name
        # The paired change is the change of the pooled figures (their ratio).
        assert c["change"] == pytest.approx(semi[name]["mean"] / passive[name]["mean"] - 1,
                                            rel=1e-9, abs=1e-12), name
    limits = data["semiactive"]["limits"]
    assert limits == [5000.0, 60000.0]
    assert row["exact_passive"]["dlc_f"]["exact"] > 0
    # The passive truck's simulated damper force is its damper's c v_rel: near the active
    # limit's exact passive figure (the same design through the state space).
    exact_force = data["active"]["passive"]["force"]
    for j, axle in enumerate("fr"):
        est = passive[f"damper_force_rms_{axle}"]
        assert abs(est["mean"] / exact_force[j] - 1) < 0.1
    # Three seeds, free and at the passive travel; the lags; both loads of the map.
    assert [r["seed"] for r in data["seeds"]] == [1, 2, 3] == [r["seed"]
                                                                for r in data["fair"]["runs"]]
    assert data["fair"]["travel_rms_limit"] == pytest.approx(
        [data["passive"]["exact"]["travel_rms_f"], data["passive"]["exact"]["travel_rms_r"]])
    assert set(data["lags"]["row"]["change"]) == {"lag_0", "lag_15"}
    assert {(c["load"], c["road"]) for c in data["map"]} == {("laden", "iso:C"),
                                                              ("unladen", "iso:C")}
    assert [f["truck"] for f in data["failsafe"]] == ["stuck at c_min", "stuck at c_max",
                                                     "working semi-active", "passive"]
    # A damper stuck soft has less damping than one stuck hard (Annex II's D).
    assert data["failsafe"][0]["damping_mean"] < data["failsafe"][1]["damping_mean"]
    # The active limit lies below the passive optimum at the passive travel and force.
    point = data["active"]["points"]["passive"]
    assert point["reached"]
    assert all(a < b for a, b in zip(point["figures"]["dlc"], data["active"]["passive"]["dlc"]))
    report = (out / "report.md").read_text()
    assert _change(row["change"]["semiactive"]["dlc_f"]) in report  # the record's numbers
    assert "Valasek" in report and data["published"]["80 km/h dlc_f"] in report
    assert "Hrovat" in report and "Annex II" in report and (out / "active_limit.png").exists()
    # What the road sees comes first.
    assert report.index("road-stress factor") < report.index("DLC by")
