"""The record of a speed and road study (``speeds.json``): one design on roads x speeds."""

from __future__ import annotations

from dataclasses import dataclass, field


from halftruck.core.modes import mode_of
from halftruck.records.serial import Record
from halftruck.records.suspension import fitted_suspension


@dataclass
class SpeedPoint:
    """One road and speed of the study.

    Attributes
    ----------
    road : str
    speed_kmh : float
    indices : dict or None
        Index name -> the pooled ``{"mean", "ci95", "realizations", "pooled"}`` over the
        realisations (:func:`halftruck.model.realizations.interval`; ``ci95`` None for a
        deterministic road).
    error : str
        Why the point has no indices (a realisation failed).
    exact : dict or None
        The exact stationary figures of a linear design on an ISO road (``spectral``).
    lead_in_m : float
        Road driven before the analysed record [m].
    record_s : float
        The analysed record [s].
    plan : dict or None
        The :class:`~halftruck.model.record_plan.RecordPlan` of a random road, as JSON data.
    """

    road: str
    speed_kmh: float
    indices: dict | None
    error: str = ""
    exact: dict | None = None
    lead_in_m: float = 0.0
    record_s: float = 0.0
    plan: dict | None = None

    def mean(self, name: str) -> float:
        return self.indices[name]["mean"]

    def to_dict(self) -> dict:
        """A row of speeds.json: road, speed, every index's pooled figure and interval, the
        record and the exact figures."""
        return {"road": self.road, "speed_kmh": self.speed_kmh, **(self.indices or {}),
                "error": self.error, "exact": self.exact, "lead_in_m": self.lead_in_m,
                "record_s": self.record_s, "record": self.plan}


@dataclass
class SpeedStudy(Record):
    """A design on several roads and speeds.

    Attributes
    ----------
    params : dict
        Every FMU parameter of the design except road and speed [SI].
    roads : list of str
        Road specifications, in order.
    speeds_kmh : list of float
    length_m : float or None
        Analysed road length of every run [m] when given (None: planned per point, or
        ``duration_s``).
    duration_s : float or None
        Analysed time of every run [s] when given.
    realizations : int
        Realisations per point on a random road.
    points : list of SpeedPoint
        Road-major, speeds in order.
    wall_time_s : float
    model : str
        SHA-256 of the FMU.
    """

    params: dict
    roads: list
    speeds_kmh: list
    length_m: float | None
    duration_s: float | None
    realizations: int = 1
    points: list = field(default_factory=list)
    wall_time_s: float = 0.0
    model: str = ""

    def json_extra(self) -> dict:
        return {"mode": mode_of(self.params),
                "suspension": fitted_suspension(self.params)}


