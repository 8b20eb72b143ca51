"""Run ``HalfTruck.fmu`` through fmpy: extract and instantiate once, reset per run.

pythonfmu re-creates the Python slave on fmi2Reset, so every parameter is applied again for each
run. Instantiating once and resetting is the fast path (an instantiation re-imports nothing but
costs a model-description pass in pythonfmu); :meth:`FmuRunner.close` frees the instance and
unloads the binary, and a later runner instantiates afresh.

A runner may be closed from another thread than the one running it (a Dask worker's plugin
tears down on the worker's event loop while a task thread simulates): a run holds the
runner's lock for all its FMI calls, and the instance is freed only under that lock, so no
call reaches a freed instance and no free lands in the middle of a call.
"""

from __future__ import annotations

import hashlib
import itertools
import os
import shutil
import tempfile
import threading
import zipfile
from ctypes import byref
from pathlib import Path

import numpy as np
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, fmi2Boolean, fmi2CallbackAllocateMemoryTYPE,
                       fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE,
                       fmi2False, fmi2Integer, fmi2Real, fmi2True, fmi2ValueReference)

from halftruck_phys.model import DECAY_NAMES, INDEX_NAMES, TWIN_NAMES, DivergenceError

from halftruck.core.errors import HalftruckError, SimulationFailure
from halftruck.records.simulation import SimulationRun
from halftruck.storage.archives import (FMU_BOUNDS, ZIP_ERRORS, ArchiveError, check_bounds,
                                        extract_all)
from halftruck.storage.inputs import with_local_files

LOG_LABELS = ("OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING")


class FmuRunError(SimulationFailure, RuntimeError):
    """An FMI call failed; the message carries the FMU's logged reason.

    ``diverged``: the state became non-finite (``error_code`` 4), a failure of the parameters
    themselves, which a study counts against the design. Any other failure (a file a worker
    cannot read, a parameter out of range, an FMU that cannot start) is the set-up's: a study
    stops on it instead of counting designs infeasible for it.
    """

    def __init__(self, message: str, diverged: bool = False):
        super().__init__(message)
        self.diverged = diverged

    def __reduce__(self):  # keeps ``diverged`` on its way back from a worker process
        return type(self), (str(self), self.diverged)


class FmuFileError(HalftruckError, ValueError):
    """A file that is not a usable HalfTruck-style FMU here; the message says why."""


