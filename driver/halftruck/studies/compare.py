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


#: The truck a design is judged on, beside its suspension: the vehicle and its payload, and
#: for an air design the fixed parameters of its springs. A design optimised on another truck
#: (another tyre, another body) is no design of the compared one.
TRUCK_NAMES = ("m_s", "I_s", "m_uf", "m_ur", "a1", "a2", "k_tf", "k_tr", "c_tf", "c_tr",
               "payload", "payload_x", "payload_length")
AIR_TRUCK_NAMES = ("air_area_slope_f", "air_area_slope_r", "air_pipe_length_f",
                   "air_pipe_length_r", "air_n")


def refuse_other_truck(kind: str, path: Path, designed: dict, base: dict) -> None:
    """Refuse a ``--design`` optimised on another truck than the comparison's (``base``: its
    fixed parameters over the defaults): every design is judged on the one truck, so a
    design's fixed parameters must be the comparison's. One line naming the parameter, both
    values and how to make them agree."""
    judged = {**defaults(), **base}
    names = TRUCK_NAMES + (AIR_TRUCK_NAMES if kind == "air" else ())
    for name in names:
        mine, theirs = designed.get(name, defaults()[name]), judged[name]
        if float(mine) != float(theirs):
            raise UsageError(f"--design {kind}={path}: it was optimised with {name} = "
                             f"{float(mine):g}, and the comparison's truck has {name} = "
                             f"{float(theirs):g}; designs are compared on one truck: give "
                             f"the comparison --set {name}={float(mine):g} (or --params), or "
                             f"a design optimised on this truck")


def design_from_result(kind: str, path: Path, base: dict | None = None) -> DesignChoice:
    """The design of an ``optimize`` ``result.json`` at ``path``, checked to be a ``kind`` and
    (``base``: the comparison's fixed parameters) to be a design of the compared truck
    (:func:`refuse_other_truck`)."""
    from halftruck.studies.result_files import read_result

    result = read_result(path, f"--design {kind}={path}")
    if result.suspension != kind:
        raise UsageError(f"--design {kind}={path}: it is a {result.suspension} design")
    if result.design is None or not result.feasible:
        raise UsageError(f"--design {kind}={path}: the run has no feasible design "
                         f"({result.message})")
    if base is not None:
        refuse_other_truck(kind, path, result.problem.get("base_params", {}), base)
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
