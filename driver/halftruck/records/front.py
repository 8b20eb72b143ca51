"""The record of a Pareto front (``front.json``): its non-dominated designs, knee, extremes,
history and verdicts."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from halftruck.records.design import Design
from halftruck.records.serial import Record

#: The file a front's run folder holds its record in.
FRONT = "front.json"


@dataclass
class FrontPoint(Record):
    """One non-dominated design.

    Attributes
    ----------
    design : Design
    objectives : dict
        Objective name -> value in its unit.
    road_friendly : dict
        Annex II verdict of the linearised model
        (:func:`~halftruck.standards.road_friendly.linear_verdict`).
    """

    design: Design
    objectives: dict[str, float]
    road_friendly: dict


@dataclass
class ParetoResult(Record):
    """Outcome of one front (``front.json``).

    Attributes
    ----------
    message : str
    front : list[FrontPoint]
        Sorted by the first objective.
    knee : int or None
        Index into :attr:`front` of the knee design (:func:`halftruck.optim.front.knee_index`).
    extremes : dict
        Objective name -> index into :attr:`front` of the design minimising it.
    history : list[dict]
        Per generation: ``generation``, ``hypervolume`` (None before a feasible design),
        ``front_size``, ``feasible`` (in the population), ``simulations`` (cumulative).
    scale : dict
        ``ideal`` and ``nadir`` (scaled objectives) that normalise the hypervolume.
    generations_run, evaluations : int
    stalled : bool
    single_objective : dict or None
        The same problem's road-damage optimum (``design``, ``objectives``, ``message``,
        ``run_dir``) and how the front's low-damage end compares (``front_gap_pct``).
    annex : dict
        Label (``knee``, ``min <objective>``, ``single-objective``) -> simulated Annex II
        verdict of that design.
    problem, settings : dict
    model : str
    wall_time_s : float
    """

    message: str
    front: list[FrontPoint]
    knee: int | None
    extremes: dict
    history: list
    scale: dict
    generations_run: int
    evaluations: int
    stalled: bool
    problem: dict
    settings: dict
    model: str
    single_objective: dict | None = None
    annex: dict = field(default_factory=dict)
    wall_time_s: float = 0.0

    def json_extra(self) -> dict:
        # The problem's own record (SuspensionProblem) names the mode; readers want it here.
        return {"mode": self.problem.get("mode"), "objectives": self.objectives}

    @property
    def objectives(self) -> list:
        return list(self.problem["objectives"])

    def values(self) -> np.ndarray:
        """The front's objective values (n, m) in their units."""
        return np.array([[p.objectives[o] for o in self.objectives] for p in self.front])