def fmu_sha256(fmu_path: Path) -> str:
    """SHA-256 of the ``.fmu`` file (hex): the model's identity in every run record."""
    h = hashlib.sha256()
    with open(fmu_path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _elf_is_complete(blob: bytes) -> bool:
    """Whether ``blob`` is an x86-64 ELF shared object whose loadable segments all lie inside
    it (a truncated one would be mapped past its end and kill the process with SIGBUS)."""
    import struct

    if len(blob) < 64 or blob[:4] != b"\x7fELF" or blob[4] != 2 or blob[5] != 1:
        return False
    e_type, e_machine = struct.unpack_from("<HH", blob, 16)
    if e_type != 3 or e_machine != 62:  # ET_DYN, EM_X86_64
        return False
    e_phoff, = struct.unpack_from("<Q", blob, 32)
    e_phentsize, e_phnum = struct.unpack_from("<HH", blob, 54)
    if e_phnum == 0 or e_phoff + e_phnum * e_phentsize > len(blob):
        return False
    for i in range(e_phnum):
        p_type, _, p_offset, _, _, p_filesz = struct.unpack_from("<IIQQQQ", blob,
                                                                  e_phoff + i * e_phentsize)
        if p_type == 1 and p_offset + p_filesz > len(blob):  # PT_LOAD
            return False
    return True


def check_fmu(fmu_path: Path):
    """Read and check an FMU before anything loads it; return its model description.

    Raises
    ------
    FmuFileError
        For a missing, empty, non-zip or corrupt file, a malformed modelDescription.xml, a
        model without co-simulation, or a missing or incomplete linux64 binary.
    """
    fmu_path = Path(fmu_path)
    if not fmu_path.is_file():
        if fmu_path.exists():
            raise FmuFileError(f"{fmu_path}: not a regular file (a folder, FIFO or device is "
                               f"not an FMU)")
        raise FmuFileError(f"{fmu_path}: file not found (build it: halftruck build-fmu)")
    if fmu_path.stat().st_size == 0:
        raise FmuFileError(f"{fmu_path}: empty file, not an FMU")
    try:
        with zipfile.ZipFile(fmu_path) as z:
            check_bounds(z, str(fmu_path), FMU_BOUNDS)  # before testzip inflates anything
            bad = z.testzip()
            if bad is not None:
                raise FmuFileError(f"{fmu_path}: corrupt FMU ({bad} fails its CRC check)")
            names = set(z.namelist())
            if "modelDescription.xml" not in names:
                raise FmuFileError(f"{fmu_path}: not an FMU (no modelDescription.xml)")
            try:
                md = read_model_description(str(fmu_path), validate=False)
            except Exception as exc:  # lxml, fmpy's own checks: all mean the same here
                raise FmuFileError(f"{fmu_path}: malformed modelDescription.xml "
                                   f"({type(exc).__name__}: {str(exc).splitlines()[0][:200]})"
                                   ) from None
            if md.coSimulation is None:
                raise FmuFileError(f"{fmu_path}: not a co-simulation FMU")
            binary = f"binaries/linux64/{md.coSimulation.modelIdentifier}.so"
            if binary not in names:
                raise FmuFileError(f"{fmu_path}: no Linux x86-64 binary ({binary})")
            if not _elf_is_complete(z.read(binary)):
                raise FmuFileError(f"{fmu_path}: {binary} is truncated or not an x86-64 shared "
                                   f"library")
    except ArchiveError as exc:
        raise FmuFileError(str(exc)) from None
    except (*ZIP_ERRORS, OSError) as exc:
        raise FmuFileError(f"{fmu_path}: not a readable FMU (zip archive): {exc}") from None
    return md


# fmpy's native logger proxy (which formats the variadic FMI message) keeps one Python callback
# per process, so every runner shares this one and messages are routed by componentEnvironment.
_MESSAGE_SINKS: dict[int, list] = {}
_next_sink = itertools.count(1)


def _route_log(env, instance, status, category, message):
    sink = _MESSAGE_SINKS.get(env or 0)
    if sink is None:
        return
    label = LOG_LABELS[status] if 0 <= status < len(LOG_LABELS) else str(status)
    sink.append((label, message.decode("utf-8", "replace") if message else ""))


_LOGGER = fmi2CallbackLoggerTYPE(_route_log)


def cache_root() -> Path:
    """Folder for extracted FMUs: ``$HALFTRUCK_CACHE_DIR`` or ``~/.cache/halftruck``."""
    env = os.environ.get("HALFTRUCK_CACHE_DIR")
    return Path(env) if env else Path.home() / ".cache" / "halftruck"


def extract_cached(fmu_path: Path, root: Path | None = None, sha256: str | None = None) -> Path:
    """Extract ``fmu_path`` once into a folder named by its SHA-256 and return that folder.

    Workers and later processes then share one extraction (and numba's cache beside the
    sources, should the shipped one not fit this CPU). An existing extraction is used only
    when every file of the FMU is there with the FMU's bytes; otherwise (tampered, damaged,
    half-written) it is replaced by a fresh one. The root may contain any character (spaces,
    ``+``, ``#``, non-ASCII): fmpy percent-encodes it in the resource URI and the FMU decodes
    every form. ``sha256`` is the FMU's :func:`fmu_sha256`, when the caller has it already.
    """
    fmu_path = Path(fmu_path)
    digest = (sha256 or fmu_sha256(fmu_path))[:20]
    root = Path(root) if root is not None else cache_root()
    target = root / "fmu" / digest
    if target.exists():
        if _matches(fmu_path, target):
            return target
        shutil.rmtree(target, ignore_errors=True)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f"{digest}.", dir=target.parent))
    with zipfile.ZipFile(fmu_path) as z:
        extract_all(z, tmp, str(fmu_path))
    try:
        tmp.rename(target)
    except OSError:  # another process won the race: theirs is identical
        shutil.rmtree(tmp, ignore_errors=True)
    return target


