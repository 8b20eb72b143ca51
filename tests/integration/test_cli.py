"""The ``halftruck`` command line end to end."""

import csv
import json
import os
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
    (["simulate", "--set", "m_s=-3"], "m_s = -3.0 is outside the allowed range (0, 1e+07] kg"),
    (["simulate", "--set", "road=9"], "road = 9 is outside the allowed range 1 (sine)"),
    (["simulate", "--set", "mass=3"], "unknown parameter 'mass'"),
    (["simulate", "--set", "gravity=maybe"], "gravity = 'maybe' is not true or false"),
    (["simulate", "--interval", "1e-9"], "at most 2e+07 values are held"),
    (["simulate", "--mode", "paper", "--set", "gravity=true"],
     "--mode paper contradicts gravity = true given as a parameter"),
    (["simulate", "--mode", "loaded"], "invalid choice: 'loaded'"),
    (["road-friendly", "--mode", "paper"], "always runs in preloaded mode"),
    (["spectral", "--setup", "table4"], "exact spectral figures need a linear suspension"),
    (["spectral", "--setup", "table3", "--road", "bump"], "need an ISO 8608 road"),
    (["simulate", "--params", "OUTSIDE"], "'k2' is outside [params]"),
    (["simulate", "--params", "ROAD_BOOL"], "road = True is not an integer"),
    (["simulate", "--params", "K1_BOOL"], "k1 = True is not a number"),
    (["simulate", "--params", "SEED_FLOAT"], "road_seed = 1.5 is not an integer"),
    (["optimize", "--suspension", "linear", "--road", "sine", "--s", "0.1", "--bounds",
      "BOUNDS_STR"], "k_sf = '12' must be [low, high]"),
    (["optimize", "--suspension", "linear", "--road", "sine", "--s", "0.1", "--tolerance",
      "inf"], "--tolerance must be a finite number"),
    (["sweep", "--s", "0.10001,0.10002"], "same point to 0.1 mm"),
    (["sweep", "--s", "0.01:1e7:1e-3"], "at most 2000 per sweep"),
    (["sweep", "--road", "sine,sine"], "names a road twice"),
    (["simulate", "--duration", "-1"], "--duration must be a finite number > 0"),
    (["simulate", "--road", "cobbles"], "road 'cobbles' unknown; allowed: sine, bump"),
    (["simulate", "--road", "iso:Z"], "an ISO 8608 road is iso:A .. iso:H"),
    (["simulate", "--road", "profile:nofile.csv"], "road_file 'nofile.csv': file not found"),
    (["simulate", "--speed", "500"], "--speed 500 km/h is outside the allowed range [1.8, 252]"),
    (["speeds", "--speed", "100:20:10"], "need START <= STOP and STEP > 0"),
    (["speeds", "--length", "1e9"], "at most 86400 s"),
    (["road-friendly", "--result", "missing.json"], "--result missing.json: file not found"),
    (["optimize", "--suspension", "linear", "--road", "profile:SHORT", "--s", "0.1"],
     "the profile covers 1 m"),
    (["speeds", "--road", "profile:SHORT"], "the profile covers 1 m; the run at 20 km/h needs"),
    (["simulate", "--road", "profile:SHORT"], "the profile covers 1 m; 10 s at 50 km/h"),
    (["simulate", "--params", "missing.toml"], "file not found"),
    (["validate", "--case", "nope"], "--case 'nope' unknown"),
    (["pareto", "--suspension", "linear", "--road", "sine", "--s", "0.1", "--objectives",
      "road_damage,comfort"], "objectives: 'comfort' unknown; allowed: road_damage"),
    (["pareto", "--suspension", "linear", "--road", "sine", "--s", "0.1", "--objectives",
      "dlc"], "a front takes 2 or 3 of"),
    (["pareto", "--suspension", "linear", "--road", "sine", "--s", "0.1", "--population",
      "2"], "front setting population = 2 must be in [4, 100000]"),
    (["pareto", "--suspension", "linear", "--road", "sine", "--s", "0.001"],
     "--s 0.001: the stiffest springs inside the bounds"),
    (["sensitivity", "--n", "3"], "--n 3 must be a power of 2"),
    (["sensitivity", "--method", "fast"], "--method 'fast' unknown; allowed: sobol, morris"),
    (["sensitivity", "--ranges", "RANGES_BAD"], "'k9' is not a real FMU parameter"),
    (["sensitivity", "--road", "sine", "--ranges", "RANGES_ISO"],
     "iso_class varies only on an ISO 8608 road"),
    # issue 19: inputs once ignored, limits once inconsistent, files once read without bound
    (["optimize", "--suspension", "linear", "--road", "sine", "--s", "0.1", "--params", "K1"],
     "an optimisation sets k1 itself; use --bounds"),
    (["sweep", "--params", "ROAD_FILE"], "sets road_file itself; use --road profile:PATH"),
    (["optimize", "--suspension", "linear", "--road", "sine", "--s", "1e308"],
     "s = 1e+308 must be a static deflection in (0, 10] m"),
    (["optimize", "--suspension", "linear", "--road", "sine", "--s", "0.1",
      "--refine-evaluations", "3"], "refine_evaluations = 3 must be >= 6 for 4 design"),
    (["speeds", "--speed", "50,50.0000001"], "differ by less than the reports show: two are "
                                             "50 km/h"),
    (["optimize", "--suspension", "linear", "--road", "sine", "--s", "0.1", "--scheduler",
      "http://host:8786"], "is not a Dask scheduler address"),
    (["simulate", "--params", "/dev/zero"], "not a regular file"),
    (["simulate", "--params", "GRAVITY_TEXT"], "gravity = 'true' is text"),
    (["simulate", "--params", "DEEP"], "nested too deeply"),
])
def test_bad_input_exits_2_with_one_line_and_writes_nothing(tmp_path, args, needle, fmu_path):
    files = {"OUTSIDE": "k2 = 0\n[params]\nk1 = 2e5\n",
             "ROAD_BOOL": "road = true\n", "K1_BOOL": "k1 = true\n",
             "SEED_FLOAT": "road_seed = 1.5\n", "BOUNDS_STR": "[linear]\nk_sf = \"12\"\n",
             "SHORT": "0,0\n1,0\n", "RANGES_BAD": "[ranges]\nk9 = [1, 2]\n",
             "RANGES_ISO": "[ranges]\niso_class = [2, 4]\n",
             "ROAD_FILE": 'road_file = "elsewhere.csv"\n', "K1": "k1 = 1e5\n",
             "GRAVITY_TEXT": '\ufeffgravity = "true"\n',
             "DEEP": "a = " + "[" * 50_000 + "]" * 50_000 + "\n"}
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    out = tmp_path / "never"
    proc = subprocess.run([sys.executable, "-m", "halftruck", *args, "--out", str(out),
                           "--fmu", str(fmu_path)], capture_output=True, text=True,
                          cwd=tmp_path)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("halftruck: error: "), proc.stderr
    assert needle in lines[0]
    assert not out.exists()


