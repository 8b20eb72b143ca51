"""Where simulations run: in this process, in a pool of worker processes, or on a Dask cluster.

An executor takes a batch of FMU parameter dicts and returns, in order, one outcome per dict:
``(indices, "")`` on success or ``(None, reason)`` when the parameters made the model diverge
(:meth:`Executor.map_runs`); any other failure is raised; :meth:`Executor.map_traces` does the same for runs whose time
series are wanted (``({"time", "series", "indices"}, "")``). :meth:`Executor.map_tasks` runs
whole independent jobs (one sweep point's optimisation, say) on the workers, each job simulating
in its worker's own process through a :class:`LocalExecutor`: no batch crosses a process
boundary and no worker waits for the coordinating process between generations.

An executor names the model it runs (``model_id``: the FMU's SHA-256), which is part of every
run's identity. Each worker holds one FMU instance for its whole life and resets it between
candidates. The Dask executor lives in :mod:`halftruck.execution.dask_executor`.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Callable, Protocol

from halftruck.core import interrupt
from halftruck.core.errors import HalftruckError

Outcome = tuple  # (dict | None, str)


class ExecutorError(HalftruckError, RuntimeError):
    """The executor cannot run simulations (a worker died or could not start)."""


class Executor(Protocol):
    """Where simulations run. Every executor, test doubles included, implements all of it."""

    model_id: str  #: SHA-256 of the FMU the simulations run on
    workers: int  #: simulations that run at the same time
    #: Whether jobs run in this process (they may then draw progress bars and log as they go).
    in_process: bool
    #: Whether it simulates time series (:meth:`map_traces`). False only for a stand-in without
    #: an FMU (closed-form indices in the fast tests): analyses of traces (Annex II) are then
    #: left out, not failed.
    runs_traces: bool
    #: Seconds spent in simulations so far, summed over workers (benchmarks compare wall time
    #: with it).
    sim_seconds: float

    def map_runs(self, runs: list[dict], stop_time: float) -> list[Outcome]:
        """Simulate each parameter dict for ``stop_time`` seconds; return outcomes in order."""

    def map_traces(self, jobs: list[tuple[dict, float]], interval: float,
                   outputs: tuple) -> list[Outcome]:
        """Simulate each ``(params, stop_time)`` sampling ``outputs`` every ``interval`` [s]."""

    def map_tasks(self, fn: Callable, items: list, on_done: Callable | None = None,
                  log: Callable | None = None, folder: Path | None = None) -> list:
        """``fn(local_executor, item, job_log)`` for each item on the workers; results in order.

        ``fn`` must be a module-level function (it is pickled to the workers). A job's lines
        go to ``log`` as they come when it runs in this process, else they are collected and
        ``on_done(index, result, lines)`` receives them when the job ends. ``folder`` is where
        the jobs write (a cluster whose workers do not see it runs them here). Jobs are
        independent and deterministic, so where they run never changes their results.
        """

    def close(self) -> None:
        """Release workers and FMU instances."""


def run_one(runner, params: dict, stop_time: float) -> Outcome:
    """One run's indices (no time series), or its failure when the parameters made the model
    diverge; any other failure is raised (:class:`~halftruck.fmu.runner.FmuRunError`): it is
    no property of the parameters, and a study must stop on it, not rank designs by it."""
    from halftruck.fmu.runner import FmuRunError

    try:
        indices = runner.run(params, stop_time, outputs=()).indices
    except FmuRunError as exc:
        if not exc.diverged:
            raise
        return None, str(exc)
    if params.get("twin"):
        # The twin's exact stationary figures, computed here, on the worker, beside its run
        # (the reference's own linearisation; cached per process): a study's designs then
        # cost the driver no spectral integrals of its own.
        from halftruck.model.realizations import with_twin_expectations

        indices = with_twin_expectations(indices, params)
    return indices, ""


def trace_one(runner, params: dict, stop_time: float, interval: float, outputs) -> Outcome:
    """One run sampled every ``interval`` [s], or its divergence (as :func:`run_one`)."""
    from halftruck.fmu.runner import FmuRunError

    try:
        run = runner.run(params, stop_time, output_interval=interval, outputs=outputs)
    except FmuRunError as exc:
        if not exc.diverged:
            raise
        return None, str(exc)
    return {"time": run.time, "series": run.series, "indices": run.indices}, ""


class LocalExecutor:
    """Simulations in this process on a runner it does not own (a worker's, or its own)."""

    workers = 1
    in_process = True  #: jobs run here, so they may draw progress bars and log as they go
    runs_traces = True

    def __init__(self, runner, model_id: str):
        self.runner = runner
        self.model_id = model_id
        #: Seconds spent in simulations (FMU runs) so far: what a study would cost with no
        #: coordination at all (benchmarks compare wall time with it).
        self.sim_seconds = 0.0

    def map_runs(self, runs, stop_time):
        t0 = time.perf_counter()
        out = [run_one(self.runner, p, stop_time) for p in runs]
        self.sim_seconds += time.perf_counter() - t0
        return out

    def map_traces(self, jobs, interval, outputs):
        t0 = time.perf_counter()
        out = [trace_one(self.runner, p, t, interval, outputs) for p, t in jobs]
        self.sim_seconds += time.perf_counter() - t0
        return out

    def map_tasks(self, fn, items, on_done=None, log=None, folder=None):
        return serial_tasks(self, fn, items, on_done, log)

    def close(self):
        pass


def serial_tasks(executor, fn, items, on_done=None, log=None) -> list:
    """The jobs one after another in this process, on ``executor``; their lines go to ``log``
    as they come (``on_done`` gets none)."""
    out = []
    for i, item in enumerate(items):
        interrupt.check()
        out.append(fn(executor, item, log or _discard))
        if on_done is not None:
            on_done(i, out[-1], [])
    return out


def map_tasks(executor, fn, items, on_done=None, log=None, folder=None, cost=None) -> list:
    """:meth:`Executor.map_tasks` of ``executor`` with the studies' ordering: the one entry
    point of the studies.

    Results, and the index ``on_done(index, result)`` gets when a job ends, are in the order
    of ``items``. A job's lines reach ``log`` as they come (in this process) or when it ends
    (on a worker). ``cost(item)``: on workers, the costliest jobs start first, so that the last
    to finish are short and no worker idles long at the end (jobs in this process keep their
    order, and so do their lines).
    """
    order = list(range(len(items)))
    if cost is not None and not executor.in_process:
        order.sort(key=lambda i: -cost(items[i]))

    def done(j, result, lines):
        for line in lines if log is not None else ():
            log(line)
        if on_done is not None:
            on_done(order[j], result)

    run = [items[i] for i in order]
    ran = executor.map_tasks(fn, run, done, log, folder)
    results = [None] * len(items)
    for i, result in zip(order, ran):
        results[i] = result
    return results


def _discard(msg: str) -> None:
    pass


def runs_job(executor, item, log) -> list:
    """A job of one batch ``(runs, stop_time)``: :meth:`Executor.map_runs` where it runs. It
    lives here, not with its caller, so that a worker unpickling it imports nothing new."""
    runs, stop_time = item
    return executor.map_runs(runs, stop_time)


class SerialExecutor(LocalExecutor):
    """Runs every simulation in this process on one FMU instance."""

    def __init__(self, fmu_path: Path, cache_dir=None):
        from halftruck.fmu.runner import FmuRunner

        runner = FmuRunner(fmu_path, instance_name="serial", cache_dir=cache_dir)
        super().__init__(runner, runner.sha256)

    def close(self):
        self.runner.close()


def timed(local: LocalExecutor, method: str, *args) -> tuple:
    """``local.<method>(*args)`` in a worker and the seconds it simulated: ``(result, s)``."""
    before = local.sim_seconds
    out = getattr(local, method)(*args)
    return out, local.sim_seconds - before


def chunks(items: list, workers: int) -> list[list]:
    """One contiguous chunk of ``items`` per worker (fewer when there are fewer items): a batch
    costs one round trip per worker, and joining the chunks gives the batch's order back."""
    if not items:
        return []
    size = -(-len(items) // min(workers, len(items)))
    return [items[i:i + size] for i in range(0, len(items), size)]


def run_task(fn, local, item) -> tuple:
    """``fn(local, item, log)`` in a worker: ``(status, value, lines, sim_seconds)`` with
    status ``"ok"`` (value: the result), ``"stopped"`` (a stop was requested) or ``"error"``
    (value: the exception), and the job's seconds of simulation."""
    lines: list[str] = []
    before = local.sim_seconds
    try:
        status, value = "ok", fn(local, item, lines.append)
    except KeyboardInterrupt:
        status, value = "stopped", None
    except Exception as exc:  # noqa: BLE001 - carried to the coordinating process and raised
        status, value = "error", exc
    return status, value, lines, local.sim_seconds - before


def _wait_some(pending: set, timeout: float):
    return wait(pending, timeout=timeout, return_when=FIRST_COMPLETED)


def gather_tasks(futures: list, result_of: Callable, request_stop: Callable,
                 on_done: Callable | None, account: Callable, poll: float = 0.2,
                 wait_some: Callable = _wait_some, cancel_queued: bool = True,
                 watch: Callable | None = None) -> list:
    """Wait for job futures; relay a local stop request to the workers; results in order.

    ``result_of(future)`` gives :func:`run_task`'s tuple; ``account(seconds)`` receives each
    job's simulation time; ``wait_some(pending, timeout)`` returns ``(done, pending)`` (the
    futures' own library's wait). ``cancel_queued``: on a stop, cancel the jobs not started
    (else they start, see the stop and end at once: Dask's cancellation is asynchronous).
    ``watch()``, called at every poll, raises when the workers can no longer finish (a stopped
    worker, a cluster without workers): the wait is bounded.

    The first failing job stops the others (they checkpoint) and its exception is raised once
    all ended; a stop request ends with KeyboardInterrupt the same way. Jobs still running
    :data:`STOP_GRACE` seconds after the stop are abandoned (KeyboardInterrupt; the caller's
    executor stops their workers): a job can be a day of driving.
    """
    index = {f: i for i, f in enumerate(futures)}
    results: list = [None] * len(futures)
    pending = set(futures)
    error = None
    stopped = False
    stop_since = None

    def stop_all():
        request_stop()
        if cancel_queued:
            for f in pending:  # jobs not started yet never start
                f.cancel()

    while pending:
        done, pending = wait_some(pending, poll)
        if pending and watch is not None:
            watch()
        if interrupt.STOP.is_set() and not stopped:
            stopped = True
            stop_all()
        if stopped or error is not None:
            stop_since = stop_since or time.monotonic()
            if pending and time.monotonic() - stop_since > STOP_GRACE:
                raise error if error is not None else KeyboardInterrupt()
        for f in sorted(done, key=index.get):
            if f.cancelled():
                continue
            status, value, lines, seconds = result_of(f)
            account(seconds)
            if status == "ok":
                results[index[f]] = value
                if on_done is not None:
                    on_done(index[f], value, lines)
                continue
            if status == "stopped":
                stopped = True
            elif error is None:
                error = value
            stop_all()
    if error is not None:
        raise error
    if stopped:
        raise KeyboardInterrupt
    return results


#: How often a worker looks whether its parent is still there [s] (besides PR_SET_PDEATHSIG).
PARENT_POLL = 1.0


def die_with_parent(parent_pid: int, pdeathsig: bool = True) -> None:
    """End this process as soon as ``parent_pid`` is no longer its parent.

    A worker whose parent was killed (kill -9) would otherwise live on, holding its memory
    and, through the jobs it runs, a run folder's lock. Linux's ``PR_SET_PDEATHSIG`` kills it
    with its parent at once (``pdeathsig``: only when the parent's spawning thread lives as
    long as the parent, as the main thread does); a watchdog thread that polls ``getppid``
    covers the parent dying before the call, and other systems.
    """
    if pdeathsig:
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, signal.SIGKILL, 0, 0, 0)  # 1: PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent_pid:
        os._exit(1)

    def watch():
        while True:
            time.sleep(PARENT_POLL)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch, name="halftruck-parent-watch", daemon=True).start()


