"""The standards-grade evaluations through the built FMU: ISO and measured roads, the Annex II
road-friendliness test, speed studies and their command lines."""

import json
import math

import numpy as np
import pytest

from halftruck.cli import main
from halftruck.fmu.runner import FmuRunError
from halftruck.standards.road_friendly import road_friendly_test
from halftruck_phys import HalfTruckModel
from halftruck_phys.parameters import TABLE3_LINEAR

#: A linear design whose rear end is one mode: dynamic index I_s = m_s a1 a2 (front and rear
#: body ends uncoupled) and real HGV tyres (1 MN/m), so the drop test excites one rear mode.
DECOUPLED = {**TABLE3_LINEAR, "I_s": 9000 * 2.34 * 2.885, "k1": 200e3, "k3": 200e3,
             "k_tf": 1e6, "k_tr": 1e6, "c_sf": 15e3, "c_sr": 15e3}


def test_fmu_iso_and_profile_roads_match_the_pure_model(runner, tmp_path):
    profile = tmp_path / "p.csv"
    x = np.arange(0, 400.0, 0.05)
    profile.write_text("d,z\n" + "".join(f"{a:.2f},{0.01 * math.sin(a / 3):.9f}\n" for a in x))
    for params in ({"road": 4, "iso_class": 4, "V": 25.0, "road_seed": 9},
                   {"road": 5, "road_file": str(profile), "V": 20.0}):
        fmu = runner.run(params, 10.0)
        m = HalfTruckModel()
        m.update(params)
        m.initialize(0.0, 10.0)
        m.advance(10.0)
        direct = m.outputs()
        for name, value in fmu.indices.items():
            assert value == pytest.approx(direct[name], rel=1e-12, abs=1e-300), name
        assert fmu.indices["dlc_r"] > 0 and fmu.indices["ride_rms_w"] > 0


def test_a_bad_profile_is_fmi2error_with_the_reason(runner, tmp_path, shim):
    bad = tmp_path / "bad.csv"
    bad.write_text("0,0\n2,0.1\n1,0.2\n")
    with pytest.raises(FmuRunError, match="status 3 .*distance 1 m does not increase"):
        runner.run({"road": 5, "road_file": str(bad)}, 1.0)
    with pytest.raises(FmuRunError, match="status 3 .*file not found"):
        runner.run({"road": 5, "road_file": str(tmp_path / "none.csv")}, 1.0)
    assert runner.run({"road": 1}, 0.5).indices["road_damage"] > 0  # the instance lives on


def test_annex2_test_agrees_with_the_modal_analysis_where_one_mode_dominates(runner_executor):
    result = road_friendly_test(runner_executor, DECOUPLED)
    modal = result.modal["dampers_fitted"]
    assert modal["dominance"] > 0.95
    for test in (t for t in result.tests if t.dampers == "fitted"):
        assert test.frequency_hz == pytest.approx(modal["frequency_hz"], rel=0.05), test.method
        assert test.damping_ratio == pytest.approx(modal["damping_ratio"], rel=0.05), test.method
    removed = result.modal["dampers_removed"]
    for test in (t for t in result.tests if t.dampers == "removed"):
        assert test.frequency_hz == pytest.approx(removed["frequency_hz"], rel=0.05)
    # The verdict follows the Annex's limits from the measured figures.
    assert result.checks["frequency"]["passed"] == (result.frequency_hz <= 2.0)
    assert result.checks["damping"]["passed"] == (result.damping_mean > 0.20)
    assert result.passed == all(c["passed"] for c in result.checks.values())


def test_linearised_constraints_agree_with_the_simulated_verdict(runner_executor):
    from halftruck.standards.road_friendly import annex_damping, linear_checks

    result = road_friendly_test(runner_executor, DECOUPLED)
    g = linear_checks(DECOUPLED)
    d_linear = annex_damping(result.modal["dampers_fitted"]["damping_ratio"])
    assert result.damping_mean == pytest.approx(d_linear, rel=0.05)
    assert (g["rf_damping"] <= 0) == result.checks["damping"]["passed"]
    assert (g["rf_frequency"] <= 0) == result.checks["frequency"]["passed"]


#: The issue's exact linear optimum on real tyres: its dampers leave no second compression peak.
LINEAR_OPTIMUM = {"k1": 324886.3, "k2": 0.0, "k3": 263512.7, "k4": 0.0, "c_sf": 60000.0,
                  "c_sr": 46438.5, "k_tf": 1.75e6, "k_tr": 3.5e6}


