"""The record of a speed and road study (``speeds.json``): one design on roads x speeds."""

from __future__ import annotations

from dataclasses import dataclass, field

from halftruck_phys.parameters import SUSPENSION_NAMES

from halftruck.core.modes import mode_of
from halftruck.records.serial import Record


@dataclass
class SpeedPoint:
    """One road and speed of the study.

    Attributes
    ----------
    road : str
    speed_kmh : float
    indices : dict or None
        Index name -> ``{"mean", "ci95", "realizations"}`` over the realisations
        (:func:`halftruck.model.realizations.interval`; ``ci95`` None for a deterministic road).
    error : str
        Why the point has no indices (a realisation failed).
    exact : dict or None
        The exact stationary figures of a linear design on an ISO road (``spectral``).
    """

    road: str
    speed_kmh: float
    indices: dict | None
    error: str = ""
    exact: dict | None = None

    def mean(self, name: str) -> float:
        return self.indices[name]["mean"]

    def to_dict(self) -> dict:
        """A row of speeds.json: road, speed, every index's mean and interval, exact figures."""
        return {"road": self.road, "speed_kmh": self.speed_kmh, **(self.indices or {}),
                "error": self.error, "exact": self.exact}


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
        Road length of every run [m]; None when ``duration_s`` fixes the time instead.
    duration_s : float or None
        Simulated time of every run [s] when fixed.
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
                "suspension": {k: self.params[k] for k in SUSPENSION_NAMES}}

    def stop_time(self, speed_kmh: float) -> float:
        """Simulated time of the runs at ``speed_kmh`` [s]."""
        return self.duration_s if self.duration_s else self.length_m / (speed_kmh / 3.6)