_worker_local: LocalExecutor | None = None
_worker_failure = ""

def _worker_init(fmu_path: str, cache_dir, stop_event, parent_pid: int, pdeathsig: bool):
    # The parent handles Ctrl-C and SIGTERM and relays a stop through ``stop_event``; a worker
    # must not die half-way through a batch.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    die_with_parent(parent_pid, pdeathsig)
    global _worker_local, _worker_failure
    interrupt.STOP = stop_event
    from halftruck.fmu.runner import FmuRunner

    try:
        runner = FmuRunner(fmu_path, instance_name=f"worker{os.getpid()}", cache_dir=cache_dir)
        _worker_local = LocalExecutor(runner, runner.sha256)
    except BaseException as exc:  # reported with the first batch, not as a stderr traceback
        _worker_failure = f"{type(exc).__name__}: {exc}"


def _worker_ready(_=None) -> str:
    return _worker_failure


def _worker() -> LocalExecutor:
    """This worker's executor; :class:`ExecutorError` when it could not start."""
    if _worker_local is None:
        raise ExecutorError(f"a simulation worker could not start: {_worker_failure}")
    return _worker_local


def _worker_batch(args):
    return timed(_worker(), "map_runs", *args)


def _worker_traces(args):
    return timed(_worker(), "map_traces", *args)


