"""Faults of the machine, in bounded time: the parent killed (kill -9), a worker stopped
(SIGSTOP), every Dask worker lost, Ctrl-C while no worker has joined. Each run ends with one
line, its checkpoint kept, and no process left behind."""

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

BIN = Path(sys.executable).parent


def _children(pid: int) -> list[int]:
    """Live (not zombie) processes whose parent is ``pid``."""
    out = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as fh:
                text = fh.read()
        except OSError:
            continue
        fields = text[text.rfind(")") + 2:].split()
        if int(fields[1]) == pid and fields[0] != "Z":
            out.append(int(entry))
    return out


def _alive(pid: int) -> bool:
    """Whether any thread of process ``pid`` still runs. A killed process's leader thread can
    show "Z" while its other threads are still exiting, and they hold its files (and so its
    flocks) until the last one has gone."""
    try:
        tasks = os.listdir(f"/proc/{pid}/task")
    except OSError:
        return False
    for task in tasks:
        try:
            with open(f"/proc/{pid}/task/{task}/stat") as fh:
                text = fh.read()
        except OSError:
            continue
        if text[text.rfind(")") + 2:].split()[0] != "Z":
            return True
    return False


def _wait_for(condition, timeout: float, what: str):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(0.1)
    raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")


def _start(args, tmp_path, env=None):
    log = open(tmp_path / "run.log", "w")
    proc = subprocess.Popen([sys.executable, "-m", "halftruck", *map(str, args)], cwd=tmp_path,
                            stdout=log, stderr=subprocess.STDOUT, env={**os.environ,
                                                                       **(env or {})},
                            start_new_session=True)
    proc.log_path = tmp_path / "run.log"
    return proc


def _output(proc) -> str:
    return proc.log_path.read_text()


def _workers(proc, n: int) -> list[int]:
    """The run's ``n`` simulation workers (spawned Python children) once they are busy."""
    def busy():
        kids = [k for k in _children(proc.pid) if _is_worker(k)]
        return kids if len(kids) >= n else None
    return _wait_for(busy, 120, f"{n} workers of pid {proc.pid}")


def _is_worker(pid: int) -> bool:
    try:
        cmd = Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return False
    return b"multiprocessing.spawn" in cmd or b"spawn_main" in cmd


# Long enough that it cannot end within the tests' waits (200 000 runs, minutes on one worker),
# and chunks of 50 runs (~50 ms), so that a worker stopped while running most likely holds one.
OPTIMIZE = ["optimize", "--suspension", "nonlinear", "--road", "sine", "--s", "0.15",
            "--mode", "paper", "--population", "100", "--generations", "2000",
            "--stall-generations", "2000", "--workers", "2"]


def test_workers_die_with_their_parent_and_free_the_point_locks(fmu_path, tmp_path):
    from halftruck.storage.files import FolderLock

    out = tmp_path / "sweep"
    proc = _start(["sweep", "--suspension", "linear,nonlinear", "--road", "sine",
                   "--s", "0.1,0.15", "--mode", "paper", "--generations", "2000",
                   "--stall-generations", "2000", "--workers", "2", "--fmu", fmu_path,
                   "--out", out], tmp_path)
    try:
        workers = _workers(proc, 2)
        _wait_for(lambda: list(out.glob("points/*/checkpoint.json")), 120,
                  "a point's first checkpoint")
        proc.kill()  # kill -9: no handler, no cleanup in the parent
        proc.wait(timeout=10)
        _wait_for(lambda: not any(_alive(w) for w in workers), 10,
                  f"workers {workers} to end with their parent")
    finally:
        if proc.poll() is None:
            proc.kill()
    for point in out.glob("points/*"):
        FolderLock(point).check_free()  # an immediate rerun is not "in use by another run"


def _state(pid: int) -> str:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            text = fh.read()
    except OSError:
        return "?"
    return text[text.rfind(")") + 2:].split()[0]


