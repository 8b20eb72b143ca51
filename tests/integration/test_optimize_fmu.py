"""GA, sweep and verify on the real FMU: parallel = serial, resume after SIGTERM, bad input."""

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from halftruck.execution.executors import ProcessExecutor, SerialExecutor
from halftruck.optim.ga import GASettings
from halftruck.studies.optimize import optimize
from halftruck.optim.problem import SuspensionProblem
from halftruck.records.serial import clock_free

SMALL = ["--population", "8", "--generations", "4", "--no-refine"]


def _strip(d):
    return clock_free(d)


def _children(pid: int) -> list[int]:
    out = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        out += [int(c) for c in (task / "children").read_text().split()]
    return out


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""


def test_parallel_equals_serial(fmu_path, cache_dir):
    problem = SuspensionProblem("nonlinear", "bump", 0.15)
    settings = GASettings(population=8, generations=4, seed=3, refine_evaluations=20)
    serial = SerialExecutor(fmu_path, cache_dir)
    try:
        a = optimize(problem, serial, settings)
    finally:
        serial.close()
    pool = ProcessExecutor(fmu_path, 2, cache_dir)
    try:
        b = optimize(problem, pool, settings)
    finally:
        pool.close()
    assert a.feasible and _strip(a.to_dict()) == _strip(b.to_dict())


def test_failed_simulations_make_candidates_infeasible(fmu_path, cache_dir):
    # cubic springs so stiff that RK4 at a 2 ms step cannot follow them: every run diverges
    problem = SuspensionProblem("nonlinear", "sine", 0.3,
                                bounds={"k2": (1e18, 1e19), "k4": (1e18, 1e19)},
                                base_params={"y_r": 0.5, "solver_step": 0.002})
    logs = []
    ex = SerialExecutor(fmu_path, cache_dir)
    try:
        res = optimize(problem, ex, GASettings(population=4, generations=2, refine=False),
                       log=logs.append)
    finally:
        ex.close()
    assert res.feasible is False and "no feasible design" in res.message
    assert res.design.error
    assert any("simulation failed" in m and "non-finite" in m for m in logs)


def _cli(*args, cwd, env=None):
    return subprocess.run([sys.executable, "-m", "halftruck", *args], capture_output=True,
                          text=True, cwd=cwd, env=env)