def _worker_task(args):
    fn, item = args
    return run_task(fn, _worker(), item)


def env_seconds(name: str, default: float) -> float:
    """Seconds from the environment variable ``name`` (a finite number > 0), else ``default``."""
    text = os.environ.get(name)
    if text is None:
        return default
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not (value > 0 and value != float("inf")):
        raise ExecutorError(f"{name}={text!r} must be a number of seconds > 0")
    return value


#: Seconds the workers of a batch may use no CPU at all (a worker stopped by SIGSTOP or a
#: debugger, a deadlock) before the batch is abandoned with an ExecutorError; a simulation
#: always computes, so a minute of nothing is no slow run. ``HALFTRUCK_STALL_SECONDS`` sets it.
STALL_SECONDS = 60.0
#: Seconds jobs under way may take to finish after a stop request (its one home: interrupt).
STOP_GRACE = interrupt.STOP_GRACE


def _proc_stat(pid: int) -> tuple[str, int] | None:
    """(state letter, utime + stime in ticks) of process ``pid`` from /proc; None elsewhere."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            text = fh.read().decode("ascii", "replace")
    except OSError:
        return None
    fields = text[text.rfind(")") + 2:].split()  # after "pid (comm) "
    return fields[0], int(fields[11]) + int(fields[12])


class StallWatch:
    """Raises :class:`ExecutorError` when worker processes stop making progress.

    ``pids()`` gives the workers' process ids. Progress is their summed CPU time; when it has
    not moved for :data:`STALL_SECONDS`, the message names a stopped worker if there is one.
    """

    def __init__(self, pids: Callable[[], list], seconds: float | None = None):
        self.pids = pids
        self.seconds = (env_seconds("HALFTRUCK_STALL_SECONDS", STALL_SECONDS) if seconds is None
                        else seconds)
        self._cpu = None
        self._since = time.monotonic()

    def __call__(self) -> None:
        stats = {pid: _proc_stat(pid) for pid in self.pids()}
        stats = {pid: st for pid, st in stats.items() if st is not None}
        if not stats:
            return
        cpu = sum(st[1] for st in stats.values())
        now = time.monotonic()
        if cpu != self._cpu:
            self._cpu, self._since = cpu, now
            return
        if now - self._since < self.seconds:
            return
        stopped = sorted(pid for pid, st in stats.items() if st[0] in "Tt")
        why = (f"simulation worker {stopped[0]} is stopped (SIGSTOP or a debugger)" if stopped
               else "the simulation workers used no CPU")
        raise ExecutorError(f"{why} for {self.seconds:g} s; the work under way was abandoned "
                            f"(what finished is kept: run the command again to resume)")


def _all_done(futures: list, timeout: float) -> bool:
    return not wait(futures, timeout=timeout)[1]


def wait_batch(futures: list, watch: Callable | None, poll: float = 0.2,
               all_done: Callable = _all_done) -> None:
    """Wait for every future of a batch, boundedly: ``watch()`` raises for stalled workers,
    and a stop request (Ctrl-C, SIGTERM) ends the wait after :data:`STOP_GRACE` with
    KeyboardInterrupt (a second signal at once: the handler raises). ``all_done(futures,
    timeout)`` is the futures' own library's wait (True once every one is done)."""
    stop_since = None
    while not all_done(futures, poll):
        if watch is not None:
            watch()
        if interrupt.STOP.is_set():
            stop_since = stop_since or time.monotonic()
            if time.monotonic() - stop_since > STOP_GRACE:
                raise KeyboardInterrupt


class ProcessExecutor:
    """A pool of worker processes, one FMU instance each.

    Workers are started with ``spawn``: the FMU embeds the host's Python, and forking a process
    that has loaded it is not safe. A batch is split into one contiguous chunk per worker, so a
    generation costs one round trip per worker; :meth:`map_tasks` sends whole jobs instead. A
    worker that dies (killed, crashed) breaks the pool: the call ends with
    :class:`ExecutorError` at once instead of waiting forever.
    """

    in_process = False
    runs_traces = True

    def __init__(self, fmu_path: Path, workers: int | None = None, cache_dir=None):
        from halftruck.fmu.runner import extract_cached, fmu_sha256

        self.workers = max(1, workers or os.cpu_count() or 1)
        self.model_id = fmu_sha256(fmu_path)
        self.sim_seconds = 0.0  # summed over the workers (see LocalExecutor.sim_seconds)
        try:
            extract_cached(fmu_path, cache_dir, self.model_id)  # once, not raced by workers
        except OSError as exc:
            raise ExecutorError(f"cannot extract {Path(fmu_path).name} into the cache "
                                f"{cache_dir or 'folder'}: {exc.strerror or exc}") from None
        context = mp.get_context("spawn")
        self._stop = context.Event()
        # The workers are spawned by the thread that first submits, this one (see
        # die_with_parent: PR_SET_PDEATHSIG fires when that thread ends).
        main = threading.current_thread() is threading.main_thread()
        self.pool = ProcessPoolExecutor(self.workers, mp_context=context,
                                        initializer=_worker_init,
                                        initargs=(str(fmu_path), cache_dir, self._stop,
                                                  os.getpid(), main))
        # Start every worker now, so that an FMU that cannot run fails here with its reason.
        failures = {f for f in self._gather([(_worker_ready, None)] * self.workers) if f}
        if failures:
            self.close()
            raise ExecutorError(f"simulation workers could not start: {'; '.join(failures)}")

    def _broken(self):
        self.close()
        return ExecutorError("a simulation worker died (killed or crashed); the batch was not "
                             "finished")

    def _pids(self) -> list[int]:
        pool = self.pool
        return list((pool._processes or {}).keys()) if pool is not None else []

    def _gather(self, calls):
        try:
            futures = [self.pool.submit(fn, arg) for fn, arg in calls]
            wait_batch(futures, StallWatch(self._pids))
            return [f.result() for f in futures]
        except BrokenProcessPool:
            raise self._broken() from None
        except (ExecutorError, KeyboardInterrupt):
            self.close()  # a stalled or abandoned batch: its workers go with it
            raise

    def _chunked(self, fn, items: list, *extra) -> list:
        """``fn`` over one contiguous chunk of ``items`` per worker; results in order."""
        out = []
        for part, seconds in self._gather([(fn, (c, *extra))
                                           for c in chunks(items, self.workers)]):
            out.extend(part)
            self.sim_seconds += seconds
        return out

    def map_runs(self, runs, stop_time):
        return self._chunked(_worker_batch, runs, stop_time)

    def map_traces(self, jobs, interval, outputs):
        return self._chunked(_worker_traces, jobs, interval, tuple(outputs))

    def map_tasks(self, fn, items, on_done=None, log=None, folder=None):
        self._stop.clear()

        def result_of(future):
            try:
                return future.result()
            except BrokenProcessPool:
                raise self._broken() from None

        try:
            futures = [self.pool.submit(_worker_task, (fn, item)) for item in items]
        except BrokenProcessPool:
            raise self._broken() from None
        try:
            return gather_tasks(futures, result_of, self._stop.set, on_done, self._account,
                                watch=StallWatch(self._pids))
        except ExecutorError:
            self.close()
            raise
        finally:
            self._stop.clear()

    def _account(self, seconds: float) -> None:
        self.sim_seconds += seconds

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
            p.join(timeout=2)
        for p in procs:  # SIGTERM waits while a process is stopped (SIGSTOP); SIGKILL does not
            if p.is_alive():
                p.kill()
                p.join(timeout=5)