def _stop_while_running(pid: int) -> None:
    """SIGSTOP ``pid`` at a moment it is running, so in the middle of a chunk of runs: an idle
    worker that is stopped holds nothing (the healthy one takes the work) and hangs nothing."""
    deadline = time.monotonic() + 30
    # Running on two looks 2 ms apart: inside a chunk (~50 ms), not the moment it sends one back.
    while time.monotonic() < deadline:
        if _state(pid) == "R":
            time.sleep(0.002)
            if _state(pid) == "R":
                break
        time.sleep(0.0005)
    os.kill(pid, signal.SIGSTOP)


def _stop_a_worker(fmu_path, tmp_path, env=None, signals=()):
    """An optimisation on 2 workers, one of them stopped (SIGSTOP) in the middle of its work
    once the run checkpointed, then ``signals`` to the command a second apart: ``(exit code,
    seconds it took to end, output, workers, run folder)``."""
    out = tmp_path / "opt"
    proc = _start([*OPTIMIZE, "--fmu", fmu_path, "--out", out], tmp_path, env=env)
    try:
        workers = _workers(proc, 2)
        _wait_for(lambda: (out / "checkpoint.json").exists(), 120, "the first checkpoint")
        for attempt in range(3):
            _stop_while_running(workers[0])
            for sig in signals:
                time.sleep(1.0)
                proc.send_signal(sig)
            t0 = time.monotonic()
            try:
                code = proc.wait(timeout=40)
                break
            except subprocess.TimeoutExpired:
                # Stopped between two chunks it held nothing, and the run went on on the
                # other worker (no hang): let it go and stop it again.
                os.kill(workers[0], signal.SIGCONT)
        else:
            raise AssertionError("the run never ended with a stopped worker:\n"
                                 + _output(proc)[-2000:])
        elapsed = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
        for w in _children(proc.pid):
            os.kill(w, signal.SIGKILL)
    return code, elapsed, _output(proc), workers, out


def test_a_stopped_worker_ends_the_run_in_bounded_time_and_keeps_the_checkpoint(fmu_path,
                                                                               tmp_path):
    code, elapsed, text, workers, out = _stop_a_worker(fmu_path, tmp_path,
                                                        env={"HALFTRUCK_STALL_SECONDS": "4"})
    assert code == 2, text[-2000:]
    assert f"simulation worker {workers[0]} is stopped (SIGSTOP or a debugger) for 4 s" in text
    assert "Traceback" not in text and elapsed < 30, (elapsed, text[-2000:])
    assert (out / "checkpoint.json").exists() and not (out / "result.json").exists()
    assert not any(_alive(w) for w in workers)


def test_two_sigterms_end_a_run_whose_worker_is_stopped(fmu_path, tmp_path):
    code, elapsed, text, workers, out = _stop_a_worker(
        fmu_path, tmp_path, signals=(signal.SIGTERM, signal.SIGTERM))
    assert code == 130 and "interrupted" in text, text[-2000:]
    assert elapsed < 15 and "Traceback" not in text
    assert (out / "checkpoint.json").exists()
    assert not any(_alive(w) for w in workers)


# -- Dask ---------------------------------------------------------------------------------------
def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def scheduler(tmp_path):
    port = _free_port()
    log = open(tmp_path / "dask.log", "w")
    proc = subprocess.Popen([str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port",
                             str(port), "--no-dashboard"], stdout=log, stderr=log,
                            start_new_session=True)
    address = f"tcp://127.0.0.1:{port}"
    import distributed

    _wait_for(lambda: _connects(address, distributed), 60, "the scheduler")
    yield address
    os.killpg(proc.pid, signal.SIGTERM)
    try:
        proc.wait(timeout=20)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
    log.close()


def _connects(address, distributed) -> bool:
    try:
        with distributed.Client(address, timeout=5):
            return True
    except (OSError, TimeoutError):
        return False


