"""Workers receive data by value: a Dask worker that cannot see any of the client's files (its
own mount namespace with a private /tmp, as a worker on another machine would be) runs
``optimize`` on a measured profile road, with its Annex II test, and ``road-friendly``."""

import json
import math
import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import distributed
import pytest

from halftruck.model.profiles import example_profile_path

BIN = Path(sys.executable).parent


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _unshare_works() -> str | None:
    """None if this machine can run a process in its own mount namespace with a private /tmp,
    else why not."""
    if shutil.which("unshare") is None:
        return "unshare (util-linux) is not installed"
    probe = subprocess.run(["unshare", "-m", "sh", "-c", "mount -t tmpfs tmpfs /tmp && "
                            "test ! -e /tmp/.halftruck-probe-absent"], capture_output=True,
                           text=True)
    if probe.returncode != 0:
        return f"unshare -m with a tmpfs /tmp is not permitted here ({probe.stderr.strip()})"
    return None


@pytest.fixture(scope="module")
def remote_scheduler(tmp_path_factory):
    why = _unshare_works()
    if why is not None:
        pytest.skip(why)
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    log = tmp_path_factory.mktemp("remote") / "dask.log"
    out = open(log, "w")
    scheduler = subprocess.Popen([str(BIN / "dask"), "scheduler", "--host", "127.0.0.1",
                                  "--port", str(port), "--no-dashboard"], stdout=out, stderr=out)
    # The worker's /tmp is an empty tmpfs of its own: nothing the client writes under /tmp
    # (its temp folders, pytest's tmp_path) exists for it.
    worker = subprocess.Popen(
        ["unshare", "-m", "sh", "-c", 'mount -t tmpfs tmpfs /tmp && exec "$0" worker "$1" '
         "--nworkers 1 --nthreads 1 --no-dashboard", str(BIN / "dask"), address],
        stdout=out, stderr=out, start_new_session=True)
    try:
        with distributed.Client(address, timeout=30) as client:
            client.wait_for_workers(1, timeout=60)
        yield address
    finally:
        for proc in (worker, scheduler):
            try:
                os.killpg(proc.pid, 15) if proc is worker else proc.terminate()
            except ProcessLookupError:
                pass
        for proc in (worker, scheduler):
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()
        out.close()


def _cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "halftruck", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=900)


def test_a_worker_without_the_clients_files_runs_optimize_and_road_friendly(
        remote_scheduler, fmu_path, tmp_path):
    road = tmp_path / "measured.csv"
    shutil.copy(example_profile_path(), road)
    with distributed.Client(remote_scheduler, timeout=30) as client:
        seen = client.run(lambda: (os.path.exists(str(road)), os.path.exists(str(fmu_path))))
    assert list(seen.values()) == [(False, False)], "the worker must not see the client's files"

    out = tmp_path / "opt"
    res = _cli("optimize", "--suspension", "linear", "--road", f"profile:{road}", "--s", "0.15",
               "--population", "6", "--generations", "2", "--refine-evaluations", "4",
               "--fmu", str(fmu_path), "--scheduler", remote_scheduler, "--out", str(out),
               cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-3000:]
    assert "no feasible design" not in res.stdout
    result = json.loads((out / "result.json").read_text())
    assert result["feasible"] and math.isfinite(result["road_damage"]) and result["road_damage"] > 0
    assert result["road_friendly"]["passed"] in (True, False), result["road_friendly"]
    assert math.isfinite(result["road_friendly"]["frequency_hz"])
    # The road is recorded as the file it was read from, as before.
    assert result["road"] == f"profile:{road.resolve()}"

    rf = tmp_path / "rf"
    res = _cli("road-friendly", "--result", str(out / "result.json"), "--fmu", str(fmu_path),
               "--scheduler", remote_scheduler, "--out", str(rf), cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-3000:]
    verdict = json.loads((rf / "road_friendly.json").read_text())
    assert verdict["passed"] in (True, False) and len(verdict["tests"]) == 6
    assert all(math.isfinite(t["frequency_hz"]) for t in verdict["tests"])
