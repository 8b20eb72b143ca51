"""``halftruck verify``: the GA's gap to an independent global optimiser at every sweep point.

scipy's ``differential_evolution`` gets the same objective and constraints through the one
scipy adapter (:class:`~halftruck.optim.evaluation.ScipyAdapter`; constraints as
``NonlinearConstraint``, which it handles by feasibility first, like our ranking), a larger
budget, and the same COBYLA polish as our refinement. Populations are evaluated in one batch
through the executor (``vectorized=True``). Verification keeps no checkpoint: an interrupted
one starts over.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from halftruck.core.errors import HalftruckError, UsageError
from halftruck.core.settings import check_seed
from halftruck.execution.executors import map_tasks
from halftruck.optim.evaluation import Evaluator, ScipyAdapter
from halftruck.optim.problem import ProblemError, SuspensionProblem
from halftruck.optim.refinement import refine
from halftruck.records.results import OptimizationResult
from halftruck.records.sweep import SweepRecord
from halftruck.storage.files import FolderLock, read_json_file, write_json
from halftruck.storage.run_folder import check_model


class SweepFileError(HalftruckError, ValueError):
    """A sweep folder whose ``sweep.json`` is missing or malformed."""


def load_sweep(sweep_dir: Path) -> tuple[list[OptimizationResult], dict]:
    """The point results and initial set-ups of a finished sweep's ``sweep.json``."""
    path = Path(sweep_dir) / "sweep.json"
    if not path.is_file():
        raise SweepFileError(f"{sweep_dir}: no sweep.json (run halftruck sweep --out "
                             f"{sweep_dir})")
    try:
        record = SweepRecord.from_dict(read_json_file(path))
        results = record.points
        for r in results:
            SuspensionProblem.from_description(r.problem)
        initial = record.initial_setup
    except (ValueError, TypeError, KeyError, AttributeError, RecursionError,
            ProblemError) as exc:
        raise SweepFileError(f"{path} is not a halftruck sweep result ({type(exc).__name__}: "
                             f"{exc}); run the sweep again") from None
    if not results:
        raise SweepFileError(f"{path} holds no points")
    return results, initial


#: Largest differential-evolution population per design variable (scipy's default is 15; a
#: generation of 6 variables at the largest is 6000 simulations) and most generations.
MAX_POPSIZE = 1000
MAX_DE_ITERATIONS = 100_000


def check_de(seed: int, popsize: int, maxiter: int) -> None:
    """The differential-evolution settings of ``verify`` and ``verify-front``, checked."""
    if not 1 <= popsize <= MAX_POPSIZE:
        raise UsageError(f"--popsize {popsize} must be in [1, {MAX_POPSIZE}]")
    if not 1 <= maxiter <= MAX_DE_ITERATIONS:
        raise UsageError(f"--maxiter {maxiter} must be in [1, {MAX_DE_ITERATIONS}]")
    check_seed(seed, "--seed")


def run_de(scipy_view: ScipyAdapter, *, seed: int, popsize: int, maxiter: int):
    """scipy's differential evolution on ``scipy_view`` (its constraints as one
    ``NonlinearConstraint``, handled feasibility first; whole populations per executor call);
    returns the design of its answer."""
    from scipy.optimize import NonlinearConstraint, differential_evolution

    res = differential_evolution(scipy_view.objective, scipy_view.bounds,
                                 constraints=NonlinearConstraint(scipy_view.constraints,
                                                                 -np.inf, 0.0),
                                 popsize=popsize, maxiter=maxiter, tol=1e-10, seed=seed,
                                 polish=False, vectorized=True, updating="deferred",
                                 init="sobol")
    return scipy_view.designs(np.asarray(res.x))[0]


def de_optimum(problem: SuspensionProblem, executor, *, seed: int = 1, popsize: int = 15,
               maxiter: int = 60, polish_evaluations: int = 150) -> dict:
    """Differential evolution (+ COBYLA polish) on ``problem``; returns its best design."""
    ev = Evaluator(problem, executor)
    scipy_view = ScipyAdapter(ev)
    best = run_de(scipy_view, seed=seed, popsize=popsize, maxiter=maxiter)
    record = {"de_road_damage": best.road_damage if best.feasible else None,
              "de_feasible": best.feasible, "de_simulations": ev.simulations,
              "de_params": best.params}
    if best.feasible:
        pol = refine(ev, best, polish_evaluations)
        if pol.accepted:
            record["de_road_damage"] = pol.design.road_damage
            record["de_params"] = pol.design.params
        record["de_simulations"] = ev.simulations
    return record


def verify_sweep(sweep_dir: Path, executor, *, log=print, **de_kw) -> dict:
    """Verify every feasible point of a finished sweep; rewrite its tables and report."""
    from halftruck.reports.sweep_report import write_outputs

    sweep_dir = Path(sweep_dir)
    with FolderLock(sweep_dir):  # a sweep writing the same folder must not race with us
        results, initial = load_sweep(sweep_dir)
        for r in results:
            check_model(r.model, executor.model_id, sweep_dir / "sweep.json")
        out = _verify_points(results, executor, log, de_kw)
        write_json(sweep_dir / "verify.json", out)
        write_outputs(sweep_dir, results, initial, verify=out)
    return out


def _verify_points(results, executor, log, de_kw) -> dict:
    """Every feasible point's DE check as one job (:func:`~halftruck.execution.executors.map_tasks`:
    on a pool each worker runs whole checks); the records do not depend on where they ran."""
    out = {}
    todo = []
    for i, r in enumerate(results, 1):
        key = r.point_key
        if r.feasible:
            todo.append((i, key, r))
        out[key] = {"skipped": "infeasible point"}

    def done(index, rec):
        i, key, r = todo[index]
        de = rec["de_road_damage"]
        if de:
            rec["ga_gap_pct"] = 100.0 * (r.ga.design.road_damage - de) / de
            rec["refined_gap_pct"] = 100.0 * (r.design.road_damage - de) / de
            log(f"[{i}/{len(results)}] {key}: DE {de:.5g} N^4, GA gap {rec['ga_gap_pct']:+.3f} "
                f"%, GA+refine gap {rec['refined_gap_pct']:+.3f} % ({rec['de_simulations']} "
                f"sims)")
        else:
            log(f"[{i}/{len(results)}] {key}: DE found no feasible design "
                f"({rec['de_simulations']} sims)")

    # The problems themselves go to the workers, not their descriptions: a profile road then
    # travels by value instead of as a path a remote worker cannot open.
    records = map_tasks(executor, de_point,
                        [(SuspensionProblem.from_description(r.problem), de_kw)
                         for _, _, r in todo],
                        on_done=done)
    for (_, key, _), rec in zip(todo, records):
        out[key] = rec
    return out


def de_point(executor, item, log) -> dict:
    """:func:`de_optimum` of one sweep point's problem (a job of ``verify``)."""
    problem, de_kw = item
    return de_optimum(problem, executor, **de_kw)
