"""``halftruck verify-front``: an independent check of a front by the epsilon-constraint method.

At each of several *levels* -- front designs spread along the front -- scipy's differential
evolution (then a COBYLA polish from its answer, as ``verify``, also when that answer misses the
bounds: a narrow front leaves a sliver DE's population rarely lands in) minimises the front's first objective subject to
the problem's constraints and every other objective bounded by that front design's value
(``f_j <= eps_j``). A sound front leaves nothing to find: the best point ``p`` found must be within
``tolerance`` of the front, measured by the multiplicative epsilon indicator (some front design is
at most ``(1 + tolerance)`` times ``p`` in every objective,
:func:`halftruck.optim.front.epsilon_gap`). A point farther out dominates part of the front by more than
the tolerance: a failure of the front. A level where DE finds no point meeting the bounds is
reported and not counted.

The levels never include a design that minimises one of the bounded objectives: there the bound
leaves the front's own corner as the only feasible point, and DE may miss a set of measure zero.
DE and NSGA share nothing but the problem: different algorithms, seeds and code.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from halftruck.core.errors import HalftruckError, UsageError
from halftruck.optim.evaluation import Evaluator, ScipyAdapter
from halftruck.optim.front import epsilon_gap
from halftruck.optim.pareto_problem import ParetoProblem
from halftruck.optim.problem import ProblemError
from halftruck.optim.refinement import COBYLA_OPTIONS
from halftruck.records.front import FRONT, ParetoResult
from halftruck.reports.pareto_report import eps_text, write_outputs
from halftruck.storage.files import FolderLock, read_json_file, write_json
from halftruck.storage.run_folder import check_model
from halftruck.studies.verify import run_de

#: Largest allowed epsilon indicator of a DE point against the front.
TOLERANCE = 0.01


class FrontFileError(HalftruckError, ValueError):
    """A folder whose ``front.json`` is missing or malformed."""


def load_front(front_dir: Path) -> ParetoResult:
    path = Path(front_dir) / FRONT
    if not path.is_file():
        raise FrontFileError(f"{front_dir}: no {FRONT} (run halftruck pareto --out {front_dir})")
    try:
        result = ParetoResult.from_dict(read_json_file(path))
        ParetoProblem.from_description(result.problem)
    except (ValueError, TypeError, KeyError, AttributeError, RecursionError,
            ProblemError) as exc:
        raise FrontFileError(f"{path} is not a halftruck front ({type(exc).__name__}: {exc}); "
                             f"run halftruck pareto again") from None
    if len(result.front) < 2:
        raise FrontFileError(f"{path} holds {len(result.front)} front design(s); a check "
                             f"needs at least 2")
    return result


def check_levels(levels: int) -> None:
    """``--levels``: 5 to 10 levels along the front."""
    if not 5 <= levels <= 10:
        raise UsageError(f"--levels {levels} must be in [5, 10]")


def verification_levels(scaled, count: int) -> list[int]:
    """``count`` rows of the front ``scaled`` (n, m) spread along it by farthest-point
    sampling in min-max normalised objectives, starting from the minimum of objective 0 and
    leaving out the minima of objectives 1.. (see the module docstring)."""
    f = np.asarray(scaled, dtype=float)
    lo, hi = f.min(axis=0), f.max(axis=0)
    z = (f - lo) / np.where(hi > lo, hi - lo, 1.0)
    corners = {int(np.argmin(f[:, j])) for j in range(1, f.shape[1])}
    candidates = [i for i in range(len(f)) if i not in corners] or list(range(len(f)))
    chosen = [min(candidates, key=lambda i: f[i, 0])]
    while len(chosen) < min(count, len(candidates)):
        dist = [min(np.linalg.norm(z[i] - z[c]) for c in chosen) for i in candidates]
        chosen.append(candidates[int(np.argmax(dist))])
    return sorted(chosen, key=lambda i: f[i, 0])


def verify_front(front_dir: Path, executor, *, levels: int = 8, seed: int = 1,
                 popsize: int = 15, maxiter: int = 60, polish_evaluations: int = 150,
                 tolerance: float = TOLERANCE, log=print) -> dict:
    """Check the front in ``front_dir`` at ``levels`` levels; write ``verify_front.json`` and
    the report's verification section there; return the record."""
    front_dir = Path(front_dir)
    with FolderLock(front_dir):
        result = load_front(front_dir)
        check_model(result.model, executor.model_id, front_dir / FRONT)
        out = check_front(result, executor, levels=levels, seed=seed, popsize=popsize,
                          maxiter=maxiter, polish_evaluations=polish_evaluations,
                          tolerance=tolerance, log=log)
        write_json(front_dir / "verify_front.json", out)
        write_outputs(front_dir, result, verify=out)
    return out


