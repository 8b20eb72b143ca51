"""From parsed flags to the library's inputs: parameters, problems, the executor. Shared by the
command modules; heavy modules are imported when a command runs, never at ``--help``."""

from __future__ import annotations

import contextlib
import os
import sys
import time
from pathlib import Path

from halftruck.cli.flags import check_workers
from halftruck.core.errors import UsageError


def log(msg: str) -> None:
    """Progress lines go to stderr; the one result line to stdout."""
    print(msg, file=sys.stderr, flush=True)


def in_mode(mode: str | None, params: dict, explicit: dict) -> dict:
    """``params`` in ``mode`` (``--mode``; see :func:`halftruck.core.modes.with_mode`), refused
    in one line when the design contradicts itself (an air spring in paper mode, a payload
    the body cannot hold: :func:`halftruck_phys.parameters.design_problems`)."""
    from halftruck_phys.parameters import design_problems

    from halftruck.core.modes import with_mode

    params = with_mode(params, mode, explicit)
    problems = design_problems(params)
    if problems:
        raise UsageError(problems[0])
    return params


def with_speed(params: dict, kmh: float | None) -> dict:
    """``params`` with ``V`` from ``--speed`` [km/h] when given."""
    from halftruck.model.road_spec import check_speed

    if kmh is not None:
        params = {**params, "V": check_speed(kmh)}
    return params


def explicit_params(args) -> dict:
    """The parameters the user named: ``--params`` then ``--set`` (read once per command)."""
    from halftruck.model.param_files import parse_pairs, read_params

    known = getattr(args, "_explicit", None)
    if known is not None:
        return dict(known)
    explicit = read_params(args.params) if args.params else {}
    explicit.update(parse_pairs(getattr(args, "pairs", None)))
    load = getattr(args, "load", None)
    if load is not None:
        if "load" in explicit and float(explicit["load"]) != load:
            raise UsageError(f"--load {load:g} contradicts load = {explicit['load']:g} given "
                             f"as a parameter; drop one of them")
        explicit["load"] = load
    args._explicit = dict(explicit)
    return explicit


def _road_choosers() -> dict:
    """Parameters that choose a road: parameter -> (the road code that reads it, how to ask
    for that road). Naming one for another road would leave it silently unused."""
    from halftruck_phys.parameters import ROAD_ISO, ROAD_PROFILE

    return {"road_file": (ROAD_PROFILE, f"road = {ROAD_PROFILE} (profile), or --road "
                                        f"profile:PATH"),
            "iso_class": (ROAD_ISO, f"road = {ROAD_ISO} (iso), or --road iso:A .. iso:H")}


def _shown(value) -> str:
    return f"{value:g}" if isinstance(value, float) else repr(str(value)) if isinstance(
        value, str) else str(value)


def refuse_contradictions(explicit: dict, roads=(), speed_text: str | None = None,
                          speeds_kmh=(), road_flag: str = "--road",
                          speed_flag: str = "--speed") -> None:
    """Refuse flags and parameters that contradict each other, as ``--mode`` and ``gravity``
    are: a flag would otherwise silently win over a parameter the user named (or a parameter
    be silently unused).

    Parameters
    ----------
    explicit : dict
        The parameters named in ``--params``/``--set``.
    roads : sequence of RoadSpec
        The roads of ``road_flag`` (empty: the road is the parameters').
    speed_text, speeds_kmh :
        ``speed_flag`` as written (default: the speeds) and its speeds [km/h]: a list, one
        number, or None or empty (the speed is ``V``).

    Raises
    ------
    UsageError
        One line naming the flag, the parameter and both values.
    """
    from halftruck_phys.parameters import PARAM_BY_NAME, ROAD_NAMES

    if isinstance(speeds_kmh, (int, float)):
        speeds_kmh = [speeds_kmh]
    speeds_kmh = list(speeds_kmh or [])
    speed_text = speed_text or ",".join(f"{v:g}" for v in speeds_kmh)
    if speeds_kmh and "V" in explicit:
        v = float(explicit["V"])
        if len(speeds_kmh) > 1 or abs(speeds_kmh[0] / 3.6 - v) > 1e-9 * max(v, 1.0):
            raise UsageError(f"{speed_flag} {speed_text} contradicts V = {v:g} m/s "
                             f"({v * 3.6:g} km/h) given as a parameter; drop one of them")
    for spec in roads:
        for name, value in spec.params.items():
            if name == "road_file" or name not in explicit:
                continue
            if explicit[name] != value:
                raise UsageError(f"{road_flag} {spec.text} contradicts {name} = "
                                 f"{_shown(explicit[name])} given as a parameter; drop one "
                                 f"of them")
        if "road_file" in explicit:
            given = Path(str(explicit["road_file"])).expanduser()
            same = (spec.kind == "profile"
                    and given.resolve() == Path(str(spec.params["road_file"])).resolve())
            if not same:
                raise UsageError(f"{road_flag} {spec.text} contradicts road_file = "
                                 f"{_shown(explicit['road_file'])} given as a parameter; drop "
                                 f"one of them")
    codes = ([int(spec.params["road"]) for spec in roads] if roads
             else [int(explicit.get("road", PARAM_BY_NAME["road"].default))])
    for name, (code, how) in _road_choosers().items():
        if name in explicit and any(c != code for c in codes):
            other = next(c for c in codes if c != code)
            raise UsageError(f"{name} = {_shown(explicit[name])} is read only on road {code} "
                             f"({ROAD_NAMES[code]}), and the road here is {other} "
                             f"({ROAD_NAMES[other]}); use {how}")


