"""The executors' job machinery (no FMU): order, relayed stops, failures, stand-ins."""

import threading
import time
from concurrent.futures import ThreadPoolExecutor

import pytest

from halftruck.core import interrupt
from halftruck.execution.executors import gather_tasks, map_tasks, run_task

from analytic import AnalyticExecutor


#: What a worker polls (a pool's shared event, Dask's distributed.Event): set by request_stop.
_WORKER_STOP = threading.Event()


class _Local:
    """A worker-side executor stand-in that counts simulated seconds."""

    def __init__(self):
        self.sim_seconds = 0.0


def _job(local, item, log):
    delay, fail = item
    log(f"job {delay}")
    end = time.monotonic() + delay
    while time.monotonic() < end:  # a stop request ends the job early, as optimize does
        if _WORKER_STOP.is_set():
            raise KeyboardInterrupt
        time.sleep(0.005)
    if fail:
        raise ValueError(f"job {delay} failed")
    local.sim_seconds += delay
    return delay * 10


def _run(items, workers=2, stop_after=None):
    stops = []
    seconds = []
    done = []

    def request_stop():
        stops.append(1)
        _WORKER_STOP.set()

    pool = ThreadPoolExecutor(workers)
    try:
        futures = [pool.submit(run_task, _job, _Local(), item) for item in items]
        if stop_after is not None:  # the coordinating process's Ctrl-C
            threading.Timer(stop_after, interrupt.STOP.set).start()
        return gather_tasks(futures, lambda f: f.result(), request_stop,
                            lambda i, r, lines: done.append((i, r, lines)), seconds.append,
                            poll=0.01), stops, seconds, done
    finally:
        pool.shutdown(wait=True)
        interrupt.STOP.clear()
        _WORKER_STOP.clear()


def test_jobs_come_back_in_their_order_with_their_lines_and_seconds():
    results, stops, seconds, done = _run([(0.05, False), (0.01, False), (0.03, False)])
    assert results == [0.5, 0.1, 0.3]
    assert not stops
    assert sorted(seconds) == pytest.approx([0.01, 0.03, 0.05])
    assert sorted((i, r, lines) for i, r, lines in done) == [
        (0, 0.5, ["job 0.05"]), (1, 0.1, ["job 0.01"]), (2, 0.3, ["job 0.03"])]


def test_a_failing_job_stops_the_others_and_its_error_is_raised():
    t0 = time.monotonic()
    with pytest.raises(ValueError, match="job 0.05 failed"):
        _run([(0.05, True), (5.0, False), (5.0, False)])
    assert time.monotonic() - t0 < 2.0  # the running job was stopped, the queued one never ran


def test_a_stop_request_reaches_running_jobs_and_ends_with_keyboard_interrupt():
    t0 = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        _run([(5.0, False), (5.0, False), (5.0, False)], stop_after=0.1)
    assert time.monotonic() - t0 < 2.0  # the running jobs ended at once, the queued never ran


def test_a_stand_in_without_map_tasks_runs_the_jobs_here_in_order():
    ex = AnalyticExecutor(lambda p: ({"road_damage": 1.0}, ""))
    lines = []

    def job(local, item, log):
        log(f"item {item}")
        return local.map_runs([{}] * item, 1.0)

    out = map_tasks(ex, job, [1, 3], log=lines.append)
    assert [len(o) for o in out] == [1, 3] and ex.calls == 4
    assert lines == ["item 1", "item 3"]


def test_spawned_workers_run_numerics_on_one_thread_unless_the_user_chose(tmp_path):
    """A pool starts one worker per core; BLAS threads of their own then wait for cores the
    other workers hold (a spectral evaluation 16 x slower on 2 cores). A process that imported
    halftruck, and the workers it spawns, see one thread per library, and a user's own count
    stands (a fresh interpreter: this one imported halftruck long ago)."""
    import json
    import os
    import subprocess
    import sys

    script = tmp_path / "spawn_one.py"
    script.write_text(
        "import json, multiprocessing, os\n"
        "from concurrent.futures import ProcessPoolExecutor\n"
        "import halftruck\n"
        "def counts():\n"
        "    return {n: os.environ.get(n) for n in halftruck.NUMERIC_THREAD_VARIABLES}\n"
        "if __name__ == '__main__':\n"
        "    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context('spawn')) as p:\n"
        "        print(json.dumps(p.submit(counts).result()))\n")
    env = {k: v for k, v in os.environ.items()
           if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")}
    env["MKL_NUM_THREADS"] = "3"
    out = subprocess.run([sys.executable, str(script)], env=env, capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout) == {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1",
                                      "MKL_NUM_THREADS": "3"}