def check_front(result: ParetoResult, executor, *, levels: int = 8, seed: int = 1,
                popsize: int = 15, maxiter: int = 60, polish_evaluations: int = 150,
                tolerance: float = TOLERANCE, log=print) -> dict:
    """The epsilon-constraint check of ``result``'s front (no files)."""
    from scipy.optimize import minimize

    problem = ParetoProblem.from_description(result.problem)
    names = problem.objective_names
    front_values = result.values()
    scaled = np.array([problem.scaled(p.design) for p in result.front])
    evaluator = Evaluator(problem.base, executor)  # one cache: indices do not depend on eps
    rows = []
    chosen = verification_levels(scaled, levels)
    for n, i in enumerate(chosen, 1):
        q = result.front[i]
        eps = {o: q.objectives[o] for o in names[1:]}
        extra = {f"eps_{o}": (lambda d, o=o, e=e: (problem.values(d)[o] - e) / abs(e))
                 for o, e in eps.items()}
        view = ScipyAdapter(evaluator, objective=lambda d: float(problem.scaled(d)[0]),
                            extra=extra)
        used = evaluator.simulations
        start = run_de(view, seed=seed, popsize=popsize, maxiter=maxiter)
        if not start.error:  # COBYLA also from an infeasible answer: bounds can cut a sliver
            minimize(view.objective, problem.base.to_unit(start.x), method="COBYLA",
                     constraints=view.cobyla_constraints(), bounds=view.bounds,
                     options=COBYLA_OPTIONS | {"maxiter": polish_evaluations})
        met = [d for d in evaluator.cache.values() if view.met(d)]
        row = {"front_index": i, "bounds": eps, "front_objectives": q.objectives,
               "simulations": evaluator.simulations - used}
        if not met:
            row.update({"compared": False, "passed": None,
                        "note": "DE found no design meeting the bounds"})
            log(f"[{n}/{len(chosen)}] level {eps_text(eps)}: DE found no design meeting the "
                f"bounds ({row['simulations']} sims)")
        else:
            best = min(met, key=lambda d: problem.values(d)[names[0]])
            values = problem.values(best)
            gap = epsilon_gap([values[o] for o in names], front_values)
            first_gap = 100.0 * (q.objectives[names[0]] - values[names[0]]) / values[names[0]]
            row.update({"compared": True, "de_objectives": values, "de_params": best.params,
                        "epsilon_pct": 100.0 * gap, "first_objective_gap_pct": first_gap,
                        "passed": bool(gap <= tolerance)})
            log(f"[{n}/{len(chosen)}] level {eps_text(eps)}: DE {names[0]} "
                f"{values[names[0]]:.6g}, front {q.objectives[names[0]]:.6g} "
                f"({first_gap:+.3f} %), epsilon to the front {100 * gap:+.3f} % "
                f"({'ok' if row['passed'] else 'FRONT FAILS'}; {row['simulations']} sims)")
        rows.append(row)
    compared = [r for r in rows if r["compared"]]
    passed = bool(compared) and all(r["passed"] for r in compared)
    return {"passed": passed, "tolerance_pct": 100.0 * tolerance, "objectives": list(names),
            "levels": rows, "simulations": evaluator.simulations,
            "settings": {"levels": levels, "seed": seed, "popsize": popsize, "maxiter": maxiter,
                         "polish_evaluations": polish_evaluations},
            "model": executor.model_id,
            "largest_epsilon_pct": max((r["epsilon_pct"] for r in compared), default=None)}
