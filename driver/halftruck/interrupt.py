"""Graceful Ctrl-C / SIGTERM: ask long runs to stop at the next safe point.

A KeyboardInterrupt raised by the default handler can land inside the FMU's Python slave, where
pythonfmu turns it into fmi2Fatal and destroys the instance. So the CLI installs handlers that
only set a flag; the GA checks it after each generation (after its checkpoint is written), the
sweep between points, verification between batches. A second signal interrupts at once.
"""

from __future__ import annotations

import signal
import threading

STOP = threading.Event()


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