@pytest.mark.parametrize("args, needle", [
    (["simulate", "--out", ""], "--out is empty; name a folder"),
    (["validate", "--out", "/etc/passwd"], "--out /etc/passwd: exists and is not a folder"),
    (["verify-front", "nofront", "--popsize", "100000000"],
     "--popsize 100000000 must be in [1, 1000]"),
    (["verify", "nosweep", "--popsize", "1000000000"], "--popsize 1000000000 must be in"),
])
def test_bad_folders_and_sizes_are_one_line(tmp_path, fmu_path, args, needle):
    proc = subprocess.run([sys.executable, "-m", "halftruck", *args, "--fmu", str(fmu_path)],
                          capture_output=True, text=True, cwd=tmp_path)
    _one_line_exit_2(proc, needle)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("command, record, owner", [
    (["sensitivity"], "front.json", "pareto"),
    (["speeds"], "sweep.json", "sweep"),
    (["simulate"], "result.json", "optimize"),
])
def test_a_folder_of_another_command_is_refused_and_kept(tmp_path, fmu_path, command, record,
                                                         owner):
    from halftruck.storage.output_folder import OutputFolder

    with OutputFolder(tmp_path / "theirs", owner) as folder:  # the folder `owner` made
        (folder / record).write_text("{}")
        (folder / "report.md").write_text("their report")
    proc = subprocess.run([sys.executable, "-m", "halftruck", *command, "--out", str(folder),
                           "--fmu", str(fmu_path)], capture_output=True, text=True, cwd=tmp_path)
    _one_line_exit_2(proc, f"holds the results of `halftruck {owner}`")
    assert (folder / "report.md").read_text() == "their report"
    assert sorted(p.name for p in folder.iterdir()) == sorted(
        [record, "report.md", ".halftruck-folder.json", ".lock"])


