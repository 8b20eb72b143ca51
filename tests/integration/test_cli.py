"""The ``halftruck`` command line end to end."""

import csv
import json
import subprocess
import sys

import pytest

from halftruck.cli import main


def test_validate_writes_report_metrics_and_plots(fmu_path, tmp_path, cache_dir, monkeypatch):
    monkeypatch.setenv("HALFTRUCK_CACHE_DIR", str(cache_dir))
    out = tmp_path / "val"
    code = main(["validate", "--fmu", str(fmu_path), "--out", str(out),
                 "--case", "linear_bump", "--case", "preloaded_nonlinear_bump"])
    assert code == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["passed"] is True
    assert [c["name"] for c in metrics["cases"]] == ["linear_bump", "preloaded_nonlinear_bump"]
    for case in metrics["cases"]:
        assert set(case) >= {"name", "passed", "max_abs_error", "nrmse", "index_rel_diff"}
        assert case["max_abs_error"] <= 1e-3 * case["peak"]
        assert abs(case["index_rel_diff"]["road_damage"]) <= 1e-3
        assert (out / f"{case['name']}.png").stat().st_size > 10_000
    report = (out / "report.md").read_text()
    assert "Tolerances" in report and "linear_bump" in report


def test_simulate_writes_csv_indices_and_plot(fmu_path, tmp_path, cache_dir, monkeypatch):
    monkeypatch.setenv("HALFTRUCK_CACHE_DIR", str(cache_dir))
    toml = tmp_path / "p.toml"
    toml.write_text("[params]\nk1 = 2.0e5\nk2 = 0.0\ngravity = true\n")
    out = tmp_path / "sim"
    code = main(["simulate", "--fmu", str(fmu_path), "--road", "bump", "--params", str(toml),
                 "--set", "c_sf=5000", "--duration", "2", "--interval", "0.01", "--out", str(out)])
    assert code == 0
    rows = list(csv.reader(open(out / "outputs.csv")))
    assert rows[0][:3] == ["time", "y_s", "theta"] and len(rows) == 202
    indices = json.loads((out / "indices.json").read_text())
    assert indices["params"]["k1"] == 2.0e5 and indices["params"]["gravity"] is True
    assert indices["params"]["c_sf"] == 5000.0 and indices["params"]["road"] == 2
    assert indices["indices"]["road_damage"] > 0
    assert (out / "simulation.png").exists()


@pytest.mark.parametrize("args,needle", [
    (["simulate", "--set", "m_s=-3"], "m_s = -3.0 is outside the allowed range (0, inf) kg"),
    (["simulate", "--set", "road=9"], "road = 9 is outside the allowed range 1 (sine)"),
    (["simulate", "--set", "mass=3"], "unknown parameter 'mass'"),
    (["simulate", "--set", "gravity=maybe"], "gravity = 'maybe' is not a valid boolean"),
    (["simulate", "--duration", "-1"], "--duration must be a finite number > 0"),
    (["simulate", "--road", "cobbles"], "invalid choice: 'cobbles'"),
    (["simulate", "--params", "missing.toml"], "file not found"),
    (["validate", "--case", "nope"], "--case 'nope' unknown"),
])
def test_bad_input_exits_2_with_one_line_and_writes_nothing(tmp_path, args, needle, fmu_path):
    out = tmp_path / "never"
    proc = subprocess.run([sys.executable, "-m", "halftruck", *args, "--out", str(out),
                           "--fmu", str(fmu_path)], capture_output=True, text=True,
                          cwd=tmp_path)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("halftruck: error: "), proc.stderr
    assert needle in lines[0]
    assert not out.exists()


def test_unreadable_toml_is_one_line(tmp_path, fmu_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("k1 = = 3\n")
    proc = subprocess.run([sys.executable, "-m", "halftruck", "simulate", "--params", str(bad),
                           "--out", str(tmp_path / "x"), "--fmu", str(fmu_path)],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "cannot read" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