def test_ctrl_c_while_no_dask_worker_has_joined_ends_at_once(fmu_path, tmp_path, scheduler):
    proc = _start([*OPTIMIZE[:-2], "--scheduler", scheduler, "--fmu", fmu_path,
                   "--out", tmp_path / "opt"], tmp_path)
    time.sleep(6)  # connected, waiting for a worker
    assert proc.poll() is None, _output(proc)
    t0 = time.monotonic()
    proc.send_signal(signal.SIGINT)
    code = proc.wait(timeout=20)
    assert code == 130 and time.monotonic() - t0 < 5, (code, _output(proc)[-2000:])


def test_losing_every_dask_worker_ends_the_run_in_bounded_time(fmu_path, tmp_path, scheduler):
    log = open(tmp_path / "worker.log", "w")
    worker = subprocess.Popen([str(BIN / "dask"), "worker", scheduler, "--no-nanny",
                               "--nthreads", "1", "--no-dashboard"], stdout=log, stderr=log,
                              start_new_session=True)
    out = tmp_path / "opt"
    try:
        proc = _start([*OPTIMIZE[:-2], "--scheduler", scheduler, "--fmu", fmu_path,
                       "--out", out], tmp_path, env={"HALFTRUCK_NO_WORKER_SECONDS": "4"})
        _wait_for(lambda: (out / "checkpoint.json").exists(), 180, "the first checkpoint")
        os.killpg(worker.pid, signal.SIGKILL)
        t0 = time.monotonic()
        code = proc.wait(timeout=90)
        elapsed = time.monotonic() - t0
    finally:
        if worker.poll() is None:
            os.killpg(worker.pid, signal.SIGKILL)
        log.close()
        if proc.poll() is None:
            proc.kill()
    text = _output(proc)
    assert code == 2, text[-2000:]
    assert "the Dask cluster has had no worker for 4 s" in text and "Traceback" not in text
    assert elapsed < 60, elapsed
    assert (out / "checkpoint.json").exists() and not (out / "result.json").exists()


# -- a full disk ----------------------------------------------------------------------------------
FULL_DISK = r"""
set -u
mount -t tmpfs -o size=512k tmpfs "$DISK"
# leave about 24 KB free: the first checkpoint fits, the figure and the record do not
dd if=/dev/zero of="$DISK/filler" bs=1k count=488 2>/dev/null
"$PY" -m halftruck optimize $ARGS --out "$DISK/opt" > "$LOG/first.out" 2> "$LOG/first.err"
echo $? > "$LOG/first.code"
ls -a "$DISK/opt" > "$LOG/first.ls" 2>/dev/null
rm -f "$DISK/filler"
"$PY" -m halftruck optimize $ARGS --out "$DISK/opt" > "$LOG/second.out" 2> "$LOG/second.err"
echo $? > "$LOG/second.code"
ls -a "$DISK/opt" > "$LOG/second.ls"
"""


def test_a_full_disk_is_one_line_and_the_rerun_finishes_whole(fmu_path, tmp_path):
    import shutil

    if shutil.which("unshare") is None:
        pytest.skip("unshare (util-linux) is not installed")
    probe = subprocess.run(["unshare", "-m", "sh", "-c", "mount -t tmpfs tmpfs /mnt"],
                           capture_output=True, text=True)
    if probe.returncode != 0:
        pytest.skip(f"a private tmpfs mount is not permitted here ({probe.stderr.strip()})")
    disk, logs = tmp_path / "disk", tmp_path / "logs"
    disk.mkdir()
    logs.mkdir()
    args = (f"--suspension linear --road sine --s 0.15 --mode paper --population 6 "
            f"--generations 3 --refine-evaluations 8 --workers 1 --fmu {fmu_path}")
    proc = subprocess.run(["unshare", "-m", "sh", "-c", FULL_DISK], capture_output=True,
                          text=True, timeout=600,
                          env={**os.environ, "DISK": str(disk), "LOG": str(logs),
                               "PY": sys.executable, "ARGS": args})
    assert proc.returncode == 0, proc.stderr
    first_err = (logs / "first.err").read_text()
    assert (logs / "first.code").read_text().strip() == "2", first_err
    errors = [line for line in first_err.splitlines() if line.startswith("halftruck: error")]
    assert len(errors) == 1 and "No space left on device" in errors[0], first_err
    assert "Traceback" not in first_err and first_err.strip().endswith(errors[0])
    assert "result.json" not in (logs / "first.ls").read_text().split()
    assert (logs / "second.code").read_text().strip() == "0", (logs / "second.err").read_text()
    second = (logs / "second.ls").read_text().split()
    assert "result.json" in second and "convergence.png" in second
    assert "checkpoint.json" not in second


