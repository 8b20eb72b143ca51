"""Command line: ``halftruck validate | simulate | optimize | sweep | verify | pareto |
verify-front | sensitivity | road-friendly | speeds | spectral | export | check-host``.

Bad input exits with status 2 and one line that names the field and what is allowed; nothing is
written in that case.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import os
import sys
import time
from pathlib import Path

from halftruck_phys.parameters import ROAD_DURATION

from .road_spec import ROAD_SPEC_HELP

DEFAULT_FMU = Path("models/HalfTruck.fmu")
#: Longest simulated time one ``simulate`` call accepts [s] (a day), and most output samples.
MAX_DURATION = 86400.0
MAX_SAMPLES = 10_000_000
MAX_WORKERS = 256


class UsageError(Exception):
    """Invalid command-line input; the message is the one line to print."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, not the usage block
        raise UsageError(message)


def _positive(flag: str):
    def conv(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{flag} must be a number > 0, got {text!r}") from None
        if not v > 0 or v == float("inf"):
            raise argparse.ArgumentTypeError(f"{flag} must be a finite number > 0, got {text!r}")
        return v
    return conv


def _finite(flag: str):
    def conv(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            v = float("nan")
        if v != v or v in (float("inf"), float("-inf")):
            raise argparse.ArgumentTypeError(f"{flag} must be a finite number, got {text!r}")
        return v
    return conv


def _add_ga_flags(group) -> None:
    """One flag per :class:`~halftruck.ga.GASettings` field, its default and help from there."""
    from .ga import OPERATORS, GASettings

    _add_settings_flags(group, GASettings, {"operators": sorted(OPERATORS)})


def _add_settings_flags(group, settings_class, choices: dict) -> None:
    """One flag per field of the settings dataclass, its default and help from the field (the
    defaults live there only); ``choices`` gives the allowed values of text fields."""
    defaults = settings_class()
    for f in dataclasses.fields(settings_class):
        flag = f.metadata.get("flag") or "--" + f.name.replace("_", "-")
        default = getattr(defaults, f.name)
        help_text = f.metadata["help"]
        if f.type == "bool":
            group.add_argument(flag, dest=f.name, action="store_false" if default else
                               "store_true", help=help_text)
            continue
        if f.name in choices:
            group.add_argument(flag, dest=f.name, choices=choices[f.name], default=default,
                               help=f"{help_text} (default {default})")
            continue
        kind = int if f.type.startswith("int") else _finite(flag)
        shown = "" if default is None else f" (default {default:g})"
        group.add_argument(flag, dest=f.name, type=kind, default=default,
                           help=help_text + shown)


def build_parser() -> argparse.ArgumentParser:
    from .problem import SUSPENSIONS

    parser = _Parser(prog="halftruck", description="Half-truck suspension FMU: simulate and "
                     "validate against an independent scipy reference.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    v = sub.add_parser("validate", help="FMU vs independent reference report",
                       description="Run the validation cases (linear/nonlinear x sine/bump, "
                       "random road, preloaded, ISO 8608 class C, tyre lift-off on class E, "
                       "measured profile; every index incl. ISO 2631-1 weighted comfort, DLC, "
                       "road stress and lift-off) on the FMU and the scipy reference, and a "
                       "linear design over 80 km of ISO road against its exact spectral "
                       "figures; write "
                       "DIR/report.md, one PNG per case and DIR/metrics.json. Exit status 1 "
                       "when a case fails.")
    v.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    v.add_argument("--fmu", type=Path, default=DEFAULT_FMU, help=f"FMU (default {DEFAULT_FMU})")
    v.add_argument("--case", action="append", metavar="NAME",
                   help="run only this case (repeatable)")

    s = sub.add_parser("simulate", help="one run: CSV of outputs, indices JSON, plot",
                       description="Simulate the FMU once and write DIR/outputs.csv, "
                       "DIR/indices.json and DIR/simulation.png.")
    s.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    s.add_argument("--fmu", type=Path, default=DEFAULT_FMU, help=f"FMU (default {DEFAULT_FMU})")
    s.add_argument("--road", metavar="ROAD", help=f"road: {ROAD_SPEC_HELP} (default: sine)")
    s.add_argument("--speed", type=_finite("--speed"), metavar="KMH",
                   help="forward speed [km/h] (default: the parameter V, 50 km/h)")
    s.add_argument("--duration", type=_positive("--duration"), default=None,
                   help="simulated time [s], at most 86400 (default: "
                   + ", ".join(f"{d:g} for {r}" for r, d in ROAD_DURATION.items()) + ")")
    s.add_argument("--interval", type=_positive("--interval"), default=1e-3,
                   help="output (communication) interval [s] (default 0.001)")
    s.add_argument("--params", type=Path, metavar="TOML",
                   help="TOML file of parameters (top level or a [params] table)")
    s.add_argument("--set", action="append", metavar="NAME=VALUE", dest="pairs",
                   help="set one parameter (repeatable; wins over --params)")
    _add_mode_flag(s)
    _add_realizations_flag(s, what=" (the series and plot are of the first)")
    ga_flags = _Parser(add_help=False)
    _add_ga_flags(ga_flags.add_argument_group("GA settings (defaults: the study's Table 2)"))
    problem_flags = _Parser(add_help=False)
    g = problem_flags.add_argument_group("problem and simulations")
    _add_executor_flags(g)
    g.add_argument("--bounds", type=Path, metavar="TOML",
                   help="bounds overrides: [linear]/[nonlinear] tables of name = [low, high] (SI)")
    g.add_argument("--params", type=Path, metavar="TOML",
                   help="fixed FMU parameters (vehicle, mode) as for simulate")
    g.add_argument("--fmu", type=Path, default=DEFAULT_FMU, help=f"FMU (default {DEFAULT_FMU})")
    g.add_argument("--speed", type=_finite("--speed"), metavar="KMH",
                   help="forward speed [km/h] (default: the parameter V, 50 km/h)")
    from .realizations import OPTIMIZE_REALIZATIONS

    _add_realizations_flag(g, OPTIMIZE_REALIZATIONS, " every design is simulated on (the same "
                           "seeds for all: common random numbers; the optimum is then judged "
                           "on fresh ones)")
    g.add_argument("--road-friendly", action="store_true",
                   help="add Directive 96/53/EC Annex II's conditions (body frequency <= 2 Hz, "
                   "damping > 20 %%, dampers removed <= 50 %% of it) as constraints, from the "
                   "model linearised about its static equilibrium")

    point_flags = _Parser(add_help=False)  # one problem: suspension, road, static limit
    point_flags.add_argument("--suspension", required=True, choices=list(SUSPENSIONS))
    point_flags.add_argument("--road", required=True, metavar="ROAD",
                             help=f"road: {ROAD_SPEC_HELP}")
    point_flags.add_argument("--s", required=True, type=_finite("--s"),
                             help="allowed static deflection [m], > 0")
    _add_mode_flag(point_flags)

    o = sub.add_parser("optimize", parents=[point_flags, ga_flags, problem_flags],
                       help="GA road-damage optimisation",
                       description="Minimise the FMU's road damage over the suspension for one "
                       "road and static-deflection limit s. Writes DIR/result.json and "
                       "DIR/convergence.png; checkpoints at most every 2 s and at a stop, and resumes when the "
                       "same command is run again.")
    o.add_argument("--out", type=Path, required=True, metavar="DIR")

    w = sub.add_parser("sweep", parents=[ga_flags, problem_flags],
                       help="optimise a grid of s (study tables)",
                       description="Optimise every suspension x road x s point (default: the "
                       "study's grid) and write DIR/sweep.json, tables, Figs. 4/8 and "
                       "DIR/report.md. Finished points are never recomputed.")
    w.add_argument("--suspension", default="linear,nonlinear", help="comma list")
    w.add_argument("--road", default="sine,bump",
                   help=f"comma list of roads: {ROAD_SPEC_HELP} (default sine,bump)")
    w.add_argument("--s", default="0.05:0.23:0.02", help="START:STOP:STEP or comma list [m]")
    _add_mode_flag(w, both=True)
    w.add_argument("--out", type=Path, required=True, metavar="DIR")

    de_flags = _Parser(add_help=False)
    de = de_flags.add_argument_group("differential evolution")
    de.add_argument("--fmu", type=Path, default=DEFAULT_FMU, help=f"FMU (default {DEFAULT_FMU})")
    _add_executor_flags(de)
    de.add_argument("--seed", type=int, default=1, help="seed of the DE, in [0, 2^32) (1)")
    de.add_argument("--popsize", type=int, default=15, help="DE population per variable (15)")
    de.add_argument("--maxiter", type=int, default=60, help="DE generations (60)")
    f = sub.add_parser("verify", parents=[de_flags],
                       help="gap of a finished sweep to differential evolution",
                       description="For each point of a finished sweep in DIR, run scipy's "
                       "differential_evolution on the same problem with a larger budget and "
                       "add the GA's gap to the tables and report.")
    f.add_argument("dir", type=Path, metavar="DIR")

    from .objectives import OBJECTIVES
    from .pareto import ALGORITHMS, ParetoSettings

    pareto_flags = _Parser(add_help=False)
    _add_settings_flags(pareto_flags.add_argument_group("front settings"), ParetoSettings,
                        {"algorithm": list(ALGORITHMS)})
    pf = sub.add_parser("pareto", parents=[point_flags, pareto_flags, problem_flags],
                        help="Pareto front of 2-3 objectives (NSGA-II/III)",
                        description="Constrained multi-objective optimisation of the "
                        "suspension (same constraints as optimize) with pymoo's NSGA-II (2 "
                        "objectives) or NSGA-III (3). Writes DIR/front.json, DIR/front.csv, "
                        "pairwise front plots, DIR/hypervolume.png and DIR/report.md (knee "
                        "design, the single-objective road-damage optimum of the same problem "
                        "from DIR/single_objective, trade-offs in numbers, Annex II verdicts); "
                        "checkpoints at most every 2 s and at a stop, and resumes when the same command is run "
                        "again.")
    pf.add_argument("--objectives", default="road_damage,ride_rms_w", metavar="LIST",
                    help="2 or 3 of: " + ", ".join(OBJECTIVES)
                    + " (default road_damage,ride_rms_w)")
    pf.add_argument("--out", type=Path, required=True, metavar="DIR")

    vf = sub.add_parser("verify-front", parents=[de_flags], help="check a front by the epsilon-constraint method",
                        description="At several levels along the front in DIR, minimise its "
                        "first objective with differential evolution (+ COBYLA) with the other "
                        "objectives bounded by a front design's values; every point found must "
                        "lie within 1 %% of the front. Writes DIR/verify_front.json and a "
                        "section of DIR/report.md. Exit status 1 when the front fails.")
    vf.add_argument("dir", type=Path, metavar="DIR")
    vf.add_argument("--levels", type=int, default=8, help="levels along the front, 5-10 (8)")

    design = _Parser(add_help=False)
    dg = design.add_argument_group("the design (parameters over the FMU's defaults)")
    dg.add_argument("--setup", choices=("table3", "table4"),
                    help="start from the study's Table 3 (linear) or Table 4 (nonlinear) "
                    "validation set: vehicle, tyres, suspension, road amplitude, 50 km/h")
    dg.add_argument("--result", type=Path, metavar="JSON",
                    help="an optimize result.json: its final design and fixed parameters")
    dg.add_argument("--params", type=Path, metavar="TOML",
                    help="TOML file of parameters (over --result)")
    dg.add_argument("--set", action="append", metavar="NAME=VALUE", dest="pairs",
                    help="set one parameter (repeatable; wins over --params)")
    dg.add_argument("--fmu", type=Path, default=DEFAULT_FMU, help=f"FMU (default {DEFAULT_FMU})")
    _add_mode_flag(dg)
    _add_executor_flags(dg)

    r = sub.add_parser("road-friendly", parents=[design],
                       help="EU road-friendly suspension test (Directive 96/53/EC Annex II)",
                       description="Run the Annex II test in simulation at full load "
                       "(preloaded mode): free oscillation of the body above the rear (driving) "
                       "axle after driving off an 80 mm step at 5 km/h, a pull-down to 1.5x the "
                       "axle load and release, and an 80 mm lift and drop, each with the "
                       "dampers fitted and removed. Writes DIR/road_friendly.json and "
                       "DIR/road_friendly.png and prints the verdict (exit status 0 either way).")
    r.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")

    q = sub.add_parser("speeds", parents=[design],
                       help="a design on roads x speeds: damage, road stress, DLC, comfort",
                       description="Simulate the design on each road at each speed and write "
                       "DIR/speeds.json, DIR/speeds.csv, DIR/speeds.png and DIR/report.md "
                       "(road damage, fourth-power road-stress factor, DLC, ISO 2631-1 "
                       "weighted comfort against speed).")
    q.add_argument("--road", default="iso:B,iso:C,iso:D",
                   help=f"comma list of roads: {ROAD_SPEC_HELP} (default iso:B,iso:C,iso:D)")
    q.add_argument("--speed", default="20:100:10",
                   help="speeds [km/h]: START:STOP:STEP or a comma list (default 20:100:10)")
    q.add_argument("--length", type=_positive("--length"), default=None,
                   help="road length of every run [m] (default 500: the time is length / V)")
    q.add_argument("--duration", type=_positive("--duration"), default=None,
                   help="simulated time of every run [s], instead of a common --length")
    _add_realizations_flag(q)
    q.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")

    from .sensitivity import DEFAULT_OUTPUTS, METHODS

    gs = sub.add_parser("sensitivity", parents=[design],
                        help="global sensitivity (Sobol, Morris) of road damage, DLC, comfort",
                        description="Sobol indices (first and total order, bootstrap 95 %% "
                        "intervals, checked at N and 2N) and Morris elementary effects of the "
                        "outputs to the suspension, vehicle and road factors, over ranges from "
                        "--ranges or the documented defaults (springs and dampers x0.5..1.5, "
                        "sprung mass and speed x0.75..1.25, tyre stiffness x0.7..1.3, ISO class "
                        "+-1). Writes DIR/sensitivity.json, DIR/sensitivity.png and "
                        "DIR/report.md.")
    gs.add_argument("--road", default="iso:C", metavar="ROAD",
                    help=f"road: {ROAD_SPEC_HELP} (default iso:C)")
    gs.add_argument("--speed", type=_finite("--speed"), metavar="KMH",
                    help="design speed [km/h] (default: the parameter V, 50 km/h)")
    gs.add_argument("--ranges", type=Path, metavar="TOML",
                    help="[ranges] table of name = [low, high] (SI; iso_class as a real class "
                    "number 1-8): exactly these factors vary")
    gs.add_argument("--outputs", default=",".join(DEFAULT_OUTPUTS), metavar="LIST",
                    help="comma list of: " + ", ".join(OBJECTIVES)
                    + f" (default {','.join(DEFAULT_OUTPUTS)})")
    gs.add_argument("--method", default=",".join(METHODS), metavar="LIST",
                    help="sobol, morris or both (default sobol,morris)")
    gs.add_argument("--n", type=int, default=256,
                    help="Sobol base sample N, a power of 2: 2N(D+2) runs (default 256)")
    gs.add_argument("--trajectories", type=int, default=20, help="Morris trajectories (20)")
    gs.add_argument("--length", type=_positive("--length"), default=500.0,
                    help="every run lasts the time of this much road at the design speed [m] "
                    "(default 500)")
    gs.add_argument("--seed", type=int, default=1, help="seed of the samples (1)")
    from .sensitivity import SENSITIVITY_REALIZATIONS

    _add_realizations_flag(gs, SENSITIVITY_REALIZATIONS, " every sample is simulated on (the "
                           "same seeds for all; the design itself on the default of speeds)")
    gs.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")

    sp = sub.add_parser("spectral", parents=[design],
                        help="exact stationary figures of a linear design on ISO 8608 roads",
                        description="For a linear suspension (k2 = k4 = 0) on ISO 8608 roads: "
                        "the exact stationary DLC, road-stress factor, road damage, r.m.s. and "
                        "ISO 2631-1 weighted acceleration and suspension travel, from the "
                        "model's transfer matrix and the road PSD (no simulation; "
                        "milliseconds per point). Prints a table; with --out also writes "
                        "DIR/spectral.json.")
    sp.add_argument("--road", default="iso:C",
                    help="comma list of ISO 8608 roads iso:A..iso:H (default iso:C)")
    sp.add_argument("--speed", default="80",
                    help="speeds [km/h]: START:STOP:STEP or a comma list (default 80)")
    sp.add_argument("--out", type=Path, metavar="DIR", help="also write DIR/spectral.json")

    e = sub.add_parser("export", help="build the FMU for another machine, with HOSTING.md",
                       description="Build HalfTruck.fmu from this source tree into DIR, check "
                       "it in a C host and a Python host without packages on this machine, and "
                       "write DIR/HOSTING.md (what a host needs, the check's results, every "
                       "failure message with its fix) with the host check itself "
                       "(DIR/check_host.py, DIR/fmi2_master.c) for the target machine.")
    e.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")

    c = sub.add_parser("check-host", help="does the FMU run in a C host and a bare Python here?",
                       description="Run a 10-s simulation of FMU in a C FMI master (compiled "
                       "with cc; in this environment and in a clean one) and in a Python host "
                       "without packages; print each result. Exit status 1 when one fails.")
    c.add_argument("fmu", type=Path, nargs="?", default=DEFAULT_FMU, metavar="FMU",
                   help=f"the .fmu file (default {DEFAULT_FMU})")
    return parser


def _add_mode_flag(group, both: bool = False) -> None:
    """--mode: the model's mode (one home; ``both``: the sweep's side-by-side choice)."""
    from .modes import DEFAULT_MODE, MODE_TEXT, MODES

    choices = [*MODES, "both"] if both else list(MODES)
    default = "both" if both else DEFAULT_MODE
    text = "; ".join(f"{m}: {t}" for m, t in MODE_TEXT.items())
    given = "--params" if both else "--params/--set/--result"
    group.add_argument("--mode", choices=choices, default=None,
                       help=f"{text}{'; both: each, side by side' if both else ''} (default "
                            f"{default}, or the mode of a gravity in {given})")


def _in_mode(mode: str | None, params: dict, explicit: dict) -> dict:
    """``params`` in ``mode`` (``--mode``; see :func:`halftruck.modes.with_mode`)."""
    from .modes import ModeError, with_mode

    try:
        return with_mode(params, mode, explicit)
    except ModeError as exc:
        raise UsageError(str(exc)) from None


def _add_realizations_flag(group, default: int | None = None, what: str = "") -> None:
    """--realizations K: independent realisations of a random road (one home)."""
    from .realizations import DEFAULT_REALIZATIONS

    default = DEFAULT_REALIZATIONS if default is None else default
    group.add_argument("--realizations", type=int, default=default, metavar="K",
                       help=f"independent realisations of a random road (iso, random; seeds "
                            f"road_seed .. road_seed + K - 1){what}: every index as mean and "
                            f"95 %% confidence interval (default {default})")


def _add_executor_flags(group) -> None:
    """--workers, --executor and --scheduler: where the simulations run (one home)."""
    from .executors import EXECUTORS

    group.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                       help="simulation processes (1: serial; default: CPU count); with "
                            "--executor dask the workers of the embedded LocalCluster")
    group.add_argument("--executor", choices=EXECUTORS, default="local",
                       help="local: this machine's processes (default); dask: a Dask cluster "
                            "(an embedded LocalCluster of --workers processes, or --scheduler)")
    group.add_argument("--scheduler", metavar="ADDRESS",
                       help="join the Dask cluster of this scheduler (e.g. tcp://host:8786); "
                            "implies --executor dask")


def _settings(args, settings_class=None):
    """The settings of ``settings_class`` (default GASettings) from their generated flags,
    checked, and ``--workers`` checked."""
    if settings_class is None:
        from .ga import GASettings as settings_class

    s = settings_class(**{f.name: getattr(args, f.name)
                          for f in dataclasses.fields(settings_class)})
    try:
        s.check()
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    _check_workers(args.workers)
    return s


def _point_problem(args):
    """The SuspensionProblem of ``--suspension``, ``--road``, ``--s`` and the problem flags."""
    from .param_files import read_bounds, read_params
    from .problem import SuspensionProblem

    explicit = read_params(args.params) if args.params else {}
    params = _in_mode(args.mode, _with_speed(explicit, args.speed), explicit)
    bounds = read_bounds(args.bounds) if args.bounds else {}
    return SuspensionProblem(args.suspension, args.road, args.s,
                             bounds=bounds.get(args.suspension), base_params=params,
                             road_friendly=args.road_friendly,
                             realizations=_realizations(args.realizations))


def _realizations(k: int) -> int:
    """``--realizations`` checked (one line on a bad count)."""
    from .realizations import RealizationError, check_count

    try:
        return check_count(k)
    except RealizationError as exc:
        raise UsageError(str(exc)) from None


def _check_workers(n: int) -> None:
    if not 1 <= n <= MAX_WORKERS:
        raise UsageError(f"--workers {n} must be in [1, {MAX_WORKERS}]")


def _split(text: str, allowed: tuple, flag: str) -> list[str]:
    items = [t.strip() for t in text.split(",") if t.strip()]
    for t in items:
        if t not in allowed:
            raise UsageError(f"{flag} {t!r} unknown; allowed: {', '.join(allowed)}")
    if not items:
        raise UsageError(f"{flag} is empty; allowed: {', '.join(allowed)}")
    if len(set(items)) != len(items):
        raise UsageError(f"{flag} {text!r} names a value twice")
    return items


@contextlib.contextmanager
def _simulations(args):
    """The executor of ``--fmu``, ``--workers``, ``--executor`` and ``--scheduler`` for one
    command, Ctrl-C and SIGTERM handled from here on; closed (no worker left behind) however
    the command ends."""
    _interruptible()
    executor = _executor(args)
    t0 = time.perf_counter()
    try:
        yield executor
    finally:
        if os.environ.get("HALFTRUCK_TIMING") == "1":  # for benchmarks/bench_studies.py
            wall = time.perf_counter() - t0
            sims = getattr(executor, "sim_seconds", 0.0)
            print(f"halftruck timing: wall {wall:.3f} s, simulations {sims:.3f} s over "
                  f"{executor.workers} workers", file=sys.stderr)
        executor.close()


def _executor(args, most: int | None = None):
    """The executor the flags of :func:`_add_executor_flags` ask for (at most ``most`` local
    workers)."""
    from .executors import make_executor

    kind = "dask" if args.scheduler else args.executor
    workers = args.workers if most is None else min(args.workers, most)
    return make_executor(args.fmu, workers, kind=kind, scheduler=args.scheduler)


def _check_de(args) -> None:
    """The differential-evolution flags of ``verify`` and ``verify-front``."""
    _check_workers(args.workers)
    if args.popsize < 1 or args.maxiter < 1:
        raise UsageError("--popsize and --maxiter must be >= 1")
    if not 0 <= args.seed < 2**32:
        raise UsageError(f"--seed {args.seed} must be in [0, 2^32)")


def _interruptible():
    from . import interrupt

    interrupt.install()


def _require_fmu(path: Path) -> None:
    """Refuse a missing or broken FMU before any work (one line, exit status 2)."""
    from .fmu_runner import check_fmu

    check_fmu(path)


def _model_id(fmu: Path) -> str:
    """The FMU's SHA-256, after :func:`_require_fmu`: part of every run's identity."""
    from .fmu_runner import fmu_sha256

    _require_fmu(fmu)
    return fmu_sha256(fmu)


def cmd_optimize(args) -> int:
    from .optimize import optimize, run_folder

    settings = _settings(args)
    problem = _point_problem(args)
    model = _model_id(args.fmu)
    run_folder(args.out, problem, settings, model).check()
    with _simulations(args) as executor:
        result = optimize(problem, executor, settings, out_dir=args.out, log=_log)
    where = args.out / "result.json"
    if result.design is not None:
        rf = result.road_friendly or {}
        verdict = {True: "passes", False: "fails"}.get(rf.get("passed"), "has no verdict in")
        fresh = result.fresh_realizations or {}
        on_fresh = ""
        if fresh.get("road_damage", {}).get("ci95"):
            x = fresh["road_damage"]
            on_fresh = (f"; on {x['realizations']} fresh realisations {x['mean']:.6g} N^4 "
                        f"(95 % interval {x['ci95'][0]:.6g} to {x['ci95'][1]:.6g})")
        print(f"{result.message}; road damage {result.design.road_damage:.6g} N^4 "
              f"({result.chosen}){on_fresh}; {verdict} the Annex II road-friendly test -> "
              f"{where}")
    else:
        print(f"{result.message} -> {where}")
    return 0


def cmd_sweep(args) -> int:
    from .param_files import read_bounds, read_params
    from .problem import SUSPENSIONS
    from .road_spec import parse_roads
    from .sweep import check_sweep_folder, parse_s_grid, run_sweep, sweep_problems

    settings = _settings(args)
    suspensions = _split(args.suspension, SUSPENSIONS, "--suspension")
    roads = [r.text for r in parse_roads(args.road)]
    try:
        s_values = parse_s_grid(args.s)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    from .modes import MODES, mode_of

    explicit = read_params(args.params) if args.params else {}
    params = _with_speed(explicit, args.speed)
    bounds = read_bounds(args.bounds) if args.bounds else {}
    if args.mode is None:  # both, unless --params fixes gravity
        modes = (mode_of(explicit),) if "gravity" in explicit else MODES
    else:
        modes = MODES if args.mode == "both" else (args.mode,)
    problems = [p for mode in modes for p in sweep_problems(
        suspensions, roads, s_values, bounds, _in_mode(mode, params, explicit),
        args.road_friendly, _realizations(args.realizations))]
    check_sweep_folder(args.out, problems, settings, _model_id(args.fmu))
    with _simulations(args) as executor:
        run_sweep(args.out, executor, problems, settings, log=_log)
    print(f"sweep done: {args.out / 'report.md'}")
    return 0


def cmd_verify(args) -> int:
    from .files import check_output_dir
    from .verify import load_sweep, verify_sweep

    _check_de(args)
    load_sweep(args.dir)
    check_output_dir(args.dir, "DIR")
    _require_fmu(args.fmu)
    with _simulations(args) as executor:
        verify_sweep(args.dir, executor, log=_log, seed=args.seed, popsize=args.popsize,
                     maxiter=args.maxiter)
    print(f"verified: {args.dir / 'report.md'}")
    return 0


def cmd_pareto(args) -> int:
    from .pareto import ParetoSettings, front_folder, pareto_front
    from .pareto_problem import ParetoProblem

    settings = _settings(args, ParetoSettings)
    base = _point_problem(args)
    problem = ParetoProblem(base, args.objectives)
    why = base.static_infeasibility()
    if why is not None:  # before the output folder is made: nothing is written
        raise UsageError(f"--s {args.s:g}: {why}")
    front_folder(args.out, problem, settings, _model_id(args.fmu)).check()
    with _simulations(args) as executor:
        result = pareto_front(problem, executor, settings, out_dir=args.out, log=_log)
    knee = ""
    if result.knee is not None:
        values = result.front[result.knee].objectives
        knee = "; knee " + ", ".join(f"{k} {v:.4g}" for k, v in values.items())
    print(f"{result.message}{knee} -> {args.out / 'report.md'}")
    return 0


def cmd_verify_front(args) -> int:
    from .files import check_output_dir
    from .front_verify import load_front, verify_front

    _check_de(args)
    if not 5 <= args.levels <= 10:
        raise UsageError(f"--levels {args.levels} must be in [5, 10]")
    load_front(args.dir)
    check_output_dir(args.dir, "DIR")
    _require_fmu(args.fmu)
    with _simulations(args) as executor:
        out = verify_front(args.dir, executor, levels=args.levels, seed=args.seed,
                           popsize=args.popsize, maxiter=args.maxiter, log=_log)
    largest = out["largest_epsilon_pct"]
    print(f"{'PASS' if out['passed'] else 'FAIL'}: largest epsilon to the front "
          + (f"{largest:+.3f} %" if largest is not None else "n/a")
          + f" (tolerance {out['tolerance_pct']:g} %) -> {args.dir / 'report.md'}")
    return 0 if out["passed"] else 1


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def cmd_validate(args) -> int:
    from .validate import CASES, SPECTRAL_CASES, run_validation

    cases, spectral = CASES, SPECTRAL_CASES
    if args.case:
        known = {c.name: c for c in CASES + SPECTRAL_CASES}
        unknown = [n for n in args.case if n not in known]
        if unknown:
            raise UsageError(f"--case {unknown[0]!r} unknown; allowed: {', '.join(known)}")
        cases = tuple(c for c in CASES if c.name in args.case)
        spectral = tuple(c for c in SPECTRAL_CASES if c.name in args.case)
    _require_fmu(args.fmu)
    report = run_validation(args.fmu, args.out, cases, spectral_cases=spectral)
    print(f"{'PASS' if report['passed'] else 'FAIL'}: {args.out / 'report.md'}")
    return 0 if report["passed"] else 1


def cmd_simulate(args) -> int:
    from .files import atomic_write, check_output_dir, ensure_output_dir, save_figure, write_json
    from halftruck_phys.parameters import PARAM_BY_NAME, ROAD_NAMES, defaults

    from .fmu_runner import FmuRunner
    from .param_files import parse_pairs, read_params
    from .road_spec import check_covers, parse_road

    explicit = read_params(args.params) if args.params else {}
    explicit.update(parse_pairs(args.pairs))
    params = _in_mode(args.mode, _with_speed(explicit, args.speed), explicit)
    if args.road:
        spec = parse_road(args.road)
        params.update(spec.params)
        road, default_duration = spec.text, spec.duration
    else:
        road = ROAD_NAMES[params.get("road", PARAM_BY_NAME["road"].default)]
        default_duration = ROAD_DURATION[road]
    duration = args.duration or default_duration
    if duration > MAX_DURATION:
        raise UsageError(f"--duration {duration:g} s must be at most {MAX_DURATION:g} s")
    if args.interval > duration:
        raise UsageError(f"--interval {args.interval:g} s exceeds --duration {duration:g} s")
    if duration / args.interval > MAX_SAMPLES:
        raise UsageError(f"--interval {args.interval:g} s gives {duration / args.interval:.3g} "
                         f"samples over {duration:g} s; at most {MAX_SAMPLES:.0e}")
    if args.road:
        speed = params.get("V", PARAM_BY_NAME["V"].default)
        check_covers(spec, speed * duration, f"{duration:g} s at {speed * 3.6:g} km/h",
                     params.get("road_dx", PARAM_BY_NAME["road_dx"].default))
    _require_fmu(args.fmu)
    check_output_dir(args.out)
    from .realizations import is_random, plus_minus, realizations, summarize

    k = _realizations(args.realizations) if is_random({**defaults(), **params}) else 1
    with FmuRunner(args.fmu) as runner:
        run = runner.run(params, duration, output_interval=args.interval)
        # The series and plot are of the first realisation; the indices of all of them.
        others = [(runner.run(p, duration, outputs=()).indices, "")
                  for p in realizations({**defaults(), **params}, k)[1:]]
    summary = summarize([(run.indices, ""), *others])[0] if k > 1 else None
    ensure_output_dir(args.out)
    table = run.to_structured()
    names = table.dtype.names
    lines = [",".join(names)]
    lines += [",".join([f"{row[0]:.9g}", *(f"{v:.12g}" for v in list(row)[1:])])
              for row in table]
    atomic_write(args.out / "outputs.csv", "\n".join(lines) + "\n")
    from .validate import comfort_sentence

    from .modes import mode_of

    comfort = comfort_sentence(run.indices, duration)
    record = {"duration": duration, "mode": mode_of(run.params), **run.to_dict(),
              "iso_2631_1": comfort}
    if summary is not None:
        record.update({"indices": summary, "first_realization": run.indices})
    write_json(args.out / "indices.json", record)
    save_figure(run.plot(title=f"{road} road, {duration:g} s"
                         + (f" (realisation 1 of {k})" if k > 1 else "")),
                args.out / "simulation.png")

    def shown(name, fmt):
        return (format(run.indices[name], fmt) if summary is None
                else plus_minus(summary[name], fmt))

    print(f"{mode_of(run.params)} mode" + (f", mean ± 95 % half-width of {k} realisations"
                                           if k > 1 else "")
          + f": road_damage = {shown('road_damage', '.6g')} N^4, ride_rms_w = "
          f"{shown('ride_rms_w', '.6g')} m/s^2, DLC f/r = {shown('dlc_f', '.4f')}/"
          f"{shown('dlc_r', '.4f')} -> {args.out}\n{comfort}"
          + (" (realisation 1)" if k > 1 else ""))
    return 0


def _with_speed(params: dict, kmh: float | None) -> dict:
    """``params`` with ``V`` from ``--speed`` [km/h] when given."""
    from .road_spec import check_speed

    if kmh is not None:
        params = {**params, "V": check_speed(kmh)}
    return params


def _design_params(args) -> dict:
    """FMU parameters of the design of ``--setup``, ``--result``, ``--mode``, ``--params`` and
    ``--set``, in that order (``--mode`` must not contradict a ``gravity`` of the last two)."""
    from halftruck_phys.parameters import TABLE3_LINEAR, TABLE4_NONLINEAR

    from .param_files import parse_pairs, read_params

    params = dict({"table3": TABLE3_LINEAR, "table4": TABLE4_NONLINEAR}.get(args.setup, {}))
    if args.result is not None:
        from .results import OptimizationResult

        try:
            result = OptimizationResult.from_dict(json.loads(args.result.read_text()))
        except OSError as exc:
            raise UsageError(f"--result {args.result}: cannot be read "
                             f"({exc.strerror or exc})") from None
        except (ValueError, TypeError, KeyError, AttributeError) as exc:
            raise UsageError(f"--result {args.result}: not a halftruck result.json "
                             f"({type(exc).__name__})") from None
        if result.design is None:
            raise UsageError(f"--result {args.result}: the run has no design ({result.message})")
        params.update(result.problem.get("base_params", {}))
        params.update(result.design.params)
    explicit = read_params(args.params) if args.params else {}
    explicit.update(parse_pairs(args.pairs))
    return _in_mode(args.mode, {**params, **explicit}, explicit)


def cmd_road_friendly(args) -> int:
    from .files import check_output_dir, ensure_output_dir, save_figure, write_json
    from .road_friendly import road_friendly_test

    if args.mode == "paper":
        raise UsageError("--mode paper: the Annex II test is defined at maximum load under "
                         "gravity, so it always runs in preloaded mode")
    params = _design_params(args)
    _check_workers(args.workers)
    model = _model_id(args.fmu)
    check_output_dir(args.out)
    executor = _executor(args, most=6)
    try:
        result = road_friendly_test(executor, params)
    finally:
        executor.close()
    result.model = model
    ensure_output_dir(args.out)
    write_json(args.out / "road_friendly.json", result.to_dict())
    save_figure(result.figure(), args.out / "road_friendly.png")
    print(f"Directive 96/53/EC Annex II: {result.summary()} -> {args.out}")
    return 0


def cmd_speeds(args) -> int:
    from .files import atomic_write, check_output_dir, ensure_output_dir, save_figure, write_json
    from .road_spec import check_covers, parse_roads, parse_speeds
    from .speeds import DEFAULT_LENGTH, report, run_speed_study

    params = _design_params(args)
    roads = parse_roads(args.road)
    speeds = parse_speeds(args.speed)
    k = _realizations(args.realizations)
    if args.duration is not None and args.length is not None:
        raise UsageError("--length and --duration exclude each other: give one")
    longest = args.duration or (args.length or DEFAULT_LENGTH) / (min(speeds) / 3.6)
    if longest > MAX_DURATION:
        raise UsageError(f"the longest run would be {longest:g} s; at most {MAX_DURATION:g} s")
    reach = (args.duration * max(speeds) / 3.6 if args.duration
             else args.length or DEFAULT_LENGTH)
    for road in roads:
        check_covers(road, reach, "the longest run", params.get("road_dx", 0.05))
    _check_workers(args.workers)
    _model_id(args.fmu)
    check_output_dir(args.out)
    with _simulations(args) as executor:
        study = run_speed_study(executor, params, roads, speeds,
                                length=args.length or DEFAULT_LENGTH, duration=args.duration,
                                realizations_per_point=k, log=_log)
    ensure_output_dir(args.out)
    write_json(args.out / "speeds.json", study.to_dict())
    atomic_write(args.out / "speeds.csv", study.table_csv())
    save_figure(study.figure(), args.out / "speeds.png")
    atomic_write(args.out / "report.md", report(study))
    failed = sum(p.indices is None for p in study.points)
    print(f"{len(study.points)} points ({failed} failed) in {study.wall_time_s:.1f} s -> "
          f"{args.out / 'report.md'}")
    return 0


def cmd_sensitivity(args) -> int:
    from .files import atomic_write, check_output_dir, ensure_output_dir, save_figure, write_json
    from .objectives import OBJECTIVES
    from .param_files import read_toml
    from .road_spec import check_covers, parse_road
    from .sensitivity import (METHODS, SensitivityError, check_ranges, default_ranges, report,
                              run_sensitivity)
    from halftruck_phys.parameters import defaults

    params = _with_speed(_design_params(args), args.speed)
    spec = parse_road(args.road)
    params.update(spec.params)
    full = {**defaults(), **params}
    outputs = _split(args.outputs, tuple(OBJECTIVES), "--outputs")
    methods = _split(args.method, METHODS, "--method")
    if not 0 <= args.seed < 2**32:
        raise UsageError(f"--seed {args.seed} must be in [0, 2^32)")
    if args.n < 2 or args.n & (args.n - 1) or args.n > 65536:
        raise UsageError(f"--n {args.n} must be a power of 2 in [2, 65536]")
    if not 2 <= args.trajectories <= 10000:
        raise UsageError(f"--trajectories {args.trajectories} must be in [2, 10000]")
    try:
        if args.ranges:
            data = read_toml(args.ranges, "--ranges")
            if set(data) != {"ranges"} or not isinstance(data["ranges"], dict):
                raise UsageError(f"--ranges {args.ranges}: expected one [ranges] table of "
                                 f"name = [low, high]")
            ranges = check_ranges(data["ranges"], full, f"--ranges {args.ranges}")
        else:
            ranges = check_ranges(default_ranges(full), full, "default ranges")
    except SensitivityError as exc:
        raise UsageError(str(exc)) from None
    duration = args.length / full["V"]
    if duration > MAX_DURATION:
        raise UsageError(f"--length {args.length:g} m at {full['V'] * 3.6:g} km/h is "
                         f"{duration:g} s; at most {MAX_DURATION:g} s")
    fastest = ranges.get("V", (full["V"], full["V"]))[1]
    check_covers(spec, fastest * duration, f"{duration:g} s at up to {fastest * 3.6:g} km/h",
                 full["road_dx"])
    _check_workers(args.workers)
    _model_id(args.fmu)
    check_output_dir(args.out)
    with _simulations(args) as executor:
        try:
            result = run_sensitivity(executor, params, ranges=ranges, outputs=outputs,
                                     methods=methods, n=args.n, trajectories=args.trajectories,
                                     duration=duration, seed=args.seed,
                                     realizations_per_sample=_realizations(args.realizations),
                                     log=_log)
        except SensitivityError as exc:
            raise UsageError(str(exc)) from None
    ensure_output_dir(args.out)
    write_json(args.out / "sensitivity.json", result.to_dict())
    save_figure(result.figure(), args.out / "sensitivity.png")
    atomic_write(args.out / "report.md", report(result))
    for out in outputs:
        print(f"{out}: {' > '.join(result.ranking[out])}")
    print(f"-> {args.out / 'report.md'}")
    return 0


def cmd_spectral(args) -> int:
    from .files import check_output_dir, ensure_output_dir, write_json
    from .records import jsonable
    from .road_spec import parse_roads, parse_speeds
    from .spectral import FIGURES, spectral_figures

    params = _design_params(args)
    roads = parse_roads(args.road)
    speeds = parse_speeds(args.speed)
    for road in roads:
        if road.kind != "iso":
            raise UsageError(f"--road {road.text}: exact spectral figures need an ISO 8608 "
                             f"road (iso:A .. iso:H)")
    if args.out is not None:
        check_output_dir(args.out)
    rows = [spectral_figures({**params, **road.params, "V": v / 3.6})
            for road in roads for v in speeds]
    shown = ("dlc_f", "dlc_r", "road_stress_f", "road_stress_r", "ride_rms", "ride_rms_w",
             "travel_rms_f", "travel_rms_r")
    print("road    km/h " + " ".join(f"{n:>13s}" for n in shown))
    i = 0
    for road in roads:
        for v in speeds:
            print(f"{road.text:7s} {v:4g} " + " ".join(f"{rows[i].figures[n]:13.6g}"
                                                       for n in shown))
            for note in rows[i].notes:
                print(f"        note: {note}")
            i += 1
    if args.out is not None:
        ensure_output_dir(args.out)
        write_json(args.out / "spectral.json", jsonable({
            "units": {n: u for n, (u, _) in FIGURES.items()},
            "points": [{"road": road.text, "speed_kmh": v, **rows[j * len(speeds) + k].to_dict()}
                       for j, road in enumerate(roads) for k, v in enumerate(speeds)]}))
        print(f"-> {args.out / 'spectral.json'}")
    return 0


def cmd_export(args) -> int:
    from . import host_check
    from .export import export

    if args.out.exists() and not args.out.is_dir():
        raise UsageError(f"--out {args.out}: exists and is not a folder")
    facts = export(args.out)
    print(host_check.format_report(facts["checks"]))
    print(f"wrote {args.out / 'HalfTruck.fmu'} ({facts['size_bytes'] / 1024:.0f} KiB), "
          f"{args.out / 'HOSTING.md'}, check_host.py, fmi2_master.c")
    return 0 if host_check.all_passed(facts["checks"]) else 1


def cmd_check_host(args) -> int:
    from . import host_check

    _require_fmu(args.fmu)
    results = host_check.check_host(args.fmu)
    print(host_check.format_report(results))
    return 0 if host_check.all_passed(results) else 1




#: What an interruption of each command leaves behind (the line printed on Ctrl-C / SIGTERM).
_INTERRUPTED = {
    "optimize": "every finished simulation is checkpointed: run the same command again to "
                "resume",
    "sweep": "finished points and every finished simulation of the current one are kept: run "
             "the same command again to resume",
    "verify": "verification keeps no checkpoint: run it again to start over",
    "speeds": "a speed study keeps no checkpoint: run it again to start over",
    "pareto": "every finished simulation is checkpointed: run the same command again to "
              "resume",
    "verify-front": "verification keeps no checkpoint: run it again to start over",
    "sensitivity": "a sensitivity study keeps no checkpoint: run it again to start over",
}


def main(argv: list[str] | None = None) -> int:
    from .executors import ExecutorError
    from .files import OutputError
    from .fmu_runner import FmuFileError, FmuRunError
    from .param_files import InputFileError
    from .problem import ProblemError
    from .road_friendly import RoadFriendlyError
    from .road_spec import RoadSpecError
    from .run_folder import RunFolderError
    from .spectral import SpectralError
    from .front_verify import FrontFileError
    from .verify import SweepFileError

    command = None
    try:
        args = build_parser().parse_args(argv)
        command = args.command
        return {"validate": cmd_validate, "simulate": cmd_simulate, "optimize": cmd_optimize,
                "sweep": cmd_sweep, "verify": cmd_verify, "export": cmd_export,
                "check-host": cmd_check_host, "road-friendly": cmd_road_friendly,
                "speeds": cmd_speeds, "pareto": cmd_pareto,
                "verify-front": cmd_verify_front, "sensitivity": cmd_sensitivity,
                "spectral": cmd_spectral}[command](args)
    except (UsageError, InputFileError, ProblemError, RunFolderError, OutputError,
            FmuFileError, ExecutorError, SweepFileError, RoadSpecError, FrontFileError,
            SpectralError) as exc:
        print(f"halftruck: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"halftruck: interrupted; {_INTERRUPTED.get(command, 'nothing is kept')}",
              file=sys.stderr)
        return 130
    except (FmuRunError, RoadFriendlyError) as exc:  # an FMU failure: one line, no traceback
        print(f"halftruck: error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    raise SystemExit(main())
