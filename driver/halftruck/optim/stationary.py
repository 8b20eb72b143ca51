"""The stationary optimum of a linear suspension on an ISO 8608 road, found without simulating.

For a linear design on an ISO road the stationary road damage is exact from the transfer matrix
(:mod:`halftruck.model.spectral`): ``3 (sigma_tf^4 + rho sigma_tr^4)``, the mean fourth power of
the Gaussian tyre forces. Minimising it under the problem's bounds and static-deflection limit
``s`` is an independent check of what the GA finds from simulated, finite records: it shares
neither the FMU, the road synthesis, the realisations nor the optimiser (scipy's differential
evolution, then a bounded local polish).

A linear spring meets ``s`` exactly when ``k >= W / s`` (``W`` its static axle load), so the
static limit raises the stiffness bounds. The travel limit is a maximum over a finite record
and has no stationary value: the search leaves it out, and its result carries the optimum's
r.m.s. travel (``figures``), so that a reader sees how far the limit is (a Gaussian travel
exceeds 4.5 sigma about once in 10^5 independent samples).
"""

from __future__ import annotations

import math

import numpy as np

from halftruck.model.spectral import SpectralError, spectral_figures
from halftruck.optim.problem import SuspensionProblem

#: Frequency points per decade of the search's spectral integrals (the search compares
#: designs; 400 agrees with the default 2000 to about 1e-6).
SEARCH_POINTS_PER_DECADE = 400


def stationary_road_damage(problem: SuspensionProblem, x, points: int = SEARCH_POINTS_PER_DECADE
                           ) -> float:
    """The exact stationary road damage [N^4] of design ``x`` of a linear ISO problem."""
    return float(spectral_figures(problem.to_params(x), points).figures["road_damage"])


def feasible_bounds(problem: SuspensionProblem) -> list[tuple[float, float]]:
    """The bounds of ``x`` with the stiffness lower ends raised to meet ``s`` (linear springs:
    ``k >= W / s``)."""
    if problem.suspension != "linear":
        raise SpectralError("the exact stationary optimum needs a linear suspension")
    loads = dict(zip(("k_sf", "k_sr"), problem.loads))
    out = []
    for name, lo, hi in zip(problem.names, problem.xl, problem.xu):
        if name in loads:
            lo = max(lo, loads[name] / problem.s)
        if lo > hi:
            raise SpectralError(f"{name}: no stiffness within the bounds meets s = "
                                f"{problem.s:g} m")
        out.append((float(lo), float(hi)))
    return out


def exact_optimum(problem: SuspensionProblem, seed: int = 1, popsize: int = 20,
                  maxiter: int = 200) -> dict:
    """The design of least exact stationary road damage (see the module).

    Returns
    -------
    dict
        ``x`` and ``params`` of the optimum, its ``road_damage`` [N^4], its exact ``figures``
        and the ``evaluations`` spent.
    """
    from scipy.optimize import differential_evolution, minimize

    bounds = feasible_bounds(problem)
    lo = np.array([b[0] for b in bounds])
    span = np.array([b[1] - b[0] for b in bounds])
    count = [0]

    def objective(u):
        count[0] += 1
        return math.log(stationary_road_damage(problem, lo + np.clip(u, 0.0, 1.0) * span))

    unit = [(0.0, 1.0)] * len(bounds)
    found = differential_evolution(objective, unit, seed=seed, popsize=popsize,
                                   maxiter=maxiter, tol=1e-10, polish=False)
    polished = minimize(objective, found.x, method="L-BFGS-B", bounds=unit)
    u = polished.x if polished.fun <= found.fun else found.x
    x = lo + np.clip(u, 0.0, 1.0) * span
    exact = spectral_figures(problem.to_params(x))
    return {"x": [float(v) for v in x], "params": problem.suspension_params(x),
            "road_damage": float(exact.figures["road_damage"]), "figures": exact.figures,
            "evaluations": count[0]}


def linearised_air_optimum(problem: SuspensionProblem, seed: int = 1, popsize: int = 15,
                           maxiter: int = 100) -> dict:
    """The air design of least *linearised* stationary road damage: differential evolution on
    the spectral road damage of the design linearised about its levelled state (the pipe at
    its laminar slope), with the problem's pressure limit (the areas' lower ends raised to
    ``W / p_max``), its equivalent static deflection ``W / k_static <= s`` (given one) and Annex II's
    three linearised conditions as constraints (scipy's
    feasibility rules), then a bounded local polish of the feasible result. The travel limit
    is left out as for :func:`exact_optimum`.

    An approximation of the air design's optimum, not its exact value: the bellows' polytropic
    stiffness and the pipe's turbulent loss are linearised. What it is for is an optimum found
    by another optimiser on another objective: a GA design simulated close to it, and this
    design simulated close to the GA's, say the two searches agree.

    Returns
    -------
    dict
        As :func:`exact_optimum`, the figures the linearised ones.
    """
    from scipy.optimize import NonlinearConstraint, differential_evolution

    from halftruck.optim.problem import AIR_PRESSURE_LIMIT
    from halftruck.standards.road_friendly import linear_checks

    if not problem.air:
        raise SpectralError("the linearised air optimum needs an air suspension problem")
    names = list(problem.names)
    lo, hi = problem.xl.copy(), problem.xu.copy()
    for axle, w in zip("fr", problem.loads):
        i = names.index(f"air_area_{axle}")
        lo[i] = max(lo[i], w / AIR_PRESSURE_LIMIT)
        if lo[i] > hi[i]:
            raise SpectralError(problem.static_infeasibility() or "no area carries the axle")
    span = hi - lo
    count = [0]

    def design(u):
        return lo + np.clip(u, 0.0, 1.0) * span

    def objective(u):
        count[0] += 1
        return math.log(stationary_road_damage(problem, design(u)))

    def checks(u):
        x = design(u)
        g = linear_checks(problem.to_params(x))
        static = ([] if problem.s is None else
                  [(d - problem.s) / problem.s for d in problem.static_deflections(x)])
        return [g[name] for name in sorted(g)] + static

    unit = [(0.0, 1.0)] * len(names)
    found = differential_evolution(objective, unit, seed=seed, popsize=popsize,
                                   maxiter=maxiter, tol=1e-8, polish=False,
                                   constraints=NonlinearConstraint(checks, -np.inf, 0.0))
    x = design(found.x)
    figures = spectral_figures(problem.to_params(x))
    return {"x": [float(v) for v in x], "params": problem.suspension_params(x),
            "road_damage": float(figures.figures["road_damage"]), "figures": figures.figures,
            "checks": dict(zip([*sorted(linear_checks(problem.to_params(x))),
                                *(() if problem.s is None else ("static_front",
                                                                "static_rear"))],
                               checks(found.x))),
            "feasible": bool(max(checks(found.x)) <= 0.0),
            "evaluations": count[0]}
