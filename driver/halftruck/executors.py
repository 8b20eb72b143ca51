"""Where simulations run: in this process, or in a pool of worker processes.

An executor takes a batch of FMU parameter dicts and returns, in order, one outcome per dict:
``(indices, "")`` on success or ``(None, reason)`` when the FMU reported an error
(:meth:`Executor.map_runs`); :meth:`Executor.map_traces` does the same for runs whose time
series are wanted (``({"time", "series", "indices"}, "")``). It names
the model it runs (``model_id``: the FMU's SHA-256), which is part of every run's identity.
Each worker holds one FMU instance for its whole life and resets it between candidates.
Anything with the same two methods and attribute (a Dask client wrapper, say) can be plugged in.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Protocol

Outcome = tuple  # (dict | None, str)


class ExecutorError(RuntimeError):
    """The executor cannot run simulations (a worker died or could not start)."""


class Executor(Protocol):
    model_id: str  #: SHA-256 of the FMU the simulations run on

    def map_runs(self, runs: list[dict], stop_time: float) -> list[Outcome]:
        """Simulate each parameter dict for ``stop_time`` seconds; return outcomes in order."""

    def map_traces(self, jobs: list[tuple[dict, float]], interval: float,
                   outputs: tuple) -> list[Outcome]:
        """Simulate each ``(params, stop_time)`` sampling ``outputs`` every ``interval`` [s]."""

    def close(self) -> None:
        """Release workers and FMU instances."""


def _run_one(runner, params: dict, stop_time: float) -> Outcome:
    from .fmu_runner import FmuRunError

    try:
        return runner.run(params, stop_time, outputs=()).indices, ""
    except FmuRunError as exc:
        return None, str(exc)


def _trace_one(runner, params: dict, stop_time: float, interval: float, outputs) -> Outcome:
    from .fmu_runner import FmuRunError

    try:
        run = runner.run(params, stop_time, output_interval=interval, outputs=outputs)
    except FmuRunError as exc:
        return None, str(exc)
    return {"time": run.time, "series": run.series, "indices": run.indices}, ""


class SerialExecutor:
    """Runs every simulation in this process on one FMU instance."""

    workers = 1

    def __init__(self, fmu_path: Path, cache_dir=None):
        from .fmu_runner import FmuRunner

        self.runner = FmuRunner(fmu_path, instance_name="serial", cache_dir=cache_dir)
        self.model_id = self.runner.sha256

    def map_runs(self, runs, stop_time):
        return [_run_one(self.runner, p, stop_time) for p in runs]

    def map_traces(self, jobs, interval, outputs):
        return [_trace_one(self.runner, p, t, interval, outputs) for p, t in jobs]

    def close(self):
        self.runner.close()


_worker_runner = None
_worker_failure = ""


def _worker_init(fmu_path: str, cache_dir):
    # The parent handles Ctrl-C and SIGTERM; a worker must not die half-way through a batch.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    global _worker_runner, _worker_failure
    from .fmu_runner import FmuRunner

    try:
        _worker_runner = FmuRunner(fmu_path, instance_name=f"worker{os.getpid()}",
                                   cache_dir=cache_dir)
    except BaseException as exc:  # reported with the first batch, not as a stderr traceback
        _worker_failure = f"{type(exc).__name__}: {exc}"


def _worker_ready(_=None) -> str:
    return _worker_failure


def _worker():
    """This worker's FMU runner; :class:`ExecutorError` when it could not start."""
    if _worker_runner is None:
        raise ExecutorError(f"a simulation worker could not start: {_worker_failure}")
    return _worker_runner


def _worker_batch(args):
    runs, stop_time = args
    runner = _worker()
    return [_run_one(runner, p, stop_time) for p in runs]


def _worker_traces(args):
    jobs, interval, outputs = args
    runner = _worker()
    return [_trace_one(runner, p, t, interval, outputs) for p, t in jobs]


class ProcessExecutor:
    """A pool of worker processes, one FMU instance each.

    Workers are started with ``spawn``: the FMU embeds the host's Python, and forking a process
    that has loaded it is not safe. A batch is split into one contiguous chunk per worker, so a
    generation costs one round trip per worker. A worker that dies (killed, crashed) breaks the
    pool: the batch ends with :class:`ExecutorError` at once instead of waiting forever.
    """

    def __init__(self, fmu_path: Path, workers: int | None = None, cache_dir=None):
        from .fmu_runner import extract_cached, fmu_sha256

        self.workers = max(1, workers or os.cpu_count() or 1)
        self.model_id = fmu_sha256(fmu_path)
        try:
            extract_cached(fmu_path, cache_dir, self.model_id)  # once, not raced by workers
        except OSError as exc:
            raise ExecutorError(f"cannot extract {Path(fmu_path).name} into the cache "
                                f"{cache_dir or 'folder'}: {exc.strerror or exc}") from None
        self.pool = ProcessPoolExecutor(self.workers, mp_context=mp.get_context("spawn"),
                                        initializer=_worker_init,
                                        initargs=(str(fmu_path), cache_dir))
        # Start every worker now, so that an FMU that cannot run fails here with its reason.
        failures = {f for f in self._gather([(_worker_ready, None)] * self.workers) if f}
        if failures:
            self.close()
            raise ExecutorError(f"simulation workers could not start: {'; '.join(failures)}")

    def _gather(self, calls):
        try:
            futures = [self.pool.submit(fn, arg) for fn, arg in calls]
            return [f.result() for f in futures]
        except BrokenProcessPool:
            self.close()
            raise ExecutorError("a simulation worker died (killed or crashed); the batch was "
                                "not finished") from None

    def _chunked(self, fn, items: list, *extra) -> list:
        """``fn`` over one contiguous chunk of ``items`` per worker; results in order."""
        if not items:
            return []
        n = min(self.workers, len(items))
        size = -(-len(items) // n)
        chunks = [(items[i:i + size], *extra) for i in range(0, len(items), size)]
        out = []
        for part in self._gather([(fn, c) for c in chunks]):
            out.extend(part)
        return out

    def map_runs(self, runs, stop_time):
        return self._chunked(_worker_batch, runs, stop_time)

    def map_traces(self, jobs, interval, outputs):
        return self._chunked(_worker_traces, jobs, interval, tuple(outputs))

    def close(self):
        pool, self.pool = getattr(self, "pool", None), None
        if pool is None:
            return
        procs = list((pool._processes or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for p in procs:  # no orphans: a worker in the middle of a run is stopped too
            if p.is_alive():
                p.terminate()
        for p in procs:
            p.join(timeout=5)


def make_executor(fmu_path: Path, workers: int, cache_dir=None) -> Executor:
    """``workers <= 1``: serial; otherwise a process pool of that size."""
    if workers <= 1:
        return SerialExecutor(fmu_path, cache_dir)
    return ProcessExecutor(fmu_path, workers, cache_dir)