def test_a_truck_that_does_not_oscillate_is_not_measured_not_a_pass(fmu_path, tmp_path,
                                                                    cache_dir, monkeypatch):
    """It printed `PASS: frequency 0.000 Hz (<= 2), mean damping inf %`, its JSON a null D.
    Through the FMU and the command: every fitted test sees one compression peak, so neither
    the frequency nor D is measured; the undamped truck rings at 2.09 Hz (the linear modes'
    2.0916 Hz), reported."""
    monkeypatch.setenv("HALFTRUCK_CACHE_DIR", str(cache_dir))
    out = tmp_path / "rf"
    pairs = [a for k, v in LINEAR_OPTIMUM.items() for a in ("--set", f"{k}={v}")]
    assert main(["road-friendly", "--fmu", str(fmu_path), "--workers", "1", *pairs,
                 "--out", str(out)]) == 0
    rf = json.loads((out / "road_friendly.json").read_text())
    assert rf["outcome"] == "NOT MEASURED" and rf["passed"] is False
    assert rf["frequency_hz"] is None and rf["damping_mean"] is None
    fitted = [t for t in rf["tests"] if t["dampers"] == "fitted"]
    assert [t["peaks"] for t in fitted] == [1, 1, 1]
    assert all(t["frequency_hz"] is None and "saw 1 compression peak" in t["reason"]
               for t in fitted)
    for check in rf["checks"].values():
        assert check["passed"] is not True or None not in (
            check.get("value", check.get("value_hz")), check.get("limit", check.get("limit_hz")))
    assert rf["frequency_removed_hz"] == pytest.approx(2.0916, rel=0.01)
    assert rf["annex_load"] is True


def test_road_friendly_and_speeds_commands(fmu_path, tmp_path, cache_dir, monkeypatch):
    monkeypatch.setenv("HALFTRUCK_CACHE_DIR", str(cache_dir))
    out = tmp_path / "rf"
    # V is the test's own (it creeps at 5 km/h): naming it is refused, so it is left out.
    pairs = [a for k, v in DECOUPLED.items() if k != "V" for a in ("--set", f"{k}={v}")]
    assert main(["road-friendly", "--fmu", str(fmu_path), "--workers", "1", *pairs,
                 "--out", str(out)]) == 0
    rf = json.loads((out / "road_friendly.json").read_text())
    assert rf["standard"].startswith("Council Directive 96/53/EC")
    assert len(rf["tests"]) == 6 and isinstance(rf["passed"], bool)
    assert (out / "road_friendly.png").stat().st_size > 10_000
    sp = tmp_path / "sp"
    assert main(["speeds", "--fmu", str(fmu_path), "--workers", "1", "--road", "iso:B,iso:D",
                 "--speed", "40:80:20", "--length", "200", "--realizations", "16",
                 "--out", str(sp)]) == 0
    study = json.loads((sp / "speeds.json").read_text())
    assert study["mode"] == "preloaded" and study["realizations"] == 16
    assert [p["road"] for p in study["points"]] == ["iso:B"] * 3 + ["iso:D"] * 3
    b, d = study["points"][1], study["points"][4]
    for row in (b, d):
        x = row["dlc_r"]
        assert x["realizations"] == 16 and x["ci95"][0] < x["mean"] < x["ci95"][1]
    # Class D has 4^2 = 16 times class B's PSD on the same seeds: exactly 4x the elevation, the
    # response of a mildly nonlinear vehicle close to 4x too.
    assert 3.0 < d["dlc_r"]["mean"] / b["dlc_r"]["mean"] < 4.5
    assert "rear wheel loads the road most" in (sp / "report.md").read_text()
    assert (sp / "speeds.png").stat().st_size > 10_000


def test_simulate_on_an_iso_road_at_a_speed(fmu_path, tmp_path, cache_dir, monkeypatch):
    monkeypatch.setenv("HALFTRUCK_CACHE_DIR", str(cache_dir))
    out = tmp_path / "sim"
    assert main(["simulate", "--fmu", str(fmu_path), "--road", "iso:C:4", "--speed", "72",
                 "--duration", "2", "--interval", "0.01", "--out", str(out)]) == 0
    data = json.loads((out / "indices.json").read_text())
    assert data["params"]["road"] == 4 and data["params"]["iso_class"] == 3
    assert data["params"]["road_seed"] == 4 and data["params"]["V"] == pytest.approx(20.0)
    assert data["iso_2631_1"].startswith("ISO 2631-1:")


def test_optimize_with_road_friendly_constraints(fmu_path, tmp_path, cache_dir, monkeypatch):
    monkeypatch.setenv("HALFTRUCK_CACHE_DIR", str(cache_dir))
    out = tmp_path / "opt"
    assert main(["optimize", "--fmu", str(fmu_path), "--workers", "1", "--suspension", "linear",
                 "--road", "iso:C", "--s", "0.2", "--road-friendly", "--population", "8",
                 "--generations", "2", "--no-refine", "--out", str(out)]) == 0
    result = json.loads((out / "result.json").read_text())
    assert set(result["constraints"]) >= {"rf_frequency", "rf_damping", "rf_removed"}
    assert result["problem"]["road_friendly"] is True and result["road"] == "iso:C"
    assert result["road_friendly"]["standard"].startswith("Council Directive 96/53/EC")