def _matches(fmu_path: Path, folder: Path) -> bool:
    """Whether every member of the FMU is in ``folder`` as a regular file with its bytes."""
    with zipfile.ZipFile(fmu_path) as z:
        for info in z.infolist():
            if info.is_dir():
                continue
            path = folder / info.filename
            try:
                if path.is_symlink() or path.stat().st_size != info.file_size:
                    return False
                if path.read_bytes() != z.read(info):
                    return False
            except OSError:
                return False
    return True


class _Instance:
    """An instantiated FMU with its logger routing."""

    def __init__(self, md, unzip_dir: Path, instance_name: str):
        self.messages: list[tuple[str, str]] = []
        self.sink_id = next(_next_sink)
        _MESSAGE_SINKS[self.sink_id] = self.messages
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = _LOGGER
        self.callbacks.componentEnvironment = self.sink_id
        from fmpy import calloc, free

        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        try:
            from fmpy.logging import addLoggerProxy

            # The FMI logger is variadic; the proxy formats the message in C for us.
            addLoggerProxy(byref(self.callbacks))
        except Exception:  # pragma: no cover - proxy missing on exotic platforms
            pass
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=str(unzip_dir),
                             modelIdentifier=md.coSimulation.modelIdentifier,
                             instanceName=instance_name)
        try:
            self.fmu.instantiate(callbacks=self.callbacks, loggingOn=True)
        except Exception as exc:
            _MESSAGE_SINKS.pop(self.sink_id, None)
            reason = "; ".join(m for _, m in self.messages) or "no reason logged"
            # The FMU cannot run here at all (no Python for it, a missing library): a problem
            # of the file and this machine, not of one simulation.
            raise FmuFileError(f"cannot instantiate {unzip_dir}: {exc} Reason: {reason}") from None

    def free(self) -> None:
        """fmi2FreeInstance, unload the binary, and stop routing messages here."""
        self.fmu.freeInstance()
        _MESSAGE_SINKS.pop(self.sink_id, None)


def _buffers(refs: list) -> tuple:
    """A value-reference array of ``refs`` and a Real array of as many values (ctypes)."""
    return (fmi2ValueReference * len(refs))(*refs), (fmi2Real * len(refs))()


