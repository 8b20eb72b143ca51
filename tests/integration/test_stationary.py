"""Random-road figures that converge to the truth, through the FMU: the commands' defaults give
intervals that contain the exact stationary values, and the GA's optimum on an ISO road is the
stationary optimum."""

import json

import pytest

from halftruck.cli import main
from halftruck.model.spectral import spectral_figures
from halftruck_phys.parameters import TABLE3_LINEAR

pytestmark = pytest.mark.integration


def test_speeds_of_the_lightly_damped_truck_contain_the_exact_dlc(fmu_path, tmp_path,
                                                                   cache_dir, monkeypatch):
    # The command: 500 m from rest gave intervals 15-26 % below the exact DLC. Plain
    # means over the planned lead-in and record converge to the truth; with the linear twin
    # (the default) the design is its own twin: its figures are the exact ones, for a fifth of
    # the full model's driving at most.
    monkeypatch.setenv("HALFTRUCK_CACHE_DIR", str(cache_dir))
    command = ["speeds", "--fmu", str(fmu_path), "--setup", "table3", "--set", "c_tf=0",
               "--set", "c_tr=0", "--road", "iso:C", "--speed", "60,80,100", "--workers", "2"]
    driven = {}
    for plain in (True, False):
        out = tmp_path / ("plain" if plain else "twin")
        assert main([*command, *(["--plain"] if plain else []), "--out", str(out)]) == 0
        study = json.loads((out / "speeds.json").read_text())
        driven[plain] = 0.0
        for point in study["points"]:
            plan = point["record"]
            driven[plain] += plan["realizations"] * (plan["lead_in_m"] - plan["twin_lead_in_m"]
                                                     + plan["length_m"])
            exact = spectral_figures({**TABLE3_LINEAR, "c_tf": 0.0, "c_tr": 0.0, "road": 4,
                                      "iso_class": 3, "V": point["speed_kmh"] / 3.6}).figures
            assert plan["time_constants"] >= 4.0
            for name in ("dlc_f", "dlc_r"):
                lo, hi = point[name]["ci95"]
                if plain:
                    assert lo <= exact[name] <= hi, (point["speed_kmh"], name)
                    assert (hi - lo) / 2 <= 0.08 * point[name]["mean"], (point["speed_kmh"], name)
                else:
                    assert point[name]["exact"] and abs(point[name]["correction"]) < 1e-3
                    assert point[name]["mean"] == pytest.approx(exact[name], rel=1e-5)
                assert point["exact"][name] == pytest.approx(exact[name], rel=1e-12)
        report = (out / "report.md").read_text()
        assert "Simulated against exact" in report
    assert driven[False] <= driven[True] / 5.0, driven


def test_simulate_of_table_3_at_1_kns_per_m_contains_its_exact_dlc(fmu_path, tmp_path,
                                                                     cache_dir, monkeypatch):
    monkeypatch.setenv("HALFTRUCK_CACHE_DIR", str(cache_dir))
    design = {**TABLE3_LINEAR, "c_sf": 1000.0, "c_sr": 1000.0}
    pairs = [a for k in ("k1", "k2", "k3", "k4", "c_sf", "c_sr", "c_tf", "c_tr")
             for a in ("--set", f"{k}={design[k]}")]
    out = tmp_path / "sim"
    assert main(["simulate", "--fmu", str(fmu_path), "--road", "iso:C", *pairs,
                 "--out", str(out)]) == 0
    rec = json.loads((out / "indices.json").read_text())
    exact = spectral_figures({**design, "road": 4, "iso_class": 3}).figures
    for name in ("dlc_f", "dlc_r"):
        # A linear design that keeps its tyres on the road: its own twin, its figure exact.
        assert rec["indices"][name]["exact"]
        assert rec["indices"][name]["mean"] == pytest.approx(exact[name], rel=1e-5)
        assert rec["against_exact"][name]["inside"]
    assert rec["exact_stationary"]["dlc_f"] == pytest.approx(exact["dlc_f"], rel=1e-12)


def test_the_ga_optimum_on_an_iso_road_is_the_stationary_optimum(fmu_path, tmp_path,
                                                                  cache_dir, monkeypatch):
    # Independently: differential evolution on the exact spectral road damage, same bounds
    # and s (optim.stationary); the GA sees only simulated records of 8 realisations.
    from halftruck.core.modes import with_mode
    from halftruck.optim.problem import SuspensionProblem
    from halftruck.optim.stationary import exact_optimum, stationary_road_damage

    monkeypatch.setenv("HALFTRUCK_CACHE_DIR", str(cache_dir))
    out = tmp_path / "opt"
    assert main(["optimize", "--fmu", str(fmu_path), "--suspension", "linear", "--road",
                 "iso:C", "--s", "0.15", "--speed", "80", "--generations", "20",
                 "--workers", "2", "--out", str(out)]) == 0
    result = json.loads((out / "result.json").read_text())
    problem = SuspensionProblem("linear", "iso:C", 0.15,
                                base_params=with_mode({"V": 80 / 3.6}, None))
    best = exact_optimum(problem, popsize=10, maxiter=100)
    found = stationary_road_damage(problem, result["x"])
    assert found <= 1.03 * best["road_damage"], (found, best)
    # its reported road damage (on fresh realisations) holds its own exact value
    fresh = result["fresh_realizations"]["road_damage"]
    assert fresh["exact"] and fresh["mean"] == pytest.approx(result["exact"]["road_damage"],
                                                             rel=1e-5)
    assert result["road_damage"] == fresh["mean"]  # the top level is the fresh figure
    assert result["exact"]["road_damage"] == pytest.approx(found, rel=1e-4)
