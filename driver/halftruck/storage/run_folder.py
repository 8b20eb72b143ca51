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
from halftruck.storage.files import (FolderLock, atomic_write, check_output_dir, ensure_output_dir,
                                     save_figure, write_json)

CHECKPOINT = "checkpoint.json"
RESULT = "result.json"
#: A checkpoint of halftruck before 0.2: a pickle, which is never loaded (it could run code).
LEGACY_CHECKPOINT = "checkpoint.pkl"
CHECKPOINT_FORMAT = "halftruck-checkpoint"
CHECKPOINT_VERSION = 2


class RunFolderError(HalftruckError, ValueError):
    """A folder that holds something else than this run's files; the message says what."""


def identity(problem_desc: dict, settings: dict, model: str) -> dict:
    """What defines a run: problem, resolved GA settings, model hash (canonical JSON data)."""
    return json.loads(json.dumps(jsonable({"problem": problem_desc, "settings": settings,
                                           "model": model}), sort_keys=True))


class RunFolder:
    """The folder of one run with identity ``ident`` (see :func:`identity`).

    ``result_name`` and ``result_type`` (a record with ``from_dict``, ``to_dict`` and the
    ``problem``, ``settings`` and ``model`` of its identity) are those of the run's final record:
    ``result.json`` / :class:`OptimizationResult` for ``optimize``, ``front.json`` /
    :class:`~halftruck.records.front.ParetoResult` for ``pareto``.
    """

    def __init__(self, path: Path, ident: dict, result_name: str = RESULT,
                 result_type=OptimizationResult):
        self.path = Path(path)
        self.ident = ident
        self.result_name = result_name
        self.result_type = result_type
        self.lock = FolderLock(self.path)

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
        check_output_dir(self.path, flag="")
        if not self.lock.held:  # another run at work here is the first thing to say
            self.lock.check_free()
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
            result = self.result_type.from_dict(json.loads(path.read_text()))
        except (ValueError, TypeError, KeyError, AttributeError, UnicodeDecodeError) as exc:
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
            lines = path.read_text().split("\n")
            if len(lines) > 1 and lines[-1]:
                lines = lines[:-1]  # torn by a crash during an append: never acknowledged
            header = json.loads(lines[0])
            log = [json.loads(line) for line in lines[1:] if line]
        except (ValueError, UnicodeDecodeError):
            raise bad from None
        if not (isinstance(header, dict) and header.get("format") == CHECKPOINT_FORMAT
                and header.get("version") == CHECKPOINT_VERSION):
            raise bad
        if header.get("identity") != self.ident:
            raise RunFolderError(f"{path} belongs to a different run (problem, GA settings or "
                                 f"FMU differ); use another output folder")
        n_var = len(self.ident["problem"]["bounds"])
        if not all(_valid_outcome(o, n_var) for o in log):
            raise bad
        return log

    # -- writing --------------------------------------------------------------------------------
    def prepare(self) -> None:
        """Create the folder, prove it writable and take its lock (released by :meth:`close`)."""
        ensure_output_dir(self.path)
        self.lock.acquire()

    def close(self) -> None:
        self.lock.release()

    def write_checkpoint(self, outcomes: list[dict]) -> None:
        """Replace the checkpoint with ``outcomes`` (atomically)."""
        header = {"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION,
                  "identity": self.ident}
        atomic_write(self.path / CHECKPOINT, "".join(_line(o) for o in [header, *outcomes]))

    def append_checkpoint(self, outcomes: list[dict]) -> None:
        """Add ``outcomes`` to the checkpoint this run wrote (durably, never via a link)."""
        fd = os.open(self.path / CHECKPOINT, os.O_WRONLY | os.O_APPEND | os.O_NOFOLLOW)
        with os.fdopen(fd, "w") as fh:
            fh.write("".join(_line(o) for o in outcomes))
            fh.flush()
            os.fsync(fh.fileno())

    def write_result(self, result, figure=None) -> None:
        """The final record (and the convergence figure), then drop the checkpoint."""
        write_json(self.path / self.result_name, result.to_dict())
        if figure is not None:
            save_figure(figure, self.path / "convergence.png")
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


def _valid_outcome(o, n_var: int) -> bool:
    if not (isinstance(o, dict) and set(o) == {"x", "indices", "error"}):
        return False
    x, indices, error = o["x"], o["indices"], o["error"]
    if not (isinstance(x, list) and len(x) == n_var
            and all(_number(v) and math.isfinite(v) for v in x)):
        return False
    if not isinstance(error, str):
        return False
    if indices is None:
        return bool(error)
    return isinstance(indices, dict) and all(
        isinstance(k, str) and _number(v) for k, v in indices.items())


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)