def test_a_non_ascii_folder_prints_under_an_ascii_terminal(tmp_path, fmu_path):
    out = tmp_path / "résultats"
    proc = subprocess.run([sys.executable, "-m", "halftruck", "spectral", "--setup", "table3",
                           "--out", str(out)], capture_output=True, text=True,
                          env={**os.environ, "PYTHONIOENCODING": "ascii"})
    assert proc.returncode == 0, proc.stderr
    assert "UnicodeEncodeError" not in proc.stderr and "r\\xe9sultats" in proc.stdout


def test_unreadable_toml_is_one_line(tmp_path, fmu_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("k1 = = 3\n")
    proc = subprocess.run([sys.executable, "-m", "halftruck", "simulate", "--params", str(bad),
                           "--out", str(tmp_path / "x"), "--fmu", str(fmu_path)],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "cannot read" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


def _one_line_exit_2(proc, needle):
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("halftruck: error: "), proc.stderr
    assert needle in lines[0], lines[0]


def _run(*args, cwd):
    return subprocess.run([sys.executable, "-m", "halftruck", *map(str, args)],
                          capture_output=True, text=True, cwd=cwd)


def _broken_fmus(fmu_path, folder):
    """FMUs broken every way a careless copy or a hostile user can break one."""
    import zipfile

    blob = fmu_path.read_bytes()
    out = {"empty": b"", "random": os.urandom(4096), "truncated zip": blob[: len(blob) // 2]}
    with zipfile.ZipFile(fmu_path) as z:
        members = {i.filename: z.read(i) for i in z.infolist()}
    import xml.etree.ElementTree as ET

    model = ET.fromstring(members["modelDescription.xml"]).find("CoSimulation").get(
        "modelIdentifier")
    binary = f"binaries/linux64/{model}.so"

    def rezip(name, changes):
        path = folder / f"{name.replace(' ', '_')}.fmu"
        with zipfile.ZipFile(path, "w") as z:
            for n, data in {**members, **changes}.items():
                if data is not None:
                    z.writestr(n, data)
        return path

    paths = {k: folder / f"{k.replace(' ', '_')}.fmu" for k in out}
    for k, data in out.items():
        paths[k].write_bytes(data)
    paths["malformed modelDescription.xml"] = rezip(
        "bad_md", {"modelDescription.xml": members["modelDescription.xml"][:300]})
    paths["no linux64 binary"] = rezip("no_binary", {binary: None})
    paths["truncated binary"] = rezip("short_binary", {binary: members[binary][:20000]})
    paths["missing inner library"] = rezip(
        "no_inner", {n: None for n in members if n.startswith("binaries/linux64/")
                     and n != binary})
    return paths


def test_broken_fmus_are_one_line_not_a_crash(fmu_path, tmp_path, has_shim):
    needles = {"empty": "empty file", "random": "not a readable FMU",
               "truncated zip": "not a readable FMU",
               "malformed modelDescription.xml": "malformed modelDescription.xml",
               "no linux64 binary": "no Linux x86-64 binary",
               "truncated binary": "truncated or not an x86-64 shared library",
               "missing inner library": "cannot instantiate"}
    for kind, path in _broken_fmus(fmu_path, tmp_path).items():
        if kind == "missing inner library" and not has_shim:
            continue  # without the shim there is no inner library to lose
        for args in (["simulate", "--out", tmp_path / "o"],
                     ["optimize", "--suspension", "linear", "--road", "sine", "--s", "0.1",
                      "--workers", "1", "--out", tmp_path / "o"]):
            proc = _run(*args, "--fmu", path, cwd=tmp_path)
            _one_line_exit_2(proc, needles[kind])
        assert not (tmp_path / "o").exists(), kind


def test_out_that_is_a_file_is_refused_before_any_work(fmu_path, tmp_path):
    (tmp_path / "taken").write_text("x")
    for cmd in (["simulate"], ["optimize", "--suspension", "linear", "--road", "sine", "--s",
                               "0.1"], ["sweep"]):
        proc = _run(*cmd, "--out", tmp_path / "taken", "--fmu", fmu_path, cwd=tmp_path)
        _one_line_exit_2(proc, "exists and is not a folder")
    assert (tmp_path / "taken").read_text() == "x"


@pytest.mark.parametrize("content,needle", [
    ("{\"points\": [", "is not a halftruck sweep result"),
    ("{\"points\": [{\"s\": 1}], \"initial_setup\": {}}", "is not a halftruck sweep result"),
    ("[]", "is not a halftruck sweep result"),
])
def test_verify_on_a_malformed_sweep_is_one_line(fmu_path, tmp_path, content, needle):
    (tmp_path / "sweep.json").write_text(content)
    _one_line_exit_2(_run("verify", tmp_path, "--fmu", fmu_path, cwd=tmp_path), needle)


def test_verify_with_a_negative_seed_is_one_line(fmu_path, tmp_path):
    (tmp_path / "sweep.json").write_text("{}")
    proc = _run("verify", tmp_path, "--seed", "-1", "--fmu", fmu_path, cwd=tmp_path)
    _one_line_exit_2(proc, "--seed -1 must be in [0, 2^32)")


def test_a_run_exports_as_fmpy_results_do(runner, tmp_path):
    from fmpy.util import write_csv

    run = runner.run({"road": 2}, 1.0, output_interval=0.01)
    table = run.to_structured()
    assert table.dtype.names[0] == "time" and len(table) == 101
    write_csv(str(tmp_path / "run.csv"), table)
    rows = list(csv.reader(open(tmp_path / "run.csv")))
    assert [h.strip('"') for h in rows[0][:2]] == ["time", "y_s"] and len(rows) == 102
    assert float(rows[-1][0]) == pytest.approx(1.0)
    assert float(rows[-1][1]) == pytest.approx(run.series["y_s"][-1], rel=1e-6)
    from halftruck.reports.plots import run_figure

    fig = run_figure(run)
    assert type(fig).__name__ == "Figure" and len(fig.axes) == 4


def test_validate_checks_lift_off_and_the_spectral_figures(fmu_path, tmp_path, cache_dir,
                                                           monkeypatch):
    # Through fmpy: the unilateral tyre against the reference's events, and 80 km of ISO road
    # against the exact spectral figures within the realisation's statistical error.
    monkeypatch.setenv("HALFTRUCK_CACHE_DIR", str(cache_dir))
    out = tmp_path / "val"
    code = main(["validate", "--fmu", str(fmu_path), "--out", str(out),
                 "--case", "preloaded_liftoff_iso_e", "--case", "linear_iso_c_spectral"])
    assert code == 0
    metrics = {c["name"]: c for c in json.loads((out / "metrics.json").read_text())["cases"]}
    lift = metrics["preloaded_liftoff_iso_e"]
    assert lift["passed"] and 0 < abs(lift["index_rel_diff"]["liftoff_f"]) <= 3e-2
    spectral = metrics["linear_iso_c_spectral"]
    assert spectral["passed"]
    for name, tol in spectral["tolerances"].items():
        assert 0.01 < tol < 0.3 and abs(spectral["index_rel_diff"][name]) <= tol, name
    report = (out / "report.md").read_text()
    assert "Long ISO 8608 roads against the exact spectral figures" in report
    assert "| liftoff_f |" in report


def test_simulate_on_an_iso_road_reports_the_pooled_figure_and_interval_of_its_realisations(
        fmu_path, tmp_path, cache_dir, monkeypatch):
    import numpy as np

    from halftruck.fmu.runner import FmuRunner

    monkeypatch.setenv("HALFTRUCK_CACHE_DIR", str(cache_dir))
    out = tmp_path / "iso"
    assert main(["simulate", "--fmu", str(fmu_path), "--road", "iso:D:5", "--speed", "60",
                 "--duration", "3", "--realizations", "6", "--out", str(out)]) == 0
    rec = json.loads((out / "indices.json").read_text())
    assert rec["mode"] == "preloaded"
    lead = rec["record"]["lead_in_m"]
    assert lead > 0 and rec["record"]["lead_in_given"] is False
    assert rec["duration"] == pytest.approx(lead / (60 / 3.6) + 3.0)
    dlc = rec["indices"]["dlc_r"]
    # Independently: the same six seeds, one run each over the same lead-in and record, with
    # the linear twin and its stationary start as planned.
    plan = rec["record"]
    assert plan["twin_lead_in_m"] > 0 and plan["control_variate"]
    with FmuRunner(fmu_path) as runner:
        runs = [runner.run({"road": 4, "iso_class": 4, "road_seed": s, "V": 60 / 3.6,
                            "gravity": True, "lead_in": lead, "twin": True,
                            "twin_lead_in": plan["twin_lead_in_m"]}, rec["duration"]).indices
                for s in range(5, 11)]
    values = [r["dlc_r"] for r in runs]
    squares = np.square(values)
    assert dlc["realizations"] == 6 and dlc["pooled"] == "rms"
    assert dlc["plain"]["mean"] == pytest.approx(np.sqrt(np.mean(squares)), rel=1e-12)
    half = 2.570581835636314 * np.std(squares, ddof=1) / np.sqrt(6)  # t(5), 97.5 %
    assert dlc["plain"]["ci95"] == pytest.approx([np.sqrt(max(np.mean(squares) - half, 0.0)),
                                                  np.sqrt(np.mean(squares) + half)], rel=1e-9)
    # The control variate: the twin's squares regressed out, its exact value from the spectral
    # method; the interval a regression's mean response at that value (t with K - 2 = 4 dof).
    from halftruck.model.realizations import twin_expectations

    exact = twin_expectations({"road": 4, "iso_class": 4, "V": 60 / 3.6, "gravity": True}
                              )["dlc_r"] ** 2
    twins = np.square([r["twin_dlc_r"] for r in runs])
    beta = np.cov(squares, twins, ddof=1)[0, 1] / np.var(twins, ddof=1)
    resid = squares - beta * (twins - exact)
    se = np.sqrt(np.var(resid, ddof=2) * (1 / 6 + (twins.mean() - exact) ** 2
                                          / np.sum((twins - twins.mean()) ** 2)))
    assert dlc["estimator"] == "control variate" and dlc["beta"] == pytest.approx(beta)
    assert dlc["mean"] == pytest.approx(np.sqrt(resid.mean()), rel=1e-10)
    assert dlc["ci95"] == pytest.approx([np.sqrt(resid.mean() - 2.7764451051977987 * se),
                                         np.sqrt(resid.mean() + 2.7764451051977987 * se)],
                                        rel=1e-9)
    assert rec["first_realization"]["dlc_r"] == pytest.approx(values[0], rel=1e-12)
