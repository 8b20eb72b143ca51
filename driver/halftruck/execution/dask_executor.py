"""Simulations on a Dask cluster (``--executor dask``): an embedded ``LocalCluster`` or an
existing cluster reached through its scheduler's address.

* **One FMU per worker.** :class:`FmuWorkerPlugin` carries the FMU's bytes from the client to
  every worker (also to workers that join later, or that a nanny restarts), writes them into
  the worker's local directory and holds one :class:`~halftruck.fmu.runner.FmuRunner` for the
  worker's life. Workers need the installed ``halftruck`` package (and its dependencies), not
  the repository, the FMU file or a shared file system.
* **Same results as serial.** A batch is cut into one contiguous chunk per worker thread and
  gathered in order; every chunk is a pure function of its parameters, so where (and how
  often) it runs never changes the outcome.
* **Lost workers.** When a worker dies mid-batch the scheduler runs its chunk again on another
  worker (up to ``distributed.scheduler.allowed-failures`` times, 3 by default); only when
  that is exhausted does the batch end with :class:`~halftruck.execution.executors.ExecutorError`.
* **Jobs** (:meth:`DaskExecutor.map_tasks`, one sweep point's optimisation, say) run on a
  worker against its FMU, writing their run folders there: they need the output folder on a
  file system the workers share (always so for the embedded cluster). On a cluster that does
  not see it, the jobs run in this process and only their simulations go to the cluster
  (:meth:`DaskExecutor.shares_folder` decides, by a token file). A stop (Ctrl-C) reaches the
  running jobs through a ``distributed.Event``; they checkpoint and end.
* **Orderly worker close.** A worker closes (the cluster's close after a stop, a nanny's
  restart, ``dask worker`` stopped) while its task thread may still simulate: distributed
  tears the plugins down before it stops the task threads. The plugin's teardown therefore
  asks the jobs there to stop (they checkpoint), waits a bounded time for the tasks using the
  FMU to end, and only then frees the instance (:meth:`~halftruck.fmu.runner.FmuRunner.close`
  waits for a run under way, so no FMI call reaches a freed instance). A batch or job the
  closing worker did not finish is handed back to the scheduler (``distributed.Reschedule``),
  which runs it elsewhere, instead of failing the study.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import logging
import secrets
import signal
import threading
import time
from pathlib import Path

from halftruck.core import interrupt
from halftruck.execution.executors import (ExecutorError, LocalExecutor, chunks, env_seconds,
                                           gather_tasks, run_task, serial_tasks, timed,
                                           wait_batch)

try:
    import distributed
    from distributed.diagnostics.plugin import WorkerPlugin
except ImportError as exc:  # the one clear error of a missing optional dependency
    raise ExecutorError(f"--executor dask needs dask.distributed, which is not installed "
                        f"({exc}): pip install 'halftruck[dask]'") from None

#: Seconds to wait for a scheduler, and for the first worker of an embedded cluster.
CONNECT_TIMEOUT = 30.0
#: How often a running job asks whether a stop was requested [s].
STOP_POLL = 0.5
#: Modules a worker must import to run the FMU.
WORKER_MODULES = ("halftruck", "halftruck.fmu.runner", "fmpy", "numpy")
#: Seconds a closing worker gives its jobs to checkpoint and end, and its batches to finish
#: the run under way, before it frees the FMU (a nanny stops a worker after about 4 s of a
#: cluster's close: a run still going then ends with its process, never on a freed instance).
TEARDOWN_SECONDS = 3.0


class _WorkerFmu(LocalExecutor):
    """A worker's executor of one FMU: how many jobs run on it now, and whether the worker
    closes."""

    def __init__(self, runner, model_id: str):
        super().__init__(runner, model_id)
        #: Set by the plugin's teardown: the jobs here stop, no new task starts.
        self.closing = threading.Event()
        self._jobs = 0
        self._count = threading.Lock()

    @contextlib.contextmanager
    def use(self, job: bool):
        """The executor for one task (``job``: a job, which the teardown waits for; a batch
        is not waited for: its next run refuses). A task the closing worker cannot finish
        goes back to the scheduler (``distributed.Reschedule``) instead of failing."""
        with self._count:
            if self.closing.is_set():
                raise distributed.Reschedule()
            self._jobs += job
        try:
            yield self
        except Exception:
            if self.closing.is_set():  # the runner closed under the task: no fault of its own
                raise distributed.Reschedule() from None
            raise
        finally:
            with self._count:
                self._jobs -= job

    @property
    def jobs_running(self) -> int:
        """Jobs using the FMU now."""
        return self._jobs


class FmuWorkerPlugin(WorkerPlugin):
    """Installs one FMU on each worker: its bytes in the worker's local directory and one
    runner (one FMU instance) held for the worker's life, keyed by the FMU's SHA-256."""

    def __init__(self, fmu_bytes: bytes, sha256: str):
        self.fmu_bytes = fmu_bytes
        self.sha256 = sha256
        self.name = f"halftruck-fmu-{sha256[:16]}"

    def setup(self, worker):
        from halftruck.fmu.runner import FmuRunner

        folder = Path(worker.local_directory) / "halftruck"
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / f"HalfTruck-{self.sha256[:16]}.fmu"
        if not path.is_file() or path.stat().st_size != len(self.fmu_bytes):
            tmp = path.with_suffix(f".{secrets.token_hex(4)}.tmp")
            tmp.write_bytes(self.fmu_bytes)
            tmp.replace(path)
        executors = worker.__dict__.setdefault("_halftruck_executors", {})
        failures = worker.__dict__.setdefault("_halftruck_failures", {})
        try:
            runner = FmuRunner(path, instance_name=f"dask-{worker.name}",
                               cache_dir=folder / "cache")
            executors[self.sha256] = _WorkerFmu(runner, self.sha256)
        except BaseException as exc:  # reported by the batch that needs it, with the reason
            failures[self.sha256] = f"{type(exc).__name__}: {exc}"

    async def teardown(self, worker):
        """Stop the jobs here, wait (at most :data:`TEARDOWN_SECONDS`) for them to checkpoint
        and end, then free the FMU once the run under way is done. It runs on the worker's
        event loop, which the jobs' stop events need, so the waits do not block it."""
        local = worker.__dict__.get("_halftruck_executors", {}).get(self.sha256)
        if local is None:
            return
        local.closing.set()
        deadline = time.monotonic() + TEARDOWN_SECONDS
        while local.jobs_running and time.monotonic() < deadline:
            await asyncio.sleep(0.02)
        # A batch's next run refuses at once (the runner is closed); the run under way ends
        # first. Past the deadline the run frees the instance itself when it returns.
        await asyncio.to_thread(local.runner.close, max(0.0, deadline - time.monotonic()))
        worker.__dict__["_halftruck_executors"].pop(self.sha256, None)


