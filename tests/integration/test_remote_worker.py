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
from pathlib import Path

import distributed
import pytest

from halftruck.model.profiles import example_profile_path

BIN = Path(sys.executable).parent


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


ROOT = Path(__file__).resolve().parents[2]

#: Run "$@" in its own mount namespace whose /tmp is an empty tmpfs, except for the folders in
#: $HALFTRUCK_KEEP (the clone and its venv, which a fresh CI clone may have under /tmp): they
#: are bound back at their paths through a scratch tmpfs on /mnt.
PRIVATE_TMP = r"""
set -e
mount -t tmpfs tmpfs /mnt
i=0
for p in $HALFTRUCK_KEEP; do mkdir -p /mnt/k$i; mount --rbind "$p" /mnt/k$i; i=$((i+1)); done
mount -t tmpfs tmpfs /tmp
i=0
for p in $HALFTRUCK_KEEP; do mkdir -p "$p"; mount --rbind /mnt/k$i "$p"; i=$((i+1)); done
exec "$@"
"""


def _private_tmp_env() -> dict:
    keep = {str(p) for p in (ROOT, Path(sys.prefix).resolve(),
                             Path(sys.executable).resolve().parent)
            if str(p).startswith("/tmp/")}
    if any(" " in k for k in keep):
        pytest.skip("a folder to keep visible has a space in its path")
    return {**os.environ, "HALFTRUCK_KEEP": " ".join(sorted(keep))}


def _private(cmd: list[str]) -> list[str]:
    return ["unshare", "-m", "sh", "-c", PRIVATE_TMP, "sh", *cmd]


def _unshare_works(probe_file: Path) -> str | None:
    """None if this machine can run a process in its own mount namespace with a private /tmp
    that hides ``probe_file`` but keeps this Python, else why not."""
    if shutil.which("unshare") is None:
        return "unshare (util-linux) is not installed"
    if not Path("/mnt").is_dir():
        return "no /mnt to stage the folders kept visible"
    probe = subprocess.run(_private([sys.executable, "-c", "import os, sys; "
                                     "sys.exit(os.path.exists(sys.argv[1]))", str(probe_file)]),
                           capture_output=True, text=True, env=_private_tmp_env())
    if probe.returncode != 0:
        return (f"unshare -m with a private tmpfs /tmp is not permitted here "
                f"({probe.stderr.strip() or probe.returncode})")
    return None


@pytest.fixture(scope="module")
def remote_scheduler(tmp_path_factory):
    folder = tmp_path_factory.mktemp("remote")
    probe = folder / "probe"
    probe.write_text("the worker must not see this")
    why = _unshare_works(probe)
    if why is not None:
        pytest.skip(why)
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    out = open(folder / "dask.log", "w")
    scheduler = subprocess.Popen([str(BIN / "dask"), "scheduler", "--host", "127.0.0.1",
                                  "--port", str(port), "--no-dashboard"], stdout=out, stderr=out)
    # Nothing the client writes under /tmp (its temp folders, pytest's tmp_path, the FMU) exists
    # for the worker.
    worker = subprocess.Popen(_private([str(BIN / "dask"), "worker", address, "--nworkers", "1",
                                        "--nthreads", "1", "--no-dashboard"]),
                              stdout=out, stderr=out, start_new_session=True,
                              env=_private_tmp_env())
    try:
        with distributed.Client(address, timeout=30) as client:
            client.wait_for_workers(1, timeout=120)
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
               "--population", "6", "--generations", "2", "--refine-evaluations", "6",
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
