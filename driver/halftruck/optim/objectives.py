"""The objectives a multi-objective study can trade off: the one name table.

Each objective is one number per simulated design, taken from the FMU's end-of-run indices
(every host computes the same ones). All are minimised and all are positive for a real run:

=============== ======================================================== =========== =======
name            what                                                     unit        scale
=============== ======================================================== =========== =======
road_damage     the study's road-damage index, sum of F_t^4 (eq. 12)     N^4         log10
road_stress     fourth-power road-stress excess of the worse axle,       --          log10
                ``max(road_stress_f, road_stress_r) - 1``
ride_rms_w      ISO 2631-1 Wk-weighted r.m.s. body acceleration          m/s^2       linear
vdv_w           ISO 2631-1 Wk-weighted vibration dose value              m/s^1.75    linear
travel          largest dynamic suspension travel of the two axles       m           linear
dlc             dynamic load coefficient of the worse axle               --          linear
=============== ======================================================== =========== =======

The *scale* is how the optimiser sees an objective: road damage and road stress are fourth
powers of a force and span decades across the design box, so NSGA's crowding distance and the
hypervolume work on their log10; the records always hold the values in their units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable


@dataclass(frozen=True)
class Objective:
    """One minimised quantity of a run.

    Attributes
    ----------
    name : str
    label : str
        Words for reports and axes.
    unit : str
    of_indices : callable
        ``indices (dict) -> float``: the value from a run's indices.
    log : bool
        Whether the optimiser works on its log10.
    pooling : str
        How it pools over realisations (:data:`halftruck.model.realizations.POOL_POWER`'s
        kinds, as the indices it comes from).
    """

    name: str
    label: str
    unit: str
    of_indices: Callable[[dict], float]
    log: bool = False
    pooling: str = "mean"

    def value(self, indices: dict) -> float:
        """The objective of a run's indices; ``nan`` when the run gave none."""
        try:
            v = float(self.of_indices(indices))
        except (KeyError, TypeError, ValueError):
            return math.nan
        return v if math.isfinite(v) else math.nan

    def scaled(self, value: float) -> float:
        """What the optimiser sees: log10 of a log objective (``nan`` when not positive)."""
        if not self.log:
            return value
        return math.log10(value) if value > 0 else math.nan

    def axis_label(self) -> str:
        return f"{self.label} [{self.unit}]" if self.unit != "-" else self.label


OBJECTIVES = {o.name: o for o in (
    Objective("road_damage", "road damage", "N^4", lambda i: i["road_damage"], log=True),
    Objective("road_stress", "road-stress excess (worse axle)", "-",
              lambda i: max(i["road_stress_f"], i["road_stress_r"]) - 1.0, log=True),
    Objective("ride_rms_w", "weighted r.m.s. acceleration a_w", "m/s^2",
              lambda i: i["ride_rms_w"], pooling="rms"),
    Objective("vdv_w", "weighted VDV", "m/s^1.75", lambda i: i["vdv_w"], pooling="dose"),
    Objective("travel", "max. suspension travel", "m",
              lambda i: max(i["max_defl_f"], i["max_defl_r"]), pooling="max"),
    Objective("dlc", "dynamic load coefficient (worse axle)", "-",
              lambda i: max(i["dlc_f"], i["dlc_r"]), pooling="rms"),
)}


def parse_objectives(text: str | list | tuple) -> tuple[str, ...]:
    """``"road_damage,ride_rms_w"`` (or a sequence of names) -> checked tuple of 2 or 3 names.

    Raises
    ------
    ValueError
        For an unknown or repeated name, or fewer than 2 / more than 3 objectives.
    """
    names = ([t.strip() for t in text.split(",") if t.strip()] if isinstance(text, str)
             else [str(t) for t in text])
    allowed = ", ".join(OBJECTIVES)
    for n in names:
        if n not in OBJECTIVES:
            raise ValueError(f"objectives: {n!r} unknown; allowed: {allowed}")
    if len(set(names)) != len(names):
        raise ValueError(f"objectives: {','.join(names)} names an objective twice")
    if not 2 <= len(names) <= 3:
        raise ValueError(f"objectives: {len(names)} given ({','.join(names) or 'none'}); "
                         f"a front takes 2 or 3 of: {allowed}")
    return tuple(names)
