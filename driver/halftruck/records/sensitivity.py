"""The record of a global sensitivity study (``sensitivity.json``), with the fixed choices of its
methods that the record's numbers depend on."""

from __future__ import annotations

from dataclasses import dataclass, field

from halftruck.core.modes import mode_of
from halftruck.records.serial import Record

#: Realisations per sample on a random road (the same seeds for every sample).
SENSITIVITY_REALIZATIONS = 4

#: Outputs studied and methods run unless told otherwise.
DEFAULT_OUTPUTS = ("road_damage", "dlc", "ride_rms_w")
METHODS = ("sobol", "morris")
#: Levels of the Morris grid, and bootstrap resamples of the Sobol intervals.
MORRIS_LEVELS = 4
BOOTSTRAP = 1000


@dataclass
class SensitivityResult(Record):
    """A sensitivity study (``sensitivity.json``).

    Attributes
    ----------
    params : dict
        The design and fixed parameters (every FMU parameter, SI).
    ranges : dict
        Factor -> [low, high] (SI; ``iso_class`` as a real class number).
    outputs : list[str]
        Names from :data:`~halftruck.optim.objectives.OBJECTIVES`.
    duration_s : float
        Simulated time of every run.
    sobol : dict or None
        ``n`` (the larger base sample, 2N), ``runs``, and per output at ``N`` and ``2N``:
        factor -> ``S1``, ``S1_conf``, ``ST``, ``ST_conf`` (95 % bootstrap half-widths).
    morris : dict or None
        ``trajectories``, ``runs``, per output: factor -> ``mu_star``, ``mu_star_conf``,
        ``sigma``.
    ranking : dict
        Output -> factors by decreasing total-order index at 2N (or Morris mu* without Sobol).
    realizations : int
        Realisations per sample (1 on a deterministic road).
    noise_share : dict
        Output -> share of the sample outputs' variance that is realisation noise (None on a
        deterministic road).
    design : dict
        Output -> the design's pooled ``{"mean", "ci95", "realizations", "pooled"}``.
    lead_in_s : float
        Lead-in every run drives before its record [s].
    exact : dict or None
        Output -> the design's exact stationary value (a linear design on an ISO road).
    """

    params: dict
    ranges: dict
    outputs: list
    duration_s: float
    seed: int
    sobol: dict | None = None
    morris: dict | None = None
    ranking: dict = field(default_factory=dict)
    output_ranges: dict = field(default_factory=dict)
    model: str = ""
    wall_time_s: float = 0.0
    realizations: int = 1
    noise_share: dict = field(default_factory=dict)
    design: dict = field(default_factory=dict)
    lead_in_s: float = 0.0
    exact: dict | None = None

    def json_extra(self) -> dict:
        return {"mode": mode_of(self.params)}

    @property
    def factors(self) -> list:
        return list(self.ranges)
