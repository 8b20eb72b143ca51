"""Local refinement of a design: COBYLA from the GA's best (like MATLAB ga's HybridFcn).

The COBYLA is NLopt's (``LN_COBYLA``: Powell's algorithm, compiled C): scipy's is a pure-Python
port since scipy 1.16, whose own arithmetic cost 47 s of CPU per default sweep, more than the
sweep's refinement simulations themselves.
"""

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
    import nlopt

    problem = evaluator.problem
    used_before = evaluator.simulations
    t0, sims_before = time.monotonic(), evaluator.executor.sim_seconds
    scipy_view = ScipyAdapter(evaluator)
    n = problem.n_var
    opt = nlopt.opt(nlopt.LN_COBYLA, n)
    opt.set_lower_bounds(np.zeros(n))
    opt.set_upper_bounds(np.ones(n))
    opt.set_min_objective(lambda u, grad: scipy_view.objective(np.array(u)))
    count = len(scipy_view.constraint_names)

    def constraints(result, u, grad):  # NLopt's form: every entry <= 0 when met, as ours
        result[:] = scipy_view.constraints(np.array(u))

    opt.add_inequality_mconstraint(constraints, np.zeros(count))
    opt.set_initial_step(COBYLA_OPTIONS["rhobeg"])
    opt.set_xtol_abs(COBYLA_OPTIONS["tol"])
    opt.set_maxeval(budget)
    u0 = np.clip(problem.to_unit(start.x), 0.0, 1.0)
    try:
        best = scipy_view.designs(np.asarray(opt.optimize(u0), dtype=float))[0]
    except nlopt.RoundoffLimited:  # stopped by rounding: the best point it visited counts
        best = evaluator.best()
    # COBYLA may end marginally infeasible: then the best feasible point it visited counts.
    if not best.feasible:
        best = evaluator.best()
    accepted = best.feasible and best.road_damage < start.road_damage
    return Refinement(design=best, accepted=bool(accepted), method="COBYLA",
                      evaluations=evaluator.simulations - used_before,
                      improvement_pct=100.0 * (start.road_damage - best.road_damage)
                      / start.road_damage, wall_time_s=time.monotonic() - t0,
                      sim_seconds=evaluator.executor.sim_seconds - sims_before)