class FmuRunner:
    """One FMU instance, reused for many runs.

    Parameters
    ----------
    fmu_path : Path
        The ``.fmu`` file.
    instance_name : str
        FMI instance name (of a new instance; a pooled one keeps its name).
    cache_dir : Path, optional
        Root of the extraction cache (default :func:`cache_root`).

    Examples
    --------
    >>> runner = FmuRunner("models/HalfTruck.fmu")          # doctest: +SKIP
    >>> run = runner.run({"road": 2}, stop_time=5.0)         # doctest: +SKIP
    >>> run.indices["road_damage"]                           # doctest: +SKIP
    """

    def __init__(self, fmu_path, instance_name: str = "halftruck", cache_dir=None):
        self.fmu_path = Path(fmu_path)
        self.model_description = check_fmu(self.fmu_path)
        self.sha256 = fmu_sha256(self.fmu_path)
        try:
            self.unzip_dir = extract_cached(self.fmu_path, cache_dir, self.sha256)
        except OSError as exc:
            raise FmuFileError(f"cannot extract {self.fmu_path.name} into the cache "
                               f"{cache_dir or cache_root()}: {exc.strerror or exc}") from None
        self.variables = {v.name: v for v in self.model_description.modelVariables}
        self._inst = _Instance(self.model_description, self.unzip_dir, instance_name)
        self.fmu = self._inst.fmu
        self.messages = self._inst.messages
        self._needs_reset = False
        #: Held by a run for all its FMI calls; the instance is freed only under it.
        self._busy = threading.Lock()
        self._closed = False  # no run starts any more
        self._freed = False
        out_names = [v.name for v in self.model_description.modelVariables
                     if v.causality == "output"]
        self.output_names = tuple(out_names)
        self._start_values = self.start_values()
        self._parameters = {n: v for n, v in self.variables.items() if v.causality == "parameter"}
        self._index_refs = [self.variables[n].valueReference for n in INDEX_NAMES]
        # Read only in runs that record a free-decay trace (decay_interval > 0).
        self._decay_refs = [self.variables[n].valueReference for n in DECAY_NAMES
                            if n in self.variables]
        # The FMI functions themselves (ctypes, argument types set by fmpy), called with the
        # status checked here: fmpy's per-call wrapper costs more than the calls of a run.
        self._fmi = self.fmu._functions
        # And in runs with the linear twin (twin = true), its figures.
        self._twin_refs = [self.variables[n].valueReference for n in TWIN_NAMES
                           if n in self.variables]
        self._index_buffers = {(decay, twin): _buffers(self._index_refs
                                                       + (self._decay_refs if decay else [])
                                                       + (self._twin_refs if twin else []))
                               for decay in (False, True) for twin in (False, True)}

    # -- logging ------------------------------------------------------------------------------
    def _reason(self) -> str:
        bad = [m for label, m in self.messages if label in ("ERROR", "FATAL", "DISCARD")]
        return "; ".join(bad) if bad else "no reason logged"

    def _error_code(self) -> int:
        """The slave's ``error_code`` (-1 when it cannot be read)."""
        try:
            return int(self.fmu.getInteger([self.variables["error_code"].valueReference])[0])
        except (FMICallException, KeyError):
            return -1

    # -- runs ---------------------------------------------------------------------------------
    def _call(self, name: str, *args) -> None:
        """FMI function ``name`` on this instance; FMICallException when it fails."""
        status = self._fmi[name](self.fmu.component, *args)
        if status > 1:  # worse than fmi2Warning
            raise FMICallException(function=name, status=status)

    def _set(self, params: dict) -> None:
        # After fmi2Reset every parameter is at its start value, so only the others are sent.
        groups = {"Real": ([], []), "Integer": ([], []), "Boolean": ([], []), "String": ([], [])}
        start = self._start_values
        # A profile that came by value is read by the FMU from this process's own copy.
        for name, value in with_local_files(params).items():
            var = self._parameters.get(name)
            if var is None:
                raise KeyError(f"{name!r} is not a parameter of {self.fmu_path.name}")
            if type(value) is type(start[name]) and value == start[name]:
                continue
            refs, vals = groups[var.type]
            refs.append(var.valueReference)
            vals.append(value)
        for kind, ctype, convert in (("Real", fmi2Real, float), ("Integer", fmi2Integer, int),
                                     ("Boolean", fmi2Boolean,
                                      lambda v: fmi2True if v else fmi2False)):
            refs, vals = groups[kind]
            if refs:
                self._call(f"fmi2Set{kind}", (fmi2ValueReference * len(refs))(*refs),
                           len(refs), (ctype * len(refs))(*map(convert, vals)))
        if groups["String"][0]:
            self.fmu.setString(groups["String"][0], [str(v) for v in groups["String"][1]])

    def start_values(self) -> dict:
        """Start value of every parameter, from the model description."""
        out = {}
        for name, var in self.variables.items():
            if var.causality != "parameter":
                continue
            if var.type == "Real":
                out[name] = float(var.start)
            elif var.type == "Integer":
                out[name] = int(var.start)
            elif var.type == "String":
                out[name] = "" if var.start is None else str(var.start)
            else:
                out[name] = str(var.start).lower() in ("true", "1")
        return out

    def run(self, params: dict | None = None, stop_time: float = 10.0, *,
            output_interval: float | None = None, outputs=None) -> SimulationRun:
        """Simulate from t = 0 to ``stop_time`` [s] with ``params`` over the FMU's defaults.

        Parameters
        ----------
        params : dict, optional
            Parameter name -> value (SI). Unnamed parameters keep their start values.
        stop_time : float
            End of the run [s].
        output_interval : float, optional
            Communication step [s]; the run is sampled at its multiples. ``None``: one
            communication step over the whole run, which is the fastest way to the indices.
        outputs : iterable of str, optional
            Outputs to record (default: all; empty: none, only the indices are read).

        Raises
        ------
        FmuRunError
            When an FMI call fails, with the FMU's logged reason, or the runner is closed.
        """
        with self._busy:
            try:
                if self._closed:
                    raise FmuRunError("runner is closed")
                return self._run(params, stop_time, output_interval, outputs)
            finally:
                if self._closed:  # closed while this run was under way: freed now it is done
                    self._free()

    def _run(self, params, stop_time, output_interval, outputs) -> SimulationRun:
        names = tuple(outputs) if outputs is not None else self.output_names
        refs = [self.variables[n].valueReference for n in names]
        self.messages.clear()
        call = self._call
        try:
            if self._needs_reset:
                call("fmi2Reset")
            self._needs_reset = True
            call("fmi2SetupExperiment", fmi2False, 0.0, 0.0, fmi2True, float(stop_time))
            call("fmi2EnterInitializationMode")
            if params:
                self._set(params)
            call("fmi2ExitInitializationMode")
            if output_interval is None:
                n = 1
                times = np.array([0.0, stop_time])
            else:
                n = max(1, int(round(stop_time / output_interval)))
                times = np.arange(n + 1) * (stop_time / n)
            samples = np.empty((n + 1, len(refs)))
            # The calls on arrays made once: a traced run makes two calls per sample,
            # thousands per run.
            vr, value = _buffers(refs)
            if refs:
                call("fmi2GetReal", vr, len(refs), value)
                samples[0] = value
            for i in range(n):
                call("fmi2DoStep", times[i], times[i + 1] - times[i], fmi2True)
                if refs:
                    call("fmi2GetReal", vr, len(refs), value)
                    samples[i + 1] = value
            decay = bool(params and params.get("decay_interval"))
            twin = bool(params and params.get("twin") and self._twin_refs)
            index_vr, index_value = self._index_buffers[decay, twin]
            call("fmi2GetReal", index_vr, len(index_vr), index_value)
            index_values = list(index_value)
        except FMICallException as exc:
            reason = self._reason()
            if "KeyboardInterrupt" in reason:  # the host's Ctrl-C, caught inside the slave
                raise KeyboardInterrupt from None
            raise FmuRunError(f"{exc} Reason: {reason}",
                              diverged=self._error_code() == DivergenceError.error_code
                              ) from None
        except OSError as exc:  # this process's copy of a by-value input cannot be written
            raise FmuRunError(f"an input file cannot be made here: {exc.strerror or exc}"
                              ) from None
        # After fmi2Reset every parameter is back at its start value, so these are the values used.
        used = {**self._start_values, **(params or {})}
        return SimulationRun(params=used, time=times,
                             series={nm: samples[:, j] for j, nm in enumerate(names)},
                             indices=dict(zip(INDEX_NAMES + (DECAY_NAMES if decay else ())
                                              + (TWIN_NAMES if twin else ()),
                                              map(float, index_values))),
                             source="fmu")

    def close(self, timeout: float | None = None) -> bool:
        """Free the instance and unload the binary (the runner is unusable afterwards: a later
        :meth:`run` raises FmuRunError). Safe from any thread, and more than once.

        A run under way in another thread is not cut short: this waits for it and frees the
        instance after its last FMI call.

        Parameters
        ----------
        timeout : float, optional
            Longest wait for a run under way [s] (``None``: as long as it takes). When it
            ends first, the run frees the instance itself as it returns.

        Returns
        -------
        bool
            Whether the instance is freed on return (False: it will be, by the run under way).
        """
        self._closed = True  # before the wait: no further run starts
        if not self._busy.acquire(timeout=-1 if timeout is None else max(0.0, timeout)):
            return False
        try:
            self._free()
        finally:
            self._busy.release()
        return True

    def _free(self) -> None:
        """Free the instance once (the caller holds ``_busy``)."""
        if not self._freed:
            self._freed = True
            self._inst.free()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
