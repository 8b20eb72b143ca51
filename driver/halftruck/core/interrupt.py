"""Graceful Ctrl-C / SIGTERM: ask long runs to stop at the next safe point.

A KeyboardInterrupt raised by the default handler can land inside the FMU's Python slave, where
pythonfmu turns it into fmi2Fatal and destroys the instance. So the CLI installs handlers that
only set a flag; the evaluator checks it before each batch of simulations (no FMU call is under
way then) and the GA after each generation's checkpoint, the sweep between points. The
optimisation writes its checkpoint on the way out, so no finished simulation is lost. A second
signal interrupts at once.
"""

from __future__ import annotations

import signal
import threading

STOP = threading.Event()


class Interrupted(BaseException):
    """A checkpointed loop's own stop (``stop_after`` in tests of resume). Not an Exception:
    pygad logs and swallows those."""


def _handler(signum, frame):
    if STOP.is_set():
        raise KeyboardInterrupt
    STOP.set()


def install() -> None:
    """Route SIGINT and SIGTERM to the flag (main thread only)."""
    STOP.clear()
    signal.signal(signal.SIGINT, _handler)
    signal.signal(signal.SIGTERM, _handler)


def check() -> None:
    """Raise KeyboardInterrupt when a stop was requested."""
    if STOP.is_set():
        raise KeyboardInterrupt
