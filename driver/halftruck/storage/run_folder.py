"""An optimisation's output folder: its identity, checkpoint and result files, and its lock.

* ``result.json``: the finished run (:class:`~halftruck.records.results.OptimizationResult`).
* ``checkpoint.json``: data only, JSON Lines -- a header line with the run's identity, then one
  line per evaluation (design variables, indices or error). Nothing in it is executed;
  resuming replays the log (see :mod:`halftruck.optim.ga`). A run writes the whole file atomically
  once, then appends the new lines and fsyncs at most every :data:`CHECKPOINT_SECONDS` and
  whenever it stops (:class:`Checkpointer`); a line torn by a crash at the end is ignored on
  reading.
* ``.lock``: held while a run writes into the folder (:class:`~halftruck.storage.files.FolderLock`).

A run's identity is its problem, its resolved GA settings and the SHA-256 of the FMU, so a
folder never mixes two models or two set-ups.
"""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path

from halftruck.core import interrupt
from halftruck.core.errors import HalftruckError
from halftruck.records.results import OptimizationResult
from halftruck.records.serial import jsonable
from halftruck.storage.files import (InputReadError, atomic_write, read_input_text,
                                     read_json_file, save_figure, write_error, write_json)
from halftruck.storage.output_folder import CHECKPOINT_NAME, OutputFolder

CHECKPOINT = CHECKPOINT_NAME
RESULT = "result.json"
#: A checkpoint of halftruck before 0.2: a pickle, which is never loaded (it could run code).
LEGACY_CHECKPOINT = "checkpoint.pkl"
CHECKPOINT_FORMAT = "halftruck-checkpoint"
CHECKPOINT_VERSION = 2


class RunFolderError(HalftruckError, ValueError):
    """A folder that holds something else than this run's files; the message says what."""


def check_model(recorded: str, model: str, path: Path) -> None:
    """Refuse to check the record at ``path`` (made with the FMU of SHA-256 ``recorded``) with
    another FMU (``model``): it would verify a different model without saying so."""
    if recorded != model:
        raise RunFolderError(f"{path} was made with the FMU of SHA-256 {recorded[:16]}..., "
                             f"this --fmu is {model[:16]}...: pass the FMU it was made with "
                             f"(or run it again with this one)")


def identity(problem_desc: dict, settings: dict, model: str) -> dict:
    """What defines a run: problem, resolved GA settings, model hash (canonical JSON data)."""
    return json.loads(json.dumps(jsonable({"problem": problem_desc, "settings": settings,
                                           "model": model}), sort_keys=True))