def _installed(worker, sha256: str) -> tuple[LocalExecutor | None, str]:
    """The worker's executor of the FMU ``sha256`` (installed by :class:`FmuWorkerPlugin`), or
    None and why not."""
    local = worker.__dict__.get("_halftruck_executors", {}).get(sha256)
    if local is not None:
        return local, ""
    return None, worker.__dict__.get("_halftruck_failures", {}).get(
        sha256, "the FMU plugin did not run here")


def _local(sha256: str) -> _WorkerFmu:
    """This worker's executor of the FMU ``sha256``; ExecutorError naming why not."""
    worker = distributed.get_worker()
    local, why = _installed(worker, sha256)
    if local is None:
        raise ExecutorError(f"dask worker {worker.address} cannot run the FMU: {why}")
    return local


def _batch(sha256: str, method: str, *args):
    with _local(sha256).use(job=False) as local:
        return timed(local, method, *args)


class _RemoteStop:
    """``interrupt.STOP`` inside a job: asks the client's ``distributed.Event`` at most every
    :data:`STOP_POLL` seconds."""

    def __init__(self, name: str, closing: threading.Event | None = None):
        self.name = name
        self.closing = closing  # the worker's own close: set, the job stops too
        self._set = False
        self._next = 0.0

    def is_set(self) -> bool:
        if self.closing is not None and self.closing.is_set():
            return True
        now = time.monotonic()
        if not self._set and now >= self._next:
            self._next = now + STOP_POLL
            self._set = distributed.Event(self.name).is_set()
        return self._set

    def set(self):
        self._set = True

    def clear(self):
        self._set = False


