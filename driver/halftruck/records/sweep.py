"""The record of a sweep (``sweep.json``): its points, the study's initial set-ups, the
comparisons and conclusions drawn from them, the DE verification and the standards check."""

from __future__ import annotations

from dataclasses import dataclass, field

from halftruck.records.results import OptimizationResult
from halftruck.records.serial import Record


@dataclass
class SweepRecord(Record):
    """``sweep.json``.

    Attributes
    ----------
    modes : list of str
        The modes the sweep ran, in order.
    points : list of OptimizationResult
        Every point's result, without the GA's per-generation history (in ``points/*``).
    initial_setup : dict
        The study's initial set-up of each suspension per mode and road (indices).
    comparisons : dict
        The study's Tables 7/8/11 comparisons in this run's numbers.
    conclusions : list
        Which of the study's conclusions hold, and by how much.
    verify : dict or None
        ``halftruck verify``'s DE gap per point, once it ran.
    standards : dict or None
        The optima on an ISO 8608 road and their Annex II verdicts.
    """

    modes: list[str]
    points: list[OptimizationResult]
    initial_setup: dict
    comparisons: dict = field(default_factory=dict)
    conclusions: list = field(default_factory=list)
    verify: dict | None = None
    standards: dict | None = None

    def to_dict(self) -> dict:
        d = super().to_dict()
        for point in d["points"]:  # the history is in each point's own result.json
            if point.get("ga"):
                point["ga"].pop("history", None)
        return d