class RunFolder:
    """The folder of one run with identity ``ident`` (see :func:`identity`).

    ``bounds``: ``[low, high]`` of each design variable in the order of the problem's
    variables (the identity's canonical JSON sorts them by name).
    ``result_name`` and ``result_type`` (a record with ``from_dict``, ``to_dict`` and the
    ``problem``, ``settings`` and ``model`` of its identity) are those of the run's final record:
    ``result.json`` / :class:`OptimizationResult` for ``optimize``, ``front.json`` /
    :class:`~halftruck.records.front.ParetoResult` for ``pareto``.
    """

    def __init__(self, path: Path, ident: dict, *, bounds: list, result_name: str = RESULT,
                 result_type=OptimizationResult, command: str = "optimize",
                 root: Path | None = None):
        self.path = Path(path)
        self.ident = ident
        #: ``[low, high]`` of each design variable in the order of a logged ``x``.
        self.bounds = bounds
        self.result_name = result_name
        self.result_type = result_type
        #: Owner record and lock (``root``: the run folder this one was made inside).
        self.folder = OutputFolder(self.path, command, flag="", root=root)
        self.lock = self.folder.lock

    # -- checks before any work ----------------------------------------------------------------
    def check(self) -> OptimizationResult | None:
        """Refuse a folder that holds another run's files; return this run's finished result.

        Raises
        ------
        RunFolderError
            For a foreign, unreadable or malformed checkpoint or result, or a legacy pickle.
        OutputError
            When the path is a file or not writable, or another run holds the folder's lock.
        """
        self.folder.check()  # another command's folder, a planted link, another run at work
        legacy = self.path / LEGACY_CHECKPOINT
        if legacy.exists() or legacy.is_symlink():
            raise RunFolderError(f"{legacy} is a pickled checkpoint of an older halftruck; it is "
                                 f"not loaded (unpickling can run code): remove it to start "
                                 f"afresh")
        self.load_checkpoint()
        return self.load_result()

    def load_result(self):
        """This run's finished record, or None when there is none."""
        path = self.path / self.result_name
        if not (path.exists() or path.is_symlink()):
            return None
        if not path.is_file() or path.is_symlink():
            raise RunFolderError(f"{path} is not a regular file; move it away")
        try:
            result = self.result_type.from_dict(read_json_file(path))
        except InputReadError as exc:
            raise RunFolderError(f"{exc}; use another output folder") from None
        except (ValueError, TypeError, KeyError, AttributeError, RecursionError) as exc:
            raise RunFolderError(f"{path} is not a halftruck result ({type(exc).__name__}); "
                                 f"use another output folder") from None
        if identity(result.problem, result.settings, result.model) != self.ident:
            raise RunFolderError(f"{path} holds a different run (problem, GA settings or FMU "
                                 f"differ); use another output folder")
        return result

    def load_checkpoint(self) -> list[dict] | None:
        """The evaluation log of this run's checkpoint, or None when there is none."""
        path = self.path / CHECKPOINT
        if not (path.exists() or path.is_symlink()):
            return None
        bad = RunFolderError(f"{path} is not a halftruck checkpoint; remove it to start afresh")
        if not path.is_file() or path.is_symlink():
            raise bad
        try:
            lines = read_input_text(path, "").split("\n")
            if len(lines) > 1 and lines[-1]:
                lines = lines[:-1]  # torn by a crash during an append: never acknowledged
            header = json.loads(lines[0])
            log = [json.loads(line) for line in lines[1:] if line]
        except (ValueError, RecursionError):  # InputReadError is a ValueError
            raise bad from None
        if not (isinstance(header, dict) and header.get("format") == CHECKPOINT_FORMAT
                and header.get("version") == CHECKPOINT_VERSION):
            raise bad
        if header.get("identity") != self.ident:
            raise RunFolderError(f"{path} belongs to a different run (problem, GA settings or "
                                 f"FMU differ); use another output folder")
        why = invalid_log(log, self.bounds)
        if why is not None:
            raise RunFolderError(f"{path}: {why}; the log is not this run's (was it edited?): "
                                 f"remove it to start afresh")
        return log

    # -- writing --------------------------------------------------------------------------------
    def prepare(self) -> None:
        """Create the folder, prove it writable, take its lock and record the command
        (released by :meth:`close`)."""
        self.folder.claim()

    def close(self) -> None:
        self.folder.release()

    def write_checkpoint(self, outcomes: list[dict]) -> None:
        """Replace the checkpoint with ``outcomes`` (atomically)."""
        header = {"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION,
                  "identity": self.ident}
        atomic_write(self.path / CHECKPOINT, "".join(_line(o) for o in [header, *outcomes]))

    def append_checkpoint(self, outcomes: list[dict]) -> None:
        """Add ``outcomes`` to the checkpoint this run wrote (durably, never via a link)."""
        path = self.path / CHECKPOINT
        try:
            fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_NOFOLLOW)
            with os.fdopen(fd, "w") as fh:
                fh.write("".join(_line(o) for o in outcomes))
                fh.flush()
                os.fsync(fh.fileno())
        except OSError as exc:
            # A torn last line is ignored on reading, so a partial append loses nothing logged.
            raise write_error(path, exc) from None

    def write_result(self, result, figure=None) -> None:
        """The convergence figure, then the final record, then drop the checkpoint: the
        record comes last, so a folder that has it has everything it promises (a rerun finds
        a finished run only when it is whole)."""
        if figure is not None:
            save_figure(figure, self.path / "convergence.png")
        write_json(self.path / self.result_name, result.to_dict())
        ckpt = self.path / CHECKPOINT
        if ckpt.exists() or ckpt.is_symlink():
            ckpt.unlink()


def resumable(folder: RunFolder | None, label: str, log, run):
    """``run(folder, replay)`` in ``folder`` (None: no folder, nothing replayed), the one
    resume protocol of every checkpointed run: refuse a foreign folder before writing anything,
    take its lock, return a finished record as it is, else replay the checkpoint's log."""
    if folder is None:
        return run(None, None)
    folder.check()  # before anything is written, also the lock
    folder.prepare()
    try:
        # Read again, now that we hold the lock: another run may have written meanwhile.
        done = folder.load_result()
        if done is not None:
            log(f"{label}: finished earlier, kept ({folder.path})")
            return done
        return run(folder, folder.load_checkpoint())
    finally:
        folder.close()


def ended(exc: BaseException, bar, save, cause: BaseException | None = None) -> BaseException:
    """What a checkpointed loop raises once ``exc`` ended it: the one ending of ``optimize``'s
    and ``pareto``'s loops. The progress line is closed and everything simulated is saved first
    (``save(force=True)``), whatever the reason; a loop's own stop
    (:class:`~halftruck.core.interrupt.Interrupted`) becomes KeyboardInterrupt, ``cause`` (the
    error a wrapper carried out of a library, e.g. pygad) is raised instead of ``exc``."""
    bar.close()
    save(force=True)
    if isinstance(exc, interrupt.Interrupted):
        return KeyboardInterrupt()
    return cause if cause is not None else exc