def _job(sha256: str, stop_name: str, fn, item):
    with _local(sha256).use(job=True) as local:
        saved, interrupt.STOP = interrupt.STOP, _RemoteStop(stop_name, local.closing)
        try:
            result = run_task(fn, local, item)
        finally:
            interrupt.STOP = saved
        if result[0] != "ok" and local.closing.is_set():
            # Stopped (checkpointed) or failed because this worker closes, not by the
            # client's stop: the scheduler runs it again elsewhere, from its checkpoint.
            raise distributed.Reschedule()
        return result


def _probe_worker(modules):
    # Pickled by value (a nested function would be too), so it runs even where halftruck
    # itself cannot be imported: that is what it reports.
    import importlib

    for name in modules:
        try:
            importlib.import_module(name)
        except Exception as exc:  # noqa: BLE001 - the reason is the report
            return f"cannot import {name} ({type(exc).__name__}: {exc})"
    return ""


_probe_worker.__module__ = "__main__"  # make cloudpickle send the code, not a reference


#: What a future of a cluster that went away raises.
_CANCELLED = (distributed.client.FutureCancelledError, asyncio.CancelledError,
              concurrent.futures.CancelledError)


def _gone() -> ExecutorError:
    return ExecutorError("the Dask cluster cancelled the work (its scheduler or workers went "
                         "away)")


@contextlib.contextmanager
def _cluster_errors(what: str):
    """Turn a cluster that went away, or workers that died more often than the scheduler
    retries, into one ExecutorError line about ``what`` (a batch, a job)."""
    try:
        yield
    except _CANCELLED:
        raise _gone() from None
    except Exception as exc:
        if type(exc).__name__ == "KilledWorker":
            raise ExecutorError(f"Dask workers died running {what}, more often than the "
                                f"scheduler retries ({exc})") from None
        raise


#: Seconds a cluster may have no worker at all while work is pending before the work is
#: abandoned with an ExecutorError (a nanny restarts a lost worker within seconds);
#: ``HALFTRUCK_NO_WORKER_SECONDS`` sets it.
NO_WORKER_SECONDS = 30.0


class _WorkerWatch:
    """Raises ExecutorError when the cluster has had no worker for :data:`NO_WORKER_SECONDS`
    (asked at most once a second)."""

    def __init__(self, client, seconds: float | None = None):
        self.client = client
        self.seconds = (env_seconds("HALFTRUCK_NO_WORKER_SECONDS", NO_WORKER_SECONDS)
                        if seconds is None else seconds)
        self._last_seen = time.monotonic()
        self._next = 0.0

    def __call__(self) -> None:
        now = time.monotonic()
        if now < self._next:
            return
        self._next = now + 1.0
        try:
            workers = len(self.client.nthreads())
        except (OSError, TimeoutError) as exc:
            raise ExecutorError(f"the Dask scheduler cannot be reached any more ({exc})") from None
        if workers:
            self._last_seen = now
        elif now - self._last_seen > self.seconds:
            raise ExecutorError(f"the Dask cluster has had no worker for {self.seconds:g} s; "
                                f"the work under way was abandoned (what finished is kept: "
                                f"run the command again to resume)")


def _all_done(futures: list, timeout: float) -> bool:
    """distributed's wait for :func:`~halftruck.execution.executors.wait_batch`."""
    try:
        with _cluster_errors("this batch"):
            distributed.wait(futures, timeout=timeout)
        return True
    except TimeoutError:
        return False


def _wait_some(pending: set, timeout: float):
    try:
        with _cluster_errors("the jobs"):
            distributed.wait(list(pending), timeout=timeout, return_when="FIRST_COMPLETED")
    except TimeoutError:
        pass
    done = {f for f in pending if f.done()}
    return done, pending - done


#: Seconds a scheduler has to accept a connection and send its handshake.
HANDSHAKE_TIMEOUT = 5.0


