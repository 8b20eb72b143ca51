"""Local refinement of a design: COBYLA from the GA's best (like MATLAB ga's HybridFcn)."""

from __future__ import annotations

import time

import numpy as np

from halftruck.optim.evaluation import Evaluator, ScipyAdapter
from halftruck.optim.problem import ProblemError
from halftruck.records.design import Design
from halftruck.records.results import Refinement


#: COBYLA's settings on the unit cube, for every local polish.
COBYLA_OPTIONS = {"rhobeg": 0.05, "tol": 1e-7}


def check_budget(budget: int, n_var: int) -> None:
    """Refuse a refinement budget below COBYLA's least, ``n_var + 2`` simulations (scipy would
    raise it silently, with a warning, and the run would not keep its budget)."""
    if budget < n_var + 2:
        raise ProblemError(f"refine_evaluations = {budget} must be >= {n_var + 2} for "
                           f"{n_var} design variables (COBYLA's least: n + 2)")


def refine(evaluator: Evaluator, start: Design, budget: int) -> Refinement:
    """COBYLA from ``start`` on the unit cube with the log of the road damage as objective.

    Parameters
    ----------
    evaluator : Evaluator
        Of the problem; its cache answers designs seen before without simulating.
    start : Design
        A feasible design.
    budget : int
        Most COBYLA iterations (each one simulation at most).

    Returns
    -------
    Refinement
        ``accepted`` when the result is feasible and strictly better than ``start``.
    """
    from scipy.optimize import minimize

    problem = evaluator.problem
    used_before = evaluator.simulations
    t0, sims_before = time.monotonic(), evaluator.executor.sim_seconds
    scipy_view = ScipyAdapter(evaluator)
    res = minimize(scipy_view.objective, problem.to_unit(start.x), method="COBYLA",
                   constraints=scipy_view.cobyla_constraints(), bounds=scipy_view.bounds,
                   options=COBYLA_OPTIONS | {"maxiter": budget})
    best = scipy_view.designs(np.asarray(res.x))[0]
    # COBYLA may end marginally infeasible: then the best feasible point it visited counts.
    if not best.feasible:
        best = evaluator.best()
    accepted = best.feasible and best.road_damage < start.road_damage
    return Refinement(design=best, accepted=bool(accepted), method="COBYLA",
                      evaluations=evaluator.simulations - used_before,
                      improvement_pct=100.0 * (start.road_damage - best.road_damage)
                      / start.road_damage, wall_time_s=time.monotonic() - t0,
                      sim_seconds=evaluator.executor.sim_seconds - sims_before)
