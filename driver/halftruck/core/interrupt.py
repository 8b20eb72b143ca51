"""Graceful Ctrl-C / SIGTERM: ask long runs to stop at the next safe point, and end the
process within seconds however far that point is.

A KeyboardInterrupt raised by the default handler can land inside the FMU's Python slave, where
pythonfmu turns it into fmi2Fatal and destroys the instance. So the CLI installs handlers that
only set a flag; the evaluator checks it before each batch of simulations (no FMU call is under
way then) and the GA after each generation's checkpoint, the sweep between points. The
optimisation writes its checkpoint on the way out, so no finished simulation is lost. Workers
still computing are given :data:`STOP_GRACE` seconds, then stopped with their pool.

One signal is enough: a single run can be a day of driving, and the next safe point that far
away. If the process has not ended :data:`HARD_STOP_AFTER` seconds after the first signal, it
ends itself: its worker processes are killed, the reason is printed, and it exits with 130.
What a checkpoint holds stays (every file is written atomically); the run in progress is
lost. A second signal interrupts at once.
"""

from __future__ import annotations

import os
import signal
import sys
import threading

STOP = threading.Event()

#: Seconds the jobs under way may take to finish after a stop request (Ctrl-C, SIGTERM) before
#: they are abandoned: the workers are stopped with the pool, and what was finished is kept.
STOP_GRACE = 10.0
#: Seconds after the first signal at which a process still running ends itself.
HARD_STOP_AFTER = STOP_GRACE + 5.0

#: What the hard stop says is kept (the command's own note, see :func:`set_note`).
_note = ["nothing is kept"]
_timer: list = []


class Interrupted(BaseException):
    """A checkpointed loop's own stop (``stop_after`` in tests of resume). Not an Exception:
    pygad logs and swallows those."""


def set_note(text: str) -> None:
    """What the command keeps when it is stopped (printed by the hard stop too)."""
    _note[0] = text


def _descendants(pid: int) -> list[int]:
    """Every process below ``pid`` (children first), from /proc."""
    children: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat", "rb") as fh:
                fields = fh.read().rsplit(b")", 1)[1].split()
            children.setdefault(int(fields[1]), []).append(int(entry))
        except (OSError, IndexError, ValueError):
            continue  # ended meanwhile
    out, todo = [], [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            out.append(child)
            todo.append(child)
    return out


def _hard_stop() -> None:
    for pid in _descendants(os.getpid()):
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass
    try:
        sys.stderr.write(f"halftruck: interrupted; no safe point was reached within "
                         f"{HARD_STOP_AFTER:g} s of the stop request, so the run in progress "
                         f"was abandoned; {_note[0]}\n")
        sys.stderr.flush()
    finally:
        os._exit(130)


def _handler(signum, frame):
    if STOP.is_set():
        raise KeyboardInterrupt
    STOP.set()
    if not _timer:
        timer = threading.Timer(HARD_STOP_AFTER, _hard_stop)
        timer.daemon = True
        timer.start()
        _timer.append(timer)


def install() -> None:
    """Route SIGINT and SIGTERM to the flag (main thread only)."""
    STOP.clear()
    while _timer:
        _timer.pop().cancel()
    signal.signal(signal.SIGINT, _handler)
    signal.signal(signal.SIGTERM, _handler)


def check() -> None:
    """Raise KeyboardInterrupt when a stop was requested."""
    if STOP.is_set():
        raise KeyboardInterrupt
