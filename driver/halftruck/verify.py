"""``halftruck verify``: the GA's gap to an independent global optimiser at every sweep point.

scipy's ``differential_evolution`` gets the same objective (the FMU's road damage) and the same
constraints (as ``NonlinearConstraint``, which it handles by feasibility first, like our ranking),
a larger budget, and the same COBYLA polish as our refinement. Populations are evaluated in one
batch through the executor (``vectorized=True``), so the constraint and objective calls of a
generation cost one parallel batch of simulations.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from scipy.optimize import NonlinearConstraint, differential_evolution

from .optimize import Evaluator, refine
from .problem import SuspensionProblem
from .records import write_json

CONSTRAINTS = ("static_front", "static_rear", "travel_front", "travel_rear")


def _problem_from(desc: dict) -> SuspensionProblem:
    bounds = {n: tuple(v) for n, v in desc["bounds"].items()}
    return SuspensionProblem(desc["suspension"], desc["road"], desc["s"], bounds=bounds,
                             base_params=desc["base_params"], travel_limit=desc["travel_limit"],
                             duration=desc["duration"])


def de_optimum(problem: SuspensionProblem, executor, *, seed: int = 1, popsize: int = 15,
               maxiter: int = 60, polish_evaluations: int = 150) -> dict:
    """Differential evolution (+ COBYLA polish) on ``problem``; returns its best design."""
    ev = Evaluator(problem, executor)

    def batch(u_cols):
        u = np.atleast_2d(np.asarray(u_cols).T)  # (S, N) from scipy's (N, S)
        return ev.evaluate([problem.from_unit(ui) for ui in u])

    def objective(u_cols):
        return np.array([np.log(e.road_damage) if e.road_damage > 0 and not e.error else 100.0
                         for e in batch(u_cols)])

    def constraint(u_cols):
        return np.array([[e.constraints[c] if not e.error else 1e9 for c in CONSTRAINTS]
                         for e in batch(u_cols)]).T

    res = differential_evolution(objective, [(0.0, 1.0)] * problem.n_var,
                                 constraints=NonlinearConstraint(constraint, -np.inf, 0.0),
                                 popsize=popsize, maxiter=maxiter, tol=1e-10, seed=seed,
                                 polish=False, vectorized=True, updating="deferred",
                                 init="sobol")
    best = ev.evaluate([problem.from_unit(res.x)])[0]
    record = {"de_road_damage": best.road_damage if best.feasible else None,
              "de_feasible": best.feasible, "de_simulations": ev.simulations,
              "de_params": problem.suspension_params(best.x)}
    if best.feasible:
        pol = refine(problem, ev, best, polish_evaluations)
        if pol["accepted"]:
            record["de_road_damage"] = pol["road_damage"]
            record["de_params"] = pol["params"]
        record["de_simulations"] = ev.simulations
    return record


def verify_sweep(sweep_dir: Path, executor, *, log=print, **de_kw) -> dict:
    """Verify every feasible point of a finished sweep; rewrite its tables and report."""
    from .sweep import write_outputs

    sweep_dir = Path(sweep_dir)
    data = json.loads((sweep_dir / "sweep.json").read_text())
    rows = data["points"]
    out = {}
    for i, r in enumerate(rows, 1):
        key = f"{r['suspension']}/{r['road']}/{r['s']:.4f}"
        if not r["feasible"]:
            out[key] = {"skipped": "infeasible point"}
            continue
        problem = _problem_from(r["problem"])
        rec = de_optimum(problem, executor, **de_kw)
        de = rec["de_road_damage"]
        if de:
            rec["ga_gap_pct"] = 100.0 * (r["road_damage"] - de) / de
            rec["refined_gap_pct"] = 100.0 * (r["best_road_damage"] - de) / de
        out[key] = rec
        if de:
            log(f"[{i}/{len(rows)}] {key}: DE {de:.5g} N^4, GA gap {rec['ga_gap_pct']:+.3f} %, "
                f"GA+refine gap {rec['refined_gap_pct']:+.3f} % ({rec['de_simulations']} sims)")
        else:
            log(f"[{i}/{len(rows)}] {key}: DE found no feasible design "
                f"({rec['de_simulations']} sims)")
    write_json(sweep_dir / "verify.json", out)
    write_outputs(sweep_dir, rows, data["initial_setup"], verify=out)
    return out
