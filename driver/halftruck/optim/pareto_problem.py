"""The multi-objective suspension problem, independent of any optimiser (like pymoo's ``Problem``).

The same design variables, bounds, fixed parameters and constraints as the single-objective
:class:`~halftruck.optim.problem.SuspensionProblem` (static deflection <= s, dynamic travel <= the
travel limit, optionally Annex II's linearised conditions), with 2 or 3 objectives from
:data:`~halftruck.optim.objectives.OBJECTIVES` instead of the road damage alone. Designs are
:class:`~halftruck.records.design.Design` records from the one evaluator, so everything the
single-objective study knows about a design (indices, constraints, failures) carries over.
"""

from __future__ import annotations

import math

import numpy as np

from halftruck.optim.objectives import OBJECTIVES, parse_objectives
from halftruck.optim.problem import ProblemError, SuspensionProblem
from halftruck.records.design import Design

#: Scaled objective given to the optimiser for a failed run; never ranked (a failed run
#: carries the failed-run violation, and the constrained ranking never compares the
#: objectives of infeasible designs), but pymoo wants finite numbers.
FAILED_SCALED = 1e30


class ParetoProblem:
    """Minimise 2 or 3 objectives of the FMU over the suspension design variables.

    Parameters
    ----------
    base : SuspensionProblem
        Variables, bounds, fixed parameters, road, duration and constraints.
    objectives : str or sequence of str
        Names from :data:`~halftruck.optim.objectives.OBJECTIVES`, 2 or 3 of them.
    """

    def __init__(self, base: SuspensionProblem, objectives):
        try:
            self.objective_names = parse_objectives(objectives)
        except ValueError as exc:
            raise ProblemError(str(exc)) from None
        self.base = base
        self.objectives = tuple(OBJECTIVES[n] for n in self.objective_names)

    @property
    def n_obj(self) -> int:
        return len(self.objectives)

    @property
    def n_var(self) -> int:
        return self.base.n_var

    @property
    def constraint_names(self) -> tuple:
        return self.base.constraint_names

    def values(self, design: Design) -> dict:
        """Objective name -> value in its unit (``nan`` for a failed run)."""
        if design.error:
            return {o.name: math.nan for o in self.objectives}
        return {o.name: o.value(design.indices) for o in self.objectives}

    def scaled(self, design: Design) -> np.ndarray:
        """The objective vector the optimiser sees (log10 where the objective says so)."""
        vals = self.values(design)
        out = np.array([o.scaled(vals[o.name]) for o in self.objectives])
        return np.where(np.isfinite(out), out, FAILED_SCALED)

    def usable(self, design: Design, scaled=None) -> bool:
        """Feasible, and every objective a finite number the optimiser can rank (``scaled``:
        :meth:`scaled` of the design, when the caller has it)."""
        scaled = self.scaled(design) if scaled is None else scaled
        return design.feasible and bool(np.all(scaled < FAILED_SCALED))

    def constraint_vector(self, design: Design, scaled=None) -> np.ndarray:
        """The ``g <= 0`` values in :attr:`constraint_names` order; a failed run violates each
        one by the failed-run violation, and a run whose objectives cannot be ranked counts
        as violating by 1 (``scaled`` as for :meth:`usable`)."""
        from halftruck.optim.problem import FAILED_VIOLATION

        g = np.array([design.constraints.get(c, math.nan) for c in self.constraint_names])
        if design.error:
            return np.full(len(g), FAILED_VIOLATION)
        g = np.where(np.isfinite(g), g, 1.0)
        scaled = self.scaled(design) if scaled is None else scaled
        if not np.all(scaled < FAILED_SCALED):
            g = np.maximum(g, 1.0)
        return g

    def describe(self) -> dict:
        """The base problem's record with the objectives (see :meth:`from_description`)."""
        return {**self.base.describe(), "objectives": list(self.objective_names)}

    @classmethod
    def from_description(cls, desc: dict) -> "ParetoProblem":
        try:
            base = {k: v for k, v in desc.items() if k != "objectives"}
            return cls(SuspensionProblem.from_description(base), desc["objectives"])
        except (KeyError, TypeError, AttributeError) as exc:
            raise ProblemError(f"front problem record is incomplete or malformed "
                               f"({exc!r})") from None
