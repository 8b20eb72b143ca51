"""The terminal progress line of a running optimisation."""

from __future__ import annotations

import sys
import time

from halftruck.records.design import Design


class Progress:
    """One updating line per run on stderr when it is a TTY (or ``enabled``); else silent.

    :meth:`close` ends the line; it is safe to call more than once, so every exit path
    (finish, interrupt, failure) can call it.
    """

    def __init__(self, label: str, total: int, enabled: bool | None = None):
        self.label = label
        self.total = total
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self.t0 = time.monotonic()
        self.start_gen = None
        self._open = False

    def update(self, gen: int, best: Design | None) -> None:
        """Generation ``gen`` done; ``best`` is the best single-objective design so far."""
        if best is not None and best.feasible:
            text = f"best {best.road_damage:.4e} N^4"
        elif best is not None:
            text = f"no feasible yet (violation {best.violation:.3g})"
        else:
            text = ""
        self.show(gen, text)

    def show(self, gen: int, text: str) -> None:
        """Generation ``gen`` done, with ``text`` (the run's figure of merit) on the line."""
        if not self.enabled:
            return
        if self.start_gen is None:
            self.start_gen = gen - 1
        done = gen - self.start_gen
        rate = (time.monotonic() - self.t0) / max(done, 1)
        eta = rate * (self.total - gen)
        sys.stderr.write(f"\r{self.label}: gen {gen}/{self.total} {text}  ETA {eta:5.0f} s ")
        sys.stderr.flush()
        self._open = True

    def close(self) -> None:
        if self._open:
            sys.stderr.write("\n")
            sys.stderr.flush()
            self._open = False
