"""Where simulations run: in this process, or in a pool of worker processes.

An executor takes a batch of FMU parameter dicts and returns, in order, one outcome per dict:
``(indices, "")`` on success or ``(None, reason)`` when the FMU reported an error. Each worker
holds one FMU instance for its whole life and resets it between candidates (pythonfmu leaks when
re-instantiated). Anything with the same ``map_runs`` method (a Dask or Ray client wrapper, say)
can be plugged in.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
from pathlib import Path
from typing import Protocol

Outcome = tuple  # (dict | None, str)


class Executor(Protocol):
    def map_runs(self, runs: list[dict], stop_time: float) -> list[Outcome]:
        """Simulate each parameter dict for ``stop_time`` seconds; return outcomes in order."""

    def close(self) -> None:
        """Release workers and FMU instances."""


def _run_one(runner, params: dict, stop_time: float) -> Outcome:
    from .fmu_runner import FmuRunError

    try:
        return runner.run(params, stop_time).indices, ""
    except FmuRunError as exc:
        return None, str(exc)


class SerialExecutor:
    """Runs every simulation in this process on one FMU instance."""

    workers = 1

    def __init__(self, fmu_path: Path, cache_dir=None):
        from .fmu_runner import FmuRunner

        self.runner = FmuRunner(fmu_path, instance_name="serial", cache_dir=cache_dir)

    def map_runs(self, runs, stop_time):
        return [_run_one(self.runner, p, stop_time) for p in runs]

    def close(self):
        self.runner.close()


_worker_runner = None


def _worker_init(fmu_path: str, cache_dir):
    # The parent handles Ctrl-C and SIGTERM; a worker must not die half-way through a batch
    # and leave the parent waiting.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    global _worker_runner
    from .fmu_runner import FmuRunner

    _worker_runner = FmuRunner(fmu_path, instance_name=f"worker{os.getpid()}",
                               cache_dir=cache_dir)


def _worker_batch(args):
    runs, stop_time = args
    return [_run_one(_worker_runner, p, stop_time) for p in runs]


class ProcessExecutor:
    """A pool of worker processes, one FMU instance each.

    Workers are started with ``spawn``: the FMU embeds the host's Python, and forking a process
    that has loaded it is not safe. A batch is split into one contiguous chunk per worker, so a
    generation costs one round trip per worker.
    """

    def __init__(self, fmu_path: Path, workers: int | None = None, cache_dir=None):
        self.workers = max(1, workers or os.cpu_count() or 1)
        from .fmu_runner import extract_cached

        extract_cached(fmu_path, cache_dir)  # once here, not raced by every worker
        ctx = mp.get_context("spawn")
        self.pool = ctx.Pool(self.workers, initializer=_worker_init,
                             initargs=(str(fmu_path), cache_dir))

    def map_runs(self, runs, stop_time):
        if not runs:
            return []
        n = min(self.workers, len(runs))
        size = -(-len(runs) // n)
        chunks = [(runs[i:i + size], stop_time) for i in range(0, len(runs), size)]
        out = []
        for part in self.pool.map(_worker_batch, chunks):
            out.extend(part)
        return out

    def close(self):
        self.pool.terminate()
        self.pool.join()


def make_executor(fmu_path: Path, workers: int, cache_dir=None) -> Executor:
    """``workers <= 1``: serial; otherwise a process pool of that size."""
    if workers <= 1:
        return SerialExecutor(fmu_path, cache_dir)
    return ProcessExecutor(fmu_path, workers, cache_dir)