#: Parameters a design study sets itself, and the flag that sets each: a --params entry for
#: them would be silently overwritten. The suspension's own parameters are the kind's
#: (:func:`refuse_suspension_conflicts`).
_STUDY_SETS = {"road": "use --road", "road_file": "use --road profile:PATH",
               "iso_class": "use --road iso:X"}


def study_params(args, kinds=None) -> dict:
    """:func:`explicit_params` of an optimisation (``optimize``, ``sweep``, ``pareto``) of the
    suspension ``kinds`` (default ``--suspension``), refusing the parameters the study itself
    sets (the road, a design variable), those that contradict or are not read by its kinds
    (:func:`refuse_suspension_conflicts`) and a ``V`` that contradicts ``--speed``."""
    explicit = refuse_study_sets(explicit_params(args), _STUDY_SETS, "an optimisation")
    refuse_suspension_conflicts(explicit, kinds or [args.suspension], "an optimisation")
    refuse_contradictions(explicit, speeds_kmh=args.speed)
    return explicit


#: The design variables' FMU names where they differ (the linear suspension's k_sf, k_sr).
_VARIABLE_PARAMETER = {"k_sf": "k1", "k_sr": "k3"}


def refuse_suspension_conflicts(explicit: dict, kinds, study: str) -> None:
    """Refuse a fixed parameter (``--params``/``--set``) that an optimisation of each
    suspension of ``kinds`` (``linear``, ``nonlinear``, ``air``) would overwrite or never
    read: one of its design variables (:data:`~halftruck.optim.problem.DEFAULT_BOUNDS`), a
    ``spring_f``/``spring_r`` other than the kind's springs (steel, or air on both axles), or
    a parameter only the other spring reads (``air_*`` on steel springs, ``k1``..``k4`` on air
    springs). The one home of that rule for every study that optimises a suspension.

    Raises
    ------
    UsageError
        One line naming the parameter, its value, the suspension and what to do instead.
    """
    from halftruck_phys.parameters import (PARAMETERS, SPRING_AIR, SPRING_NAMES,
                                           SPRING_STEEL, ParameterError, coerce_parameter)

    from halftruck.optim.problem import DEFAULT_BOUNDS

    air_only = [p.name for p in PARAMETERS if p.name.startswith("air_")]
    for kind in kinds:
        air = kind == "air"
        variables = [_VARIABLE_PARAMETER.get(n, n) for n in DEFAULT_BOUNDS[kind]]
        if kind == "linear":
            variables += ["k2", "k4"]  # set to 0: the linear spring has no cubic term
        for name in variables:
            if name in explicit:
                what = ("the linear suspension has none (k2 = k4 = 0)" if name in ("k2", "k4")
                        and kind == "linear" else
                        f"use --bounds (a design variable of the {kind} suspension)")
                raise UsageError(f"--params/--set {name}: {study} sets {name} itself; {what}")
        fitted = SPRING_AIR if air else SPRING_STEEL
        springs = "air springs" if air else "steel springs"
        for name in ("spring_f", "spring_r"):
            if name not in explicit:
                continue
            try:
                code = coerce_parameter(name, explicit[name])
            except ParameterError as exc:
                raise UsageError(str(exc)) from None
            if code != fitted:
                raise UsageError(f"--params/--set {name} = {explicit[name]!r} "
                                 f"({SPRING_NAMES.get(code, code)}) contradicts the {kind} "
                                 f"suspension, which fits {springs} on both axles; drop "
                                 f"{name}" + ("" if air else " or optimise --suspension air"))
        unread = ("k1", "k2", "k3", "k4") if air else air_only
        for name in unread:
            if name in explicit:
                reader = "a steel spring" if air else "an air spring"
                raise UsageError(f"--params/--set {name} = {_shown(explicit[name])} is read "
                                 f"only by {reader}, and the {kind} suspension fits {springs} "
                                 f"on both axles; drop {name}")


def refuse_study_sets(explicit: dict, sets: dict, study: str) -> dict:
    """``explicit`` when it names none of the parameters ``study`` sets itself (``sets``:
    parameter -> what to do instead); else one line naming both."""
    for name, remedy in sets.items():
        if name in explicit:
            raise UsageError(f"--params/--set {name}: {study} sets {name} itself; {remedy}")
    return explicit


def realizations(k: int | None) -> int | None:
    """``--realizations`` checked (None: the command's default, chosen later)."""
    from halftruck.model.realizations import check_count

    return None if k is None else check_count(k)


