"""The Dask executor on a 2-worker LocalCluster: serial results, lost workers, clear errors."""

import json
import os
import signal
import subprocess
import sys
import threading
import time

import distributed
import numpy as np
import pytest

from halftruck.execution.dask_executor import DaskExecutor
from halftruck.execution.executors import ExecutorError, SerialExecutor
from halftruck.optim.ga import GASettings
from halftruck.studies.optimize import optimize
from halftruck.optim.problem import SuspensionProblem
from halftruck.studies.sweep import run_sweep, sweep_problems
from halftruck.records.serial import clock_free

SETTINGS = GASettings(population=10, generations=5, refine_evaluations=20, seed=3)


def _strip(d):
    return clock_free(d)


@pytest.fixture(scope="module")
def dask_ex(fmu_path):
    ex = DaskExecutor(fmu_path, workers=2)
    yield ex
    ex.close()


@pytest.fixture(scope="module")
def serial(fmu_path, cache_dir):
    ex = SerialExecutor(fmu_path, cache_dir)
    yield ex
    ex.close()


def _designs(n, seed=1):
    prob = SuspensionProblem("nonlinear", "sine", 0.15)
    rng = np.random.default_rng(seed)
    return prob, [prob.to_params(prob.from_unit(rng.random(prob.n_var))) for _ in range(n)]


def test_each_worker_holds_the_fmu_sent_from_the_client(dask_ex, serial):
    assert dask_ex.workers == 2 and dask_ex.model_id == serial.model_id
    # The workers run the FMU from their own local directory, not from the client's path.
    paths = dask_ex.client.run(lambda dask_worker: [
        str(e.runner.fmu_path) for e in dask_worker._halftruck_executors.values()])
    assert len(paths) == 2
    for addr, (path,) in paths.items():
        assert path.endswith(".fmu") and "halftruck" in path
    prob, runs = _designs(30)
    assert dask_ex.map_runs(runs, prob.duration) == serial.map_runs(runs, prob.duration)
    assert dask_ex.sim_seconds > 0


def test_optimize_on_dask_equals_serial(dask_ex, serial):
    prob = SuspensionProblem("linear", "sine", 0.12)
    on_dask = optimize(prob, dask_ex, SETTINGS)
    alone = optimize(prob, serial, SETTINGS)
    assert _strip(on_dask.to_dict()) == _strip(alone.to_dict())


def test_sweep_on_dask_equals_serial(dask_ex, serial, tmp_path):
    problems = sweep_problems(["linear", "nonlinear"], ["sine"], [0.1, 0.15])
    settings = GASettings(population=8, generations=4, refine_evaluations=15)
    run_sweep(tmp_path / "dask", dask_ex, problems, settings, log=lambda m: None)
    run_sweep(tmp_path / "serial", serial, problems, settings, log=lambda m: None)
    a = json.loads((tmp_path / "dask" / "sweep.json").read_text())
    b = json.loads((tmp_path / "serial" / "sweep.json").read_text())
    assert clock_free(a) == clock_free(b)


def test_jobs_run_here_when_the_workers_do_not_see_the_folder(dask_ex, serial, tmp_path,
                                                              monkeypatch):
    problems = sweep_problems(["linear"], ["sine"], [0.1])
    settings = GASettings(population=8, generations=3, refine=False)
    lines = []
    monkeypatch.setattr(DaskExecutor, "shares_folder", lambda self, folder: False)
    run_sweep(tmp_path / "apart", dask_ex, problems, settings, log=lines.append)
    run_sweep(tmp_path / "serial", serial, problems, settings, log=lambda m: None)
    assert any("do not see" in line for line in lines)
    a = json.loads((tmp_path / "apart" / "sweep.json").read_text())["points"]
    b = json.loads((tmp_path / "serial" / "sweep.json").read_text())["points"]
    assert [_strip(p) for p in a] == [_strip(p) for p in b]


def test_a_worker_killed_mid_batch_is_replaced_and_changes_nothing(fmu_path, serial):
    prob, runs = _designs(500, seed=2)
    expected = serial.map_runs(runs, prob.duration)
    ex = DaskExecutor(fmu_path, workers=2)
    try:
        pids = ex.client.run(os.getpid)
        out = {}
        batch = threading.Thread(target=lambda: out.update(r=ex.map_runs(runs, prob.duration)))
        batch.start()
        time.sleep(0.3)  # both chunks (250 runs, ~0.3-0.5 s each) are under way
        victim = sorted(pids.values())[0]
        os.kill(victim, signal.SIGKILL)
        batch.join(timeout=120)
        assert not batch.is_alive()
        assert out["r"] == expected
        assert victim not in ex.client.run(os.getpid).values()  # it really died
    finally:
        ex.close()