def probe_scheduler(address: str, timeout: float = HANDSHAKE_TIMEOUT) -> None:
    """Refuse, in bounded time, a ``tcp://`` (or ``HOST:PORT``) address where no Dask scheduler
    answers: distributed's Client waits for the handshake without a bound, so a server that
    is not Dask (a plain HTTP server says nothing until asked) hung the command, deaf to
    SIGTERM. A Dask comm writes its handshake first: a frame count and lengths, as
    little-endian uint64, then msgpack (distributed.comm.tcp). Other schemes (tls, ws, ucx)
    are left to the Client.

    Raises
    ------
    ExecutorError
        One line naming the address and what it did.
    """
    import socket
    import struct

    text = address.strip().rstrip("/")
    if "://" in text:
        scheme, _, rest = text.partition("://")
        if scheme != "tcp":
            return
    else:
        rest = text
    host, _, port_text = rest.rpartition(":")
    host = host.strip("[]")
    try:
        port = int(port_text)
    except ValueError:
        raise ExecutorError(f"--scheduler {address}: no port in the address") from None
    try:
        with socket.create_connection((host, port), timeout=timeout) as sock:
            sock.settimeout(timeout)
            head = b""
            while len(head) < 24:
                chunk = sock.recv(24 - len(head))
                if not chunk:
                    break
                head += chunk
    except socket.timeout:
        raise ExecutorError(f"--scheduler {address}: no Dask scheduler answered within "
                            f"{timeout:g} s (a server that is not Dask, or a busy one)") from None
    except OSError as exc:
        raise ExecutorError(f"cannot reach the Dask scheduler at {address}: "
                            f"{exc.strerror or exc}") from None
    if len(head) < 24:
        raise ExecutorError(f"--scheduler {address}: the server closed the connection without "
                            f"a Dask handshake (it is not a Dask scheduler)")
    total, frames, first = struct.unpack("<QQQ", head)
    if not (1 <= frames <= 64 and 8 + 8 * frames + first <= total < 1 << 26):
        raise ExecutorError(f"--scheduler {address}: the server's first bytes are not a Dask "
                            f"handshake (it is not a Dask scheduler)")


