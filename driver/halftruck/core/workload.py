"""A study's size before it starts: how many runs, how many seconds of driving in all, and the
limit above which a study is refused rather than left to run for days.

The unit is the simulated second (one second of the truck's driving), which the FMU computes
at about 1900 simulated seconds per CPU second on these machines (an ISO road at 80 km/h,
index-only runs of 200 s and 1000 s through FmuRunner: 1774 and 1935). The limit,
:data:`MAX_SIMULATED_S`, is 2e7 s of driving: about three CPU-hours here, 20 times the
``speeds`` defaults (4.5e5 s). ``--max-simulated`` raises it for a study meant to be that long.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from halftruck.core.errors import UsageError

#: Most seconds of driving one study simulates unless ``--max-simulated`` allows more.
MAX_SIMULATED_S = 2e7
#: Simulated seconds per CPU second, measured on these machines (for the estimate shown).
SIMULATED_PER_CPU_S = 1900.0


@dataclass(frozen=True)
class Workload:
    """A study's size.

    Attributes
    ----------
    runs : int
        Simulations.
    simulated_s : float
        Seconds of driving they simulate in all [s].
    """

    runs: int
    simulated_s: float

    def text(self) -> str:
        cpu = self.simulated_s / SIMULATED_PER_CPU_S
        cost = (f"{cpu:.2g} CPU-seconds" if cpu < 120 else f"{cpu / 60:.3g} CPU-minutes"
                if cpu < 7200 else f"{cpu / 3600:.3g} CPU-hours")
        return (f"{self.runs} runs, {self.simulated_s:.3g} s of driving in all (about {cost} "
                f"at {SIMULATED_PER_CPU_S:g} simulated s per CPU second)")


def check_workload(workload: Workload, what: str, limit: float | None = None,
                   remedy: str = "") -> Workload:
    """``workload`` when it is within ``limit`` simulated seconds (default
    :data:`MAX_SIMULATED_S`); else one line naming its size, the limit and ``remedy``.

    Raises
    ------
    UsageError
    """
    limit = MAX_SIMULATED_S if limit is None else limit
    if not (math.isfinite(workload.simulated_s) and workload.simulated_s <= limit):
        raise UsageError(f"{what} would be {workload.text()}; the limit is {limit:.3g} s of "
                         f"driving{': ' + remedy if remedy else ''} (or raise it with "
                         f"--max-simulated)")
    return workload


def max_simulated(text: str) -> float:
    """``--max-simulated`` checked: a finite number of seconds > 0."""
    import argparse

    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"--max-simulated must be a finite number of seconds "
                                         f"> 0, got {text!r}")
    return value