def test_a_worker_missing_a_dependency_is_one_clear_error(fmu_path, tmp_path):
    broken = tmp_path / "site"
    broken.mkdir()
    (broken / "fmpy.py").write_text("raise ImportError('fmpy is not installed on this node')\n")

    def without_fmpy(path):  # as if the worker's environment lacked fmpy
        import sys

        sys.path.insert(0, path)
        for name in [m for m in sys.modules if m == "fmpy" or m.startswith("fmpy.")]:
            del sys.modules[name]

    cluster = distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                       dashboard_address=":0")
    try:
        with distributed.Client(cluster) as client:
            client.run(without_fmpy, str(broken))
        with pytest.raises(ExecutorError) as err:
            DaskExecutor(fmu_path, scheduler=cluster.scheduler_address)
    finally:
        cluster.close()
    message = str(err.value)
    assert "cannot import" in message and "fmpy is not installed" in message
    assert "pip install" in message and len(message.splitlines()) == 1


def test_without_dask_installed_the_cli_says_so_in_one_line(fmu_path, tmp_path, cache_dir):
    fake = tmp_path / "no_dask"
    (fake / "distributed").mkdir(parents=True)
    (fake / "distributed" / "__init__.py").write_text("raise ImportError('No module named "
                                                      "distributed')\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(fake), os.environ.get(
        "PYTHONPATH", "")]), "HALFTRUCK_CACHE_DIR": str(cache_dir)}
    out = subprocess.run([sys.executable, "-m", "halftruck", "optimize", "--suspension",
                          "linear", "--road", "sine", "--s", "0.1", "--executor", "dask",
                          "--fmu", str(fmu_path), "--out", str(tmp_path / "run")],
                         capture_output=True, text=True, env=env, cwd=tmp_path, timeout=120)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "needs dask.distributed" in lines[0]
    assert "pip install 'halftruck[dask]'" in lines[0]


def test_an_unreachable_scheduler_is_one_clear_error(fmu_path, monkeypatch):
    monkeypatch.setattr("halftruck.execution.dask_executor.CONNECT_TIMEOUT", 2.0)
    with pytest.raises(ExecutorError, match="cannot reach the Dask scheduler at "
                                            "tcp://127.0.0.1:1"):
        DaskExecutor(fmu_path, scheduler="tcp://127.0.0.1:1")


def test_ctrl_c_on_the_embedded_cluster_stops_the_jobs_and_the_rerun_resumes(fmu_path, serial,
                                                                             tmp_path,
                                                                             cache_dir):
    # A terminal's Ctrl-C reaches the whole process group: the workers must ignore it and the
    # command decide (the jobs checkpoint and end; exit status 130; the rerun resumes).
    args = [sys.executable, "-m", "halftruck", "sweep", "--suspension", "linear", "--road",
            "sine", "--s", "0.1,0.15,0.2", "--mode", "paper", "--generations", "20",
            "--executor", "dask",
            "--workers", "2", "--fmu", str(fmu_path), "--out", str(tmp_path / "dask")]
    env = {**os.environ, "HALFTRUCK_CACHE_DIR": str(cache_dir)}
    proc = subprocess.Popen(args, cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    points = tmp_path / "dask" / "points"
    deadline = time.monotonic() + 120
    while not list(points.glob("*/checkpoint.json")) and time.monotonic() < deadline:
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    assert list(points.glob("*/checkpoint.json"))
    again = subprocess.run(args, cwd=tmp_path, env=env, capture_output=True, text=True,
                           timeout=300)
    assert again.returncode == 0, again.stderr
    run_sweep(tmp_path / "serial", serial, sweep_problems(["linear"], ["sine"], [0.1, 0.15, 0.2]),
              GASettings(generations=20), log=lambda m: None)
    a = json.loads((tmp_path / "dask" / "sweep.json").read_text())
    b = json.loads((tmp_path / "serial" / "sweep.json").read_text())
    assert clock_free(a) == clock_free(b)


def test_a_second_stop_closes_the_cluster_under_running_jobs_without_touching_a_freed_fmu(
        fmu_path, tmp_path, cache_dir):
    # A second SIGTERM (or Ctrl-C) ends the command at once, closing the embedded cluster while
    # the jobs still simulate. distributed tears the workers' plugins down before it stops
    # their task threads, and the plugin freed the FMU under a job's run: the run's next call
    # reached a freed instance ("fmi2GetReal called with 0x..., which is no live instance").
    # Now the teardown stops the jobs and frees the FMU after the run under way.
    out = tmp_path / "twice"
    args = [sys.executable, "-m", "halftruck", "sweep", "--suspension", "linear", "--road",
            "sine", "--s", "0.1,0.15", "--mode", "paper", "--generations", "20",
            "--executor", "dask", "--workers", "2", "--fmu", str(fmu_path), "--out", str(out)]
    env = {**os.environ, "HALFTRUCK_CACHE_DIR": str(cache_dir)}
    proc = subprocess.Popen(args, cwd=tmp_path, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while not list((out / "points").glob("*/checkpoint.json")):  # the jobs simulate
            assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read()
            time.sleep(0.02)
        proc.send_signal(signal.SIGTERM)
        time.sleep(0.1)  # the jobs learn of the first stop within STOP_POLL (0.5 s)
        proc.send_signal(signal.SIGTERM)
        t0 = time.monotonic()
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, err
    assert "no live instance" not in err, err
    assert "interrupted" in err and "Traceback" not in err
    # The workers' teardown waits at most TEARDOWN_SECONDS for the jobs, then one run.
    assert time.monotonic() - t0 < 20