class DaskExecutor:
    """Simulations on Dask workers, one FMU instance each (see the module docstring).

    Parameters
    ----------
    fmu_path : Path
        The FMU; its bytes go to the workers.
    workers : int
        Worker processes of the embedded ``LocalCluster`` (one thread each); ignored with
        ``scheduler``.
    scheduler : str, optional
        Address of an existing cluster's scheduler (``tcp://host:8786``).
    """

    in_process = False
    runs_traces = True

    def __init__(self, fmu_path: Path, workers: int = 2, scheduler: str | None = None):
        from halftruck.fmu.runner import check_fmu, fmu_sha256

        check_fmu(fmu_path)
        self.model_id = fmu_sha256(fmu_path)
        self.sim_seconds = 0.0
        self.cluster = None
        self.client = None
        self._quiet = False
        try:
            if scheduler:
                probe_scheduler(scheduler)
                try:
                    self.client = distributed.Client(scheduler, timeout=CONNECT_TIMEOUT)
                except (OSError, TimeoutError) as exc:
                    raise ExecutorError(f"cannot reach the Dask scheduler at {scheduler}: "
                                        f"{exc}") from None
            else:
                self._quiet = _quiet_logs(True)
                with _workers_ignore_ctrl_c():
                    self.cluster = distributed.LocalCluster(
                        n_workers=max(1, workers), threads_per_worker=1, processes=True,
                        # Any free port: the scheduler's HTTP server starts even without a
                        # dashboard, and 8787 may belong to another cluster.
                        dashboard_address=":0", silence_logs=logging.ERROR)
                self.client = distributed.Client(self.cluster, timeout=CONNECT_TIMEOUT)
            self._check_workers()
            self.client.register_plugin(FmuWorkerPlugin(Path(fmu_path).read_bytes(),
                                                        self.model_id))
            failures = self.client.run(_plugin_failure, self.model_id)
            bad = {addr: why for addr, why in failures.items() if why}
            if bad:
                addr, why = next(iter(sorted(bad.items())))
                raise ExecutorError(f"dask worker {addr} cannot run the FMU: {why}")
        except BaseException:
            self.close()
            raise

    def _check_workers(self) -> None:
        """One clear error for a cluster without workers or a worker missing a dependency."""
        deadline = time.monotonic() + CONNECT_TIMEOUT
        while True:  # in short waits, so that Ctrl-C and SIGTERM end it at once
            interrupt.check()
            try:
                self.client.wait_for_workers(1, timeout=min(1.0, CONNECT_TIMEOUT))
                break
            except TimeoutError:
                if time.monotonic() >= deadline:
                    raise ExecutorError(f"the Dask cluster has no worker after "
                                        f"{CONNECT_TIMEOUT:g} s (start some: dask worker "
                                        f"ADDRESS)") from None
        reports = self.client.run(_probe_worker, WORKER_MODULES)
        for addr, why in sorted(reports.items()):
            if why:
                raise ExecutorError(f"dask worker {addr} {why}: install halftruck with its "
                                    f"dependencies in every worker's environment (pip install "
                                    f"'halftruck[dask]')")

    @property
    def workers(self) -> int:
        """Worker threads of the cluster now (simulations that run at the same time)."""
        return max(1, sum(self.client.nthreads().values()))

    # -- batches --------------------------------------------------------------------------------
    def _chunked(self, method: str, items: list, *extra) -> list:
        futures = [self.client.submit(_batch, self.model_id, method, c, *extra, pure=False)
                   for c in chunks(items, self.workers)]
        try:
            wait_batch(futures, _WorkerWatch(self.client), all_done=_all_done)
        except BaseException:
            self.client.cancel(futures)
            raise
        with _cluster_errors("this batch"):
            parts = self.client.gather(futures)
        out = []
        for part, seconds in parts:
            out.extend(part)
            self.sim_seconds += seconds
        return out

    def map_runs(self, runs, stop_time):
        return self._chunked("map_runs", list(runs), stop_time)

    def map_traces(self, jobs, interval, outputs):
        return self._chunked("map_traces", list(jobs), interval, tuple(outputs))

    # -- jobs -----------------------------------------------------------------------------------
    def shares_folder(self, folder: Path) -> bool:
        """Whether every worker sees ``folder`` (a token file written here, read there)."""
        folder = Path(folder).resolve()
        token = secrets.token_hex(8)
        probe = folder / f".halftruck-dask-{token}"
        probe.write_text(token)
        try:
            seen = self.client.run(_reads_token, str(probe), token)
        finally:
            probe.unlink(missing_ok=True)
        return all(seen.values())

    def map_tasks(self, fn, items, on_done=None, log=None, folder: Path | None = None):
        """Jobs on the workers (see :meth:`~halftruck.execution.executors.Executor.map_tasks`); when the
        workers do not see ``folder`` (the jobs' output), the jobs run here instead, with only
        their simulations on the cluster."""
        if folder is not None and not self.shares_folder(folder):
            if log is not None:
                log(f"the Dask workers do not see {folder}: running the jobs here, their "
                    f"simulations on the cluster")
            return serial_tasks(self, fn, items, on_done, log)
        stop = distributed.Event(f"halftruck-stop-{secrets.token_hex(8)}", client=self.client)
        futures = [self.client.submit(_job, self.model_id, stop.name, fn, item, pure=False)
                   for item in items]

        def result_of(future):
            with _cluster_errors("a job"):
                return future.result()

        return gather_tasks(futures, result_of, stop.set, on_done, self._account,
                            wait_some=_wait_some, cancel_queued=False,
                            watch=_WorkerWatch(self.client))

    def _account(self, seconds: float) -> None:
        self.sim_seconds += seconds

    def close(self) -> None:
        client, self.client = self.client, None
        cluster, self.cluster = self.cluster, None
        if client is not None:
            try:
                client.close()
            except Exception:  # noqa: BLE001 - closing a broken connection
                pass
        if cluster is not None:
            cluster.close()
        if self._quiet:
            self._quiet = _quiet_logs(False)


@contextlib.contextmanager
def _workers_ignore_ctrl_c():
    """Start processes that ignore SIGINT (they inherit it, and so do the workers a nanny
    restarts later): a terminal's Ctrl-C goes to the whole process group, and this process,
    not the workers, decides what a stop means (the jobs checkpoint and end)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


_quiet_state = {"users": 0, "level": logging.NOTSET}


def _quiet_logs(on: bool) -> bool:
    """Keep the in-process scheduler's INFO lines (workers joining and leaving) out of the
    command's output while any embedded cluster is alive; returns ``on``."""
    logger = logging.getLogger("distributed")
    if on:
        if _quiet_state["users"] == 0:
            _quiet_state["level"] = logger.level
            logger.setLevel(logging.ERROR)
        _quiet_state["users"] += 1
    else:
        _quiet_state["users"] -= 1
        if _quiet_state["users"] == 0:
            logger.setLevel(_quiet_state["level"])
    return on


def _plugin_failure(sha256: str, dask_worker=None) -> str:
    return _installed(dask_worker or distributed.get_worker(), sha256)[1]


def _reads_token(path: str, token: str) -> bool:
    try:
        return Path(path).read_text() == token
    except OSError:
        return False