# -- one stop is enough, however long the run in progress -----------------------------------------
# Runs of 40 000 s of driving (about 20 s of computing each): no safe point comes soon.
LONG_SPEEDS = ["speeds", "--road", "iso:C", "--speed", "30,40", "--duration", "40000",
               "--realizations", "2"]


@pytest.mark.parametrize("sig, workers", [(signal.SIGTERM, 2), (signal.SIGINT, 2),
                                          (signal.SIGTERM, 1)])
def test_one_signal_ends_a_long_study_within_seconds(fmu_path, tmp_path, sig, workers):
    """One SIGTERM or Ctrl-C ends a study whose runs last minutes: its workers are given
    STOP_GRACE, then stopped with the pool; a run in this process (one worker) is abandoned
    by the hard stop, HARD_STOP_AFTER after the signal. No process is left behind."""
    from halftruck.core.interrupt import HARD_STOP_AFTER

    proc = _start([*LONG_SPEEDS, "--workers", workers, "--fmu", fmu_path,
                   "--out", tmp_path / "speeds"], tmp_path)
    _wait_for(lambda: "speeds: " in _output(proc), 120, "the study's start")
    kids = _workers(proc, workers) if workers > 1 else []
    time.sleep(3)  # runs under way
    assert proc.poll() is None, _output(proc)
    t0 = time.monotonic()
    proc.send_signal(sig)
    code = proc.wait(timeout=HARD_STOP_AFTER + 30)
    elapsed = time.monotonic() - t0
    out = _output(proc)
    assert code == 130 and elapsed < HARD_STOP_AFTER + 5, (code, elapsed, out[-1500:])
    assert "halftruck: interrupted" in out and "Traceback" not in out, out[-1500:]
    _wait_for(lambda: not any(_alive(k) for k in kids), 10, "the workers to end")
    assert not (tmp_path / "speeds" / "speeds.json").exists()


def _listening(port: int) -> bool:
    with socket.socket() as s:
        return s.connect_ex(("127.0.0.1", port)) == 0


def test_a_scheduler_that_is_not_dask_is_refused_in_bounded_time(fmu_path, tmp_path):
    """A plain HTTP server at --scheduler hung the command without a word, deaf to SIGTERM:
    now one line names the address within the handshake's bound."""
    port = _free_port()
    server = subprocess.Popen([sys.executable, "-m", "http.server", str(port), "--bind",
                               "127.0.0.1"], stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        _wait_for(lambda: _listening(port), 30, "the HTTP server")
        address = f"tcp://127.0.0.1:{port}"
        proc = _start(["speeds", "--road", "iso:C", "--speed", "50", "--realizations", "2",
                       "--scheduler", address, "--fmu", fmu_path, "--out",
                       tmp_path / "speeds"], tmp_path)
        code = proc.wait(timeout=60)
        out = _output(proc)
        errors = [line for line in out.splitlines() if line.startswith("halftruck: error")]
        assert code == 2 and len(errors) == 1, out
        assert address in errors[0] and "no Dask scheduler answered" in errors[0], out
        assert "Traceback" not in out
    finally:
        os.killpg(server.pid, signal.SIGKILL)
        server.wait(timeout=10)