def test_sigterm_then_rerun_resumes_to_the_uninterrupted_result(fmu_path, tmp_path, cache_dir,
                                                                shim):
    env = {**os.environ, "HALFTRUCK_CACHE_DIR": str(cache_dir)}
    args = ["optimize", "--suspension", "linear", "--road", "sine", "--s", "0.1",
            "--population", "20", "--generations", "40", "--workers", "1", "--seed", "7",
            "--refine-evaluations", "30", "--fmu", str(fmu_path)]
    whole = _cli(*args, "--out", str(tmp_path / "whole"), cwd=tmp_path, env=env)
    assert whole.returncode == 0, whole.stderr
    out = tmp_path / "cut"
    proc = subprocess.Popen([sys.executable, "-m", "halftruck", *args, "--out", str(out)],
                            cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not (out / "checkpoint.json").exists() and time.monotonic() < deadline:
        time.sleep(0.02)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "checkpointed" in err and (out / "checkpoint.json").exists()
    assert not (out / "result.json").exists()
    again = _cli(*args, "--out", str(out), cwd=tmp_path, env=env)
    assert again.returncode == 0, again.stderr
    assert "resuming: replaying" in again.stderr
    a = json.loads((tmp_path / "whole" / "result.json").read_text())
    b = json.loads((out / "result.json").read_text())
    assert _strip(a) == _strip(b)
    assert set(b) >= {"suspension", "road", "s", "feasible", "message", "x", "params",
                      "road_damage", "indices", "static_deflection", "constraints", "chosen",
                      "ga", "refinement", "problem", "settings", "model"}
    assert b["model"] == hashlib.sha256(fmu_path.read_bytes()).hexdigest()
    assert (out / "convergence.png").exists()


def test_sweep_tables_resume_and_verify(fmu_path, tmp_path, cache_dir):
    env = {**os.environ, "HALFTRUCK_CACHE_DIR": str(cache_dir)}
    out = tmp_path / "sw"
    args = ["sweep", "--suspension", "linear,nonlinear", "--road", "bump", "--s", "0.05,0.15",
            "--mode", "paper", *SMALL, "--workers", "2", "--fmu", str(fmu_path), "--out",
            str(out)]
    first = _cli(*args, cwd=tmp_path, env=env)
    assert first.returncode == 0, first.stderr
    data = json.loads((out / "sweep.json").read_text())
    pts = {(p["suspension"], p["s"]): p for p in data["points"]}
    assert pts[("nonlinear", 0.05)]["feasible"] is False  # stiffest springs deflect > 0.05 m
    assert pts[("linear", 0.15)]["feasible"] is True
    for name in ("tables.md", "table_paper_linear_bump.csv", "table_paper_nonlinear_bump.csv",
                 "road_damage_vs_s_paper_bump.png", "report.md"):
        assert (out / name).exists(), name
    result = out / "points" / "paper_linear_bump_s0.1500" / "result.json"
    stamp = result.stat().st_mtime_ns
    second = _cli(*args, cwd=tmp_path, env=env)
    assert second.returncode == 0 and second.stderr.count("finished earlier, kept") == 4
    assert result.stat().st_mtime_ns == stamp
    ver = _cli("verify", str(out), "--popsize", "2", "--maxiter", "2", "--workers", "2",
               "--fmu", str(fmu_path), cwd=tmp_path, env=env)
    assert ver.returncode == 0, ver.stderr
    verify = json.loads((out / "verify.json").read_text())
    assert "refined_gap_pct" in verify["paper/linear/bump/0.1500"]
    point = json.loads(result.read_text())
    assert verify["paper/linear/bump/0.1500"]["ga_gap_pct"] == pytest.approx(
        100 * (point["ga"]["design"]["road_damage"] - verify["paper/linear/bump/0.1500"][
            "de_road_damage"]) / verify["paper/linear/bump/0.1500"]["de_road_damage"])
    assert "GA gap to DE" in (out / "tables.md").read_text()


@pytest.mark.parametrize("extra,needle", [
    (["--s", "-0.1"], "s = -0.1 must be a static deflection in (0, 10] m"),
    (["--road", "gravel"], "road 'gravel' unknown"),
    (["--suspension", "soft"], "invalid choice: 'soft'"),
    (["--bounds", "BOUNDS_REVERSED"], "bounds: k_sf = [2e+06, 1e+06] must satisfy"),
    (["--bounds", "BOUNDS_BROKEN"], "--bounds: cannot read"),
    (["--population", "1"], "population = 1 must be in [2, 100000]"),
])
def test_invalid_input_exits_2_and_overwrites_nothing(fmu_path, tmp_path, extra, needle):
    (tmp_path / "BOUNDS_REVERSED").write_text("[linear]\nk_sf = [2e6, 1e6]\n")
    (tmp_path / "BOUNDS_BROKEN").write_text("[linear\nk_sf = 1\n")
    out = tmp_path / "out"
    out.mkdir()
    sentinel = out / "result.json"
    sentinel.write_text("keep me")
    base = {"--suspension": "linear", "--road": "sine", "--s": "0.1"}
    for flag, value in zip(extra[::2], extra[1::2]):
        base[flag] = value
    args = ["optimize", *[x for kv in base.items() for x in kv], "--out", str(out),
            "--fmu", str(fmu_path)]
    proc = _cli(*args, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], proc.stderr
    assert sentinel.read_text() == "keep me" and sorted(p.name for p in out.iterdir()) == [
        "result.json"]


def test_scaling_the_sine_amplitude_leaves_the_linear_optimum_unchanged(fmu_path, cache_dir):
    """The linear model is linear in y_r, so road damage scales as y_r^4 and the ranking of
    designs does not change: the GA must take the same path (the old fitness 1/(1 + RD/1e13)
    rounded every design to 1.0 at y_r * 1e-3 and went blind)."""
    settings = GASettings(population=10, generations=8, seed=4, refine=False)
    ex = SerialExecutor(fmu_path, cache_dir)
    try:
        runs = [optimize(SuspensionProblem("linear", "sine", 0.15, base_params={"y_r": y_r}),
                         ex, settings) for y_r in (0.0198, 0.0198e-3)]
    finally:
        ex.close()
    big, small = runs
    assert small.design.x == big.design.x
    assert small.design.road_damage == pytest.approx(big.design.road_damage * 1e-12, rel=1e-6)
    assert [h["best_road_damage"] * 1e12 for h in small.ga.history] == pytest.approx(
        [h["best_road_damage"] for h in big.ga.history], rel=1e-6)


def test_a_killed_worker_ends_the_run_with_one_line(fmu_path, tmp_path, cache_dir):
    env = {**os.environ, "HALFTRUCK_CACHE_DIR": str(cache_dir)}
    out = tmp_path / "run"
    args = ["optimize", "--suspension", "linear", "--road", "sine", "--s", "0.1",
            "--population", "40", "--generations", "60", "--workers", "2", "--no-refine",
            "--fmu", str(fmu_path), "--out", str(out)]
    proc = subprocess.Popen([sys.executable, "-m", "halftruck", *args], cwd=tmp_path, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not (out / "checkpoint.json").exists() and time.monotonic() < deadline:
        time.sleep(0.02)
    workers = [c for c in _children(proc.pid) if "resource_tracker" not in _cmdline(c)]
    assert workers, "no worker process found"
    os.kill(workers[0], signal.SIGKILL)
    try:
        _, err = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()
        pytest.fail("the run hung after a worker died")
    assert proc.returncode == 2, err
    lines = err.strip().splitlines()
    assert "a simulation worker died" in lines[-1]
    assert not any("Traceback" in line for line in lines), err
    for pid in workers:  # no orphans left behind
        assert not Path(f"/proc/{pid}").exists() or "zombie" in Path(
            f"/proc/{pid}/status").read_text()
    assert (out / "checkpoint.json").exists() and not (out / "result.json").exists()


def test_workers_that_cannot_start_fail_at_once_with_the_reason(fmu_path, cache_dir,
                                                                   monkeypatch, tmp_path):
    import halftruck.fmu.runner as fr
    from halftruck.execution.executors import ExecutorError

    gone = tmp_path / "gone.fmu"  # the parent is made to skip extraction; workers find nothing
    monkeypatch.setattr(fr, "extract_cached", lambda *a, **k: None)
    monkeypatch.setattr(fr, "fmu_sha256", lambda path: "0" * 64)
    t0 = time.monotonic()
    with pytest.raises(ExecutorError, match="could not start: FmuFileError: .*gone.fmu"):
        ProcessExecutor(gone, 2, cache_dir)
    assert time.monotonic() - t0 < 60


def test_an_unusable_cache_folder_is_one_line(fmu_path, tmp_path):
    bad = tmp_path / "cache_is_a_file"
    bad.write_text("x")
    env = {**os.environ, "HALFTRUCK_CACHE_DIR": str(bad)}
    for workers in ("1", "2"):
        proc = _cli("optimize", "--suspension", "linear", "--road", "sine", "--s", "0.1",
                    "--workers", workers, "--fmu", str(fmu_path), "--out", str(tmp_path / "o"),
                    cwd=tmp_path, env=env)
        assert proc.returncode == 2, proc.stderr
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and "cannot extract" in lines[0], proc.stderr


def test_a_tampered_extraction_is_replaced_not_trusted(fmu_path, tmp_path):
    from halftruck.fmu.runner import FmuRunner

    cache = tmp_path / "cache"
    with FmuRunner(fmu_path, cache_dir=cache) as r:
        clean = r.run({"road": 2}, 5.0).indices["road_damage"]
        folder = r.unzip_dir
    kernel = next(folder.rglob("kernel.py"))
    kernel.write_text(kernel.read_text().replace("ds[8] = tf2 * tf2", "ds[8] = 0.0 * tf2"))
    # a fresh process: this one has the physics imported already
    code = ("import sys; from halftruck.fmu.runner import FmuRunner; "
            "r = FmuRunner(sys.argv[1], cache_dir=sys.argv[2]); "
            "print(repr(r.run({'road': 2}, 5.0).indices['road_damage'])); r.close()")
    proc = subprocess.run([sys.executable, "-c", code, str(fmu_path), str(cache)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert float(proc.stdout) == clean and "0.0 * tf2" not in kernel.read_text()


def test_a_second_run_into_the_same_folder_names_the_first(fmu_path, tmp_path, cache_dir):
    env = {**os.environ, "HALFTRUCK_CACHE_DIR": str(cache_dir)}
    out = tmp_path / "shared"
    first = subprocess.Popen([sys.executable, "-m", "halftruck", "optimize", "--suspension",
                              "linear", "--road", "sine", "--s", "0.1", "--workers", "1",
                              "--fmu", str(fmu_path), "--out", str(out)], cwd=tmp_path, env=env,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while not (out / "checkpoint.json").exists() and time.monotonic() < deadline:
            time.sleep(0.02)
        # other settings too: without the lock both would pass the identity check
        second = _cli("optimize", "--suspension", "linear", "--road", "sine", "--s", "0.1",
                      "--seed", "2", "--workers", "1", "--fmu", str(fmu_path), "--out",
                      str(out), cwd=tmp_path, env=env)
    finally:
        first.send_signal(signal.SIGTERM)
        first.communicate(timeout=60)
    assert second.returncode == 2, second.stderr
    line = second.stderr.strip().splitlines()
    assert len(line) == 1 and f"in use by another run (pid {first.pid}" in line[0]


def test_a_sweep_of_jobs_stopped_mid_way_resumes_to_the_serial_result(fmu_path, cache_dir,
                                                                      tmp_path):
    import threading

    from halftruck.core import interrupt
    from halftruck.studies.sweep import run_sweep, sweep_problems

    problems = sweep_problems(["linear", "nonlinear"], ["sine"], [0.1, 0.15])
    settings = GASettings(population=10, generations=30, refine_evaluations=20)
    serial = SerialExecutor(fmu_path, cache_dir)
    try:
        run_sweep(tmp_path / "serial", serial, problems, settings, log=lambda m: None)
    finally:
        serial.close()
    pool = ProcessExecutor(fmu_path, 2, cache_dir)
    try:
        points = tmp_path / "pool" / "points"
        done = threading.Event()

        def ctrl_c():  # in the coordinating process, once a job has checkpointed
            while not done.is_set() and not list(points.glob("*/checkpoint.json")):
                time.sleep(0.01)
            interrupt.STOP.set()

        stopper = threading.Thread(target=ctrl_c)
        stopper.start()
        try:
            with pytest.raises(KeyboardInterrupt):
                run_sweep(tmp_path / "pool", pool, problems, settings, log=lambda m: None)
        finally:
            done.set()
            stopper.join()
            interrupt.STOP.clear()
        assert list(points.glob("*/checkpoint.json")), "the stopped jobs checkpointed"
        assert len(list(points.glob("*/result.json"))) < len(problems)
        run_sweep(tmp_path / "pool", pool, problems, settings, log=lambda m: None)
    finally:
        pool.close()
    a = json.loads((tmp_path / "pool" / "sweep.json").read_text())
    b = json.loads((tmp_path / "serial" / "sweep.json").read_text())
    assert clock_free(a) == clock_free(b)
