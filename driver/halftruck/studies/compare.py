"""The comparison a road-friendly suspension designer wants: the best steel springs (linear and
cubic) against the best air suspension, laden and unladen, on ISO 8608 roads over speeds.

Each suspension's design is the optimum of its own problem on the design point (ISO C at
80 km/h, laden): an optimisation's ``result.json`` when given (``--design KIND=PATH``), else
found here (the linear one as the exact stationary optimum, in seconds; the cubic and the air
one by the GA of ``optimize``, minutes each). Every design is then judged on every road and
speed, laden and unladen, on the same fresh realisations (seeds :data:`FRESH_SEEDS` above the
optimisers'; the speed study's pooled means and 95 % intervals, :mod:`halftruck.studies.speeds`;
the linear design's exact stationary figures beside), and by the Annex II test
(:mod:`halftruck.standards.road_friendly`) at both loads.

The unladen truck is the payload rule's (:mod:`halftruck_phys.loading`): the steel springs are
the laden design's, the air springs re-levelled for the lighter axles.
"""

from __future__ import annotations

import time
from pathlib import Path

from halftruck_phys.parameters import SPRING_AIR, defaults

from halftruck.core.errors import UsageError
from halftruck.model.road_spec import RoadSpec
from halftruck.records.comparison import LOADS, Comparison, DesignChoice
from halftruck.studies.speeds import run_speed_study, speed_plans

#: The suspensions compared, in the report's order.
KINDS = ("linear", "nonlinear", "air")
#: Where every design is optimised: the issue's and the semi-active study's design point.
DESIGN_ROAD = "iso:C"
DESIGN_SPEED_KMH = 80.0
#: The steel designs' static-deflection limit s [m] (a leaf-sprung truck's order). The air
#: design has none: levelling is what lets an air spring be soft; its pressure, travel and
#: Annex II's conditions bound it (:data:`~halftruck.optim.problem.AIR_CONSTRAINTS`).
DEFAULT_S = 0.15
#: The judging runs' seeds start this far above ``road_seed``: fresh realisations, none of
#: which an optimiser chose its design on (those start at ``road_seed``).
FRESH_SEEDS = 10_000


def design_problem(kind: str, base: dict, s: float):
    """The :class:`~halftruck.optim.problem.SuspensionProblem` of ``kind`` at the design point
    (laden, preloaded)."""
    from halftruck.optim.problem import SuspensionProblem

    params = {**base, "V": DESIGN_SPEED_KMH / 3.6, "gravity": True, "load": 1.0}
    return SuspensionProblem(kind, DESIGN_ROAD, None if kind == "air" else s,
                             base_params=params)


def find_design(kind: str, executor, base: dict, s: float, out_dir: Path | None = None,
                log=None) -> DesignChoice:
    """The optimum of ``kind`` at the design point (see the module)."""
    log = log or (lambda msg: None)
    problem = design_problem(kind, base, s)
    if kind == "linear":
        from halftruck.optim.stationary import exact_optimum

        found = exact_optimum(problem)
        return DesignChoice(kind, dict(found["params"]),
                            f"the exact stationary optimum (differential evolution on the "
                            f"spectral road damage, {found['evaluations']} evaluations) on "
                            f"{DESIGN_ROAD} at {DESIGN_SPEED_KMH:g} km/h, laden, s = {s:g} m")
    from halftruck.optim.ga import GASettings
    from halftruck.studies.optimize import optimize

    log(f"compare: optimising the {kind} suspension on {DESIGN_ROAD} at "
        f"{DESIGN_SPEED_KMH:g} km/h (the GA of optimize)")
    result = optimize(problem, executor, GASettings(),
                      out_dir=None if out_dir is None else out_dir / f"design_{kind}", log=log)
    if result.design is None or not result.feasible:
        raise UsageError(f"the {kind} optimisation found no feasible design: {result.message}")
    return DesignChoice(kind, _design_params(kind, result.design.params),
                        f"the GA optimum of `halftruck optimize --suspension {kind} --road "
                        f"{DESIGN_ROAD} --speed {DESIGN_SPEED_KMH:g}"
                        + ("" if kind == "air" else f" --s {s:g}") + "` (laden): "
                        + result.message)


def _design_params(kind: str, params: dict) -> dict:
    """A design's suspension parameters with what its kind fixes (an air design's springs)."""
    out = {k: float(v) for k, v in params.items()}
    if kind == "air":
        out.update({"spring_f": SPRING_AIR, "spring_r": SPRING_AIR})
    return out


def design_from_result(kind: str, path: Path) -> DesignChoice:
    """The design of an ``optimize`` ``result.json`` at ``path``, checked to be a ``kind``."""
    import json

    from halftruck.records.results import OptimizationResult
    from halftruck.storage.files import InputReadError, read_input_text

    try:
        result = OptimizationResult.from_dict(json.loads(read_input_text(path, "--design")))
    except InputReadError as exc:
        raise UsageError(str(exc)) from None
    except (ValueError, TypeError, KeyError, AttributeError) as exc:
        raise UsageError(f"--design {kind}={path}: not a halftruck result.json "
                         f"({type(exc).__name__})") from None
    if result.suspension != kind:
        raise UsageError(f"--design {kind}={path}: it is a {result.suspension} design")
    if result.design is None or not result.feasible:
        raise UsageError(f"--design {kind}={path}: the run has no feasible design "
                         f"({result.message})")
    return DesignChoice(kind, _design_params(kind, result.design.params),
                        f"{path} ({result.suspension} on {result.road}: {result.message})")


def check_plans(base: dict, designs: dict, roads: list[RoadSpec], speeds: list[float],
                realizations: int) -> None:
    """Every point's record is planned before anything runs (a bad combination is refused
    here, not after an hour)."""
    for choice in designs.values():
        for _, load in LOADS:
            speed_plans({**base, **choice.params, "gravity": True, "load": load}, roads, speeds,
                        realizations_per_point=realizations)


def compare_suspensions(executor, designs: dict, base: dict, roads: list[RoadSpec],
                        speeds: list[float], realizations: int, log=None) -> Comparison:
    """Judge each :class:`~halftruck.records.comparison.DesignChoice` of ``designs`` (kind ->
    choice) on every road and speed, laden and unladen, and by the Annex II test at both
    loads. Writes nothing."""
    from halftruck.standards.road_friendly import road_friendly_tests

    log = log or (lambda msg: None)
    t0 = time.monotonic()
    base = {**defaults(), **base, "gravity": True}
    judged = {**base, "road_seed": int(base["road_seed"]) + FRESH_SEEDS}
    studies, runs = {}, []
    for kind, choice in designs.items():
        studies[kind] = {}
        for load_name, load in LOADS:
            p = {**judged, **choice.params, "load": load}
            log(f"compare: {kind}, {load_name}")
            studies[kind][load_name] = run_speed_study(executor, p, roads, speeds,
                                                       realizations_per_point=realizations,
                                                       log=log)
            runs.append((kind, load_name, p))
    log("compare: the Annex II tests")
    verdicts = road_friendly_tests(executor, [p for _, _, p in runs])
    annex = {}
    for (kind, load_name, _), verdict in zip(runs, verdicts):
        annex.setdefault(kind, {})[load_name] = verdict.verdict()
    return Comparison(base=base, designs={k: c for k, c in designs.items()}, studies=studies,
                      annex=annex, roads=[r.text for r in roads], speeds_kmh=list(speeds),
                      realizations=realizations, model=executor.model_id,
                      wall_time_s=time.monotonic() - t0)