#: Longest time [s] between two checkpoint writes of a running optimisation. Writing after
#: every generation cost a file append and an fsync per generation (~7 ms against ~20 ms of
#: simulations for a 20-design generation); a stop, a failure or Ctrl-C always writes.
CHECKPOINT_SECONDS = 2.0


class Checkpointer:
    """Writes an evaluator's new outcomes into a run folder's checkpoint: at the first save,
    then at most every :data:`CHECKPOINT_SECONDS` unless forced. The first write of a run is
    the whole log (so a torn tail from an earlier crash never stays); later ones append what is
    new.

    Losing the unwritten tail costs only its re-simulation on resume: replay answers the
    logged designs and the optimiser, a deterministic function of its seed and the answers,
    asks for the rest again, so the resumed run still ends with the uninterrupted result.
    """

    def __init__(self, folder: "RunFolder | None", evaluator, seconds: float | None = None):
        self.folder = folder
        self.evaluator = evaluator
        self.seconds = CHECKPOINT_SECONDS if seconds is None else seconds
        self._written: int | None = None  # fresh outcomes in the file; None: not written yet
        self._last = -math.inf  # the first save writes at once: the folder shows its run early

    def save(self, force: bool = False) -> None:
        ev = self.evaluator
        if self.folder is None or len(ev.fresh) == (self._written or 0):
            return
        if not force and time.monotonic() - self._last < self.seconds:
            return
        if self._written is None:
            self.folder.write_checkpoint(ev.log_for_checkpoint())
        else:
            self.folder.append_checkpoint(ev.fresh[self._written:])
        self._written = len(ev.fresh)
        self._last = time.monotonic()


def _line(record: dict) -> str:
    # NaN/inf indices are written as JSON's NaN/Infinity tokens, which Python reads back
    # exactly; they mark a failed run, never a ranking value.
    return json.dumps(record) + "\n"


#: Longest error text a logged outcome may carry (the FMU's reasons are a few lines).
MAX_ERROR_CHARS = 4000
#: Relative slack of a logged design variable outside its bounds (the unit-cube mapping rounds).
_BOUND_SLACK = 1e-9


def invalid_log(log: list, bounds: list) -> str | None:
    """Why the evaluation ``log`` of a checkpoint cannot be this run's (None when it can).

    Every line is ``{"x", "indices", "error"}``: ``x`` the design, finite and inside
    ``bounds`` (``[low, high]`` per variable); a success has no error and the same index
    names as every other success, each a finite number >= 0 (every index of a run is a mean
    of squares, fourth powers, peaks or fractions of time); a failure has ``indices`` null and
    a non-empty error. No design appears twice (the evaluator simulates each once).
    """
    names = None
    seen = set()
    for i, o in enumerate(log, start=2):  # line 1 is the header
        where = f"line {i}"
        if not (isinstance(o, dict) and set(o) == {"x", "indices", "error"}):
            return f"{where} is not an evaluation"
        x, indices, error = o["x"], o["indices"], o["error"]
        if not (isinstance(x, list) and len(x) == len(bounds)
                and all(_number(v) and math.isfinite(v) for v in x)):
            return f"{where}: x is not {len(bounds)} finite numbers"
        for v, (lo, hi) in zip(x, bounds):
            slack = _BOUND_SLACK * max(abs(lo), abs(hi), 1.0)
            if not lo - slack <= v <= hi + slack:
                return f"{where}: x = {v:.6g} lies outside its bounds [{lo:g}, {hi:g}]"
        key = tuple(float(v).hex() for v in x)  # -0.0 and 0.0 are two designs to the evaluator
        if key in seen:
            return f"{where}: the design is logged twice"
        seen.add(key)
        if not isinstance(error, str) or len(error) > MAX_ERROR_CHARS:
            return f"{where}: error is not a text of at most {MAX_ERROR_CHARS} characters"
        if indices is None:
            if not error:
                return f"{where}: a failed run without its reason"
            continue
        if error or not isinstance(indices, dict) or not indices:
            return f"{where}: indices are not a table of a successful run"
        for k, v in indices.items():
            if not (isinstance(k, str) and _number(v) and math.isfinite(v) and v >= 0.0):
                return f"{where}: index {k!r} = {v!r} is not a finite number >= 0"
        if names is None:
            names = set(indices)
        elif set(indices) != names:
            return f"{where}: its index names differ from the other lines'"
    return None


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)
