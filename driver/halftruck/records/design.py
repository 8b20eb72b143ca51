"""The design record: one suspension design with everything the study judges it by.

Optimisation, refinement, the sweep, verification, plots and reports all pass :class:`Design`
objects; ``to_dict``/``from_dict`` are its JSON form.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from halftruck.records.serial import Record


@dataclass
class Design(Record):
    """One evaluated design.

    Attributes
    ----------
    x : list[float]
        Design variables [SI] in the problem's variable order.
    params : dict[str, float]
        The six FMU suspension parameters k1 [N/m], k2 [N/m^3], k3 [N/m], k4 [N/m^3],
        c_sf, c_sr [N s/m].
    road_damage : float
        Objective [N^4] (``nan`` when the simulation failed).
    indices : dict[str, float]
        Every index of the run (road_damage [N^4], ride_rms [m/s^2], max_defl_f [m], ...);
        empty when the simulation failed.
    static_deflection : dict[str, float]
        ``front`` and ``rear`` static suspension deflection [m].
    constraints : dict[str, float]
        Constraint name -> normalised value, feasible when ``<= 0`` (names and order from
        :data:`halftruck.optim.problem.CONSTRAINTS`); ``nan`` where the run failed.
    violation : float
        Sum of the positive constraint values (0 when feasible).
    error : str
        Why the simulation failed ("" when it did not).
    """

    x: list[float]
    params: dict[str, float]
    road_damage: float
    indices: dict[str, float] = field(default_factory=dict)
    static_deflection: dict[str, float] = field(default_factory=dict)
    constraints: dict[str, float] = field(default_factory=dict)
    violation: float = 0.0
    error: str = ""

    def json_extra(self) -> dict:
        return {"feasible": self.feasible}

    @property
    def feasible(self) -> bool:
        return self.violation == 0.0 and not self.error

    @property
    def ride_rms(self) -> float | None:
        """Unweighted RMS of the sprung-mass acceleration [m/s^2], when simulated."""
        return self.indices.get("ride_rms")

    def rank_key(self) -> tuple:
        """Smaller is better (Deb's rules): feasible by objective, then infeasible by violation."""
        if self.feasible:
            return (0, 0.0, self.road_damage)
        return (1, self.violation, math.inf)