def design_params(args) -> dict:
    """FMU parameters of the design of ``--setup``, ``--result``, ``--mode``, ``--params`` and
    ``--set``, in that order (``--mode`` must not contradict a ``gravity`` of the last two)."""
    from halftruck_phys.parameters import TABLE3_LINEAR, TABLE4_NONLINEAR

    params = dict({"table3": TABLE3_LINEAR, "table4": TABLE4_NONLINEAR}.get(args.setup, {}))
    if args.result is not None:
        from halftruck.studies.result_files import read_result

        result = read_result(args.result, f"--result {args.result}")
        if result.design is None:
            raise UsageError(f"--result {args.result}: the run has no design ({result.message})")
        params.update(result.problem.get("base_params", {}))
        params.update(result.design.params)
    explicit = explicit_params(args)
    return in_mode(args.mode, {**params, **explicit}, explicit)


def point_problem(args):
    """The SuspensionProblem of ``--suspension``, ``--road``, ``--s`` and the problem flags."""
    from halftruck.optim.bounds import read_bounds
    from halftruck.optim.problem import SuspensionProblem

    if args.s is None and args.suspension != "air":
        raise UsageError(f"--s is required for the {args.suspension} suspension: the allowed "
                         f"static deflection [m]")
    explicit = study_params(args)
    params = in_mode(args.mode, with_speed(explicit, args.speed), explicit)
    bounds = read_bounds(args.bounds) if args.bounds else {}
    problem = SuspensionProblem(args.suspension, args.road, args.s,
                                bounds=bounds.get(args.suspension), base_params=params,
                                road_friendly=args.road_friendly,
                                realizations=realizations(args.realizations),
                                lead_in=args.lead_in, length=args.length, twin=not args.plain)
    refuse_realizations_off_random_roads(args, [problem.base_params])
    return problem


def refuse_realizations_off_random_roads(args, designs: list) -> None:
    """Refuse an explicit ``--realizations`` when none of ``designs`` (parameter dicts) is on
    a random road: there it would be silently one run."""
    from halftruck_phys.parameters import defaults

    from halftruck.cli.flags import given
    from halftruck.model.realizations import is_random

    if given(args, "realizations") and not any(is_random({**defaults(), **d})
                                               for d in designs):
        raise UsageError(f"--realizations {args.realizations} needs a random road (iso:X or "
                         f"random); on this road one run is the whole answer")


def check_optimisation_size(problems, population: int, generations: int, extra: int,
                            what: str):
    """Warn (one line on stderr) when an optimisation of ``problems`` can simulate more than
    :data:`~halftruck.core.workload.MAX_SIMULATED_S` seconds of driving: every generation's
    whole population and ``extra`` evaluations (the refinement's) on each of a design's runs.
    It is an upper bound (a stall ends the GA sooner) of a study that checkpoints, so it is
    not refused: a stop keeps its work and the same command resumes it."""
    from halftruck.core.workload import MAX_SIMULATED_S, Workload

    runs, seconds = 0, 0.0
    for problem in problems:
        n = (population * generations + extra) * len(problem.runs(problem.xl))
        runs += n
        seconds += n * problem.duration
    size = Workload(runs, seconds)
    if seconds > MAX_SIMULATED_S:
        log(f"warning: at most, {what} is {size.text()}, above {MAX_SIMULATED_S:.3g} s of "
            f"driving; it checkpoints: Ctrl-C keeps its work and the same command resumes it")
    return size


def require_fmu(path: Path) -> None:
    """Refuse a missing or broken FMU before any work."""
    from halftruck.fmu.runner import check_fmu

    check_fmu(path)


def model_id(fmu: Path) -> str:
    """The FMU's SHA-256, after :func:`require_fmu`: part of every run's identity."""
    from halftruck.fmu.runner import fmu_sha256

    require_fmu(fmu)
    return fmu_sha256(fmu)


def executor(args, most: int | None = None):
    """The executor of ``--fmu``, ``--workers``, ``--executor`` and ``--scheduler`` (at most
    ``most`` local workers)."""
    from halftruck.execution.factory import make_executor

    check_workers(args.workers)
    kind = "dask" if args.scheduler else args.executor
    workers = args.workers if most is None else min(args.workers, most)
    return make_executor(args.fmu, workers, kind=kind, scheduler=args.scheduler)


@contextlib.contextmanager
def simulations(args, most: int | None = None):
    """The executor of the flags for one command, Ctrl-C and SIGTERM handled from here on;
    closed (no worker left behind) however the command ends."""
    from halftruck.core import interrupt

    interrupt.install()
    ex = executor(args, most)
    t0 = time.perf_counter()
    try:
        yield ex
    finally:
        if os.environ.get("HALFTRUCK_TIMING") == "1":  # for benchmarks/bench_studies.py
            wall = time.perf_counter() - t0
            print(f"halftruck timing: wall {wall:.3f} s, simulations {ex.sim_seconds:.3f} s "
                  f"over {ex.workers} workers", file=sys.stderr)
        ex.close()


def finished_or_run(folder, args, run):
    """The record a run folder finished earlier (no workers are started to be told so), else
    ``run(executor)`` on the executor of the flags (``optimize``, ``pareto``)."""
    result = folder.check()
    if result is not None:
        log(f"finished earlier, kept ({folder.path})")
        return result
    with simulations(args) as executor:
        return run(executor)
