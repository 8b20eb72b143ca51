"""``pareto``, ``verify-front`` and ``sensitivity`` on the FMU, through the command line.

Small budgets: these check that every part runs end to end and that its files hold what the
records say; the fast tier checks the algorithms against closed forms.
"""

import csv
import json
import subprocess
import sys

import pytest


@pytest.fixture(scope="module")
def front_dir(fmu_path, tmp_path_factory, cache_dir):
    out = tmp_path_factory.mktemp("front") / "f"
    proc = subprocess.run([sys.executable, "-m", "halftruck", "pareto", "--fmu", str(fmu_path),
                           "--suspension", "linear", "--road", "sine", "--s", "0.15",
                           "--objectives", "road_damage,ride_rms_w", "--population", "8",
                           "--generations", "3", "--workers", "2", "--out", str(out)],
                          capture_output=True, text=True,
                          env={**__import__("os").environ, "HALFTRUCK_CACHE_DIR": str(cache_dir)})
    assert proc.returncode == 0, proc.stderr
    assert "non-dominated feasible designs" in proc.stdout
    return out


def test_pareto_writes_front_plots_report_and_marks_the_single_optimum(front_dir):
    record = json.loads((front_dir / "front.json").read_text())
    n = len(record["front"])
    assert n >= 2 and record["generations_run"] == 3 and record["evaluations"] <= 24
    rows = list(csv.DictReader(open(front_dir / "front.csv")))
    assert len(rows) == n and sum(r["knee"] == "1" for r in rows) == 1
    for r, p in zip(rows, record["front"]):
        assert float(r["road_damage"]) == pytest.approx(p["objectives"]["road_damage"], rel=1e-5)
        assert float(r["road_damage"]) == pytest.approx(p["design"]["indices"]["road_damage"],
                                                        rel=1e-5)
        assert float(r["static_front_m"]) <= 0.15 and r["rf_passed"] in ("true", "false")
    single = record["single_objective"]
    assert single["design"]["feasible"] and (front_dir / "single_objective" /
                                             "result.json").is_file()
    # a 24-design front cannot beat the GA + COBYLA optimum of road damage
    assert single["front_gap_pct"] >= -1e-9
    # simulated Annex II verdicts for the knee, both ends and the single-objective optimum
    assert set(record["annex"]) == {"knee", "min road_damage", "min ride_rms_w",
                                    "single-objective"}
    assert all(v["passed"] in (True, False) for v in record["annex"].values())
    assert len(record["history"]) == 3
    for name in ("front_road_damage_ride_rms_w.png", "hypervolume.png"):
        assert (front_dir / name).stat().st_size > 10_000
    report = (front_dir / "report.md").read_text()
    assert f"{single['front_gap_pct']:+.2f} %" in report and "knee" in report
    assert not (front_dir / "checkpoint.json").exists()


def test_pareto_again_keeps_the_finished_front(front_dir, fmu_path):
    before = (front_dir / "front.json").read_text()
    proc = subprocess.run([sys.executable, "-m", "halftruck", "pareto", "--fmu", str(fmu_path),
                           "--suspension", "linear", "--road", "sine", "--s", "0.15",
                           "--population", "8", "--generations", "3", "--workers", "1",
                           "--out", str(front_dir)], capture_output=True, text=True)
    assert proc.returncode == 0 and "finished earlier, kept" in proc.stderr
    assert (front_dir / "front.json").read_text() == before
    other = subprocess.run([sys.executable, "-m", "halftruck", "pareto", "--fmu", str(fmu_path),
                            "--suspension", "linear", "--road", "sine", "--s", "0.15",
                            "--population", "8", "--generations", "4", "--out",
                            str(front_dir)], capture_output=True, text=True)
    assert other.returncode == 2 and "different run" in other.stderr


def test_verify_front_reports_every_level(front_dir, fmu_path):
    proc = subprocess.run([sys.executable, "-m", "halftruck", "verify-front", str(front_dir),
                           "--fmu", str(fmu_path), "--levels", "5", "--popsize", "2",
                           "--maxiter", "3", "--workers", "2"], capture_output=True, text=True)
    assert proc.returncode in (0, 1), proc.stderr
    out = json.loads((front_dir / "verify_front.json").read_text())
    assert len(out["levels"]) == min(5, len(json.loads((front_dir / "front.json").read_text())
                                            ["front"]) - 1)
    assert out["passed"] == (proc.returncode == 0)
    assert ("PASS" if out["passed"] else "FAIL") in proc.stdout
    for level in out["levels"]:
        if level["compared"]:
            assert level["de_objectives"]["ride_rms_w"] <= level["bounds"]["ride_rms_w"] * (1
                                                                                      + 1e-12)
    assert "Independent check" in (front_dir / "report.md").read_text()


def test_verify_front_bad_input_is_one_line(tmp_path, fmu_path):
    for args, needle in ((["verify-front", str(tmp_path)], "no front.json"),
                         (["verify-front", str(tmp_path), "--levels", "4"], "--levels 4")):
        proc = subprocess.run([sys.executable, "-m", "halftruck", *args, "--fmu", str(fmu_path)],
                              capture_output=True, text=True)
        assert proc.returncode == 2 and needle in proc.stderr
        assert len(proc.stderr.strip().splitlines()) == 1


def test_sensitivity_runs_sobol_and_morris_and_writes_its_files(fmu_path, tmp_path, cache_dir,
                                                                monkeypatch):
    from halftruck.cli import main

    monkeypatch.setenv("HALFTRUCK_CACHE_DIR", str(cache_dir))
    ranges = tmp_path / "r.toml"
    ranges.write_text("[ranges]\nc_sr = [500.0, 1500.0]\nm_s = [7000.0, 11000.0]\n"
                      "iso_class = [2.0, 4.0]\n")
    out = tmp_path / "sens"
    code = main(["sensitivity", "--fmu", str(fmu_path), "--setup", "table4", "--road", "iso:C",
                 "--speed", "80", "--ranges", str(ranges), "--n", "8", "--trajectories", "4",
                 "--length", "60", "--workers", "2", "--out", str(out)])
    assert code == 0
    rec = json.loads((out / "sensitivity.json").read_text())
    k = rec["realizations"]  # every sample on the same K realisations of the ISO road
    assert k == 4 and rec["mode"] == "preloaded"
    assert rec["sobol"]["runs"] == 2 * 8 * (3 + 2) * k and rec["morris"]["runs"] == 4 * (3 + 1) * k
    for output in ("road_damage", "dlc", "ride_rms_w"):
        assert 0.0 <= rec["noise_share"][output] <= 1.0
        d = rec["design"][output]
        assert d["realizations"] == 128 and d["ci95"][0] < d["mean"] < d["ci95"][1]
    assert rec["params"]["k2"] == 3098210.0 and rec["params"]["V"] == pytest.approx(80 / 3.6)
    assert rec["duration_s"] == pytest.approx(60 / (80 / 3.6))
    for output in ("road_damage", "dlc", "ride_rms_w"):
        assert sorted(rec["ranking"][output]) == ["c_sr", "iso_class", "m_s"]
        st = rec["sobol"]["2N"][output]
        assert all(v["ST_conf"] >= 0 for v in st.values())
    # road damage on a rougher road is larger: the class must matter for it
    assert rec["ranking"]["road_damage"][0] in ("iso_class", "m_s")
    assert (out / "sensitivity.png").stat().st_size > 10_000
    assert "Ranking (total order)" in (out / "report.md").read_text()
