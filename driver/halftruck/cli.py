"""Command line: ``halftruck validate | simulate | optimize | sweep | verify | export |
check-host``.

Bad input exits with status 2 and one line that names the field and what is allowed; nothing is
written in that case.
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
import tomllib
from pathlib import Path

from halftruck_phys.parameters import PARAM_BY_NAME, ROAD_NAMES

DEFAULT_FMU = Path("models/HalfTruck.fmu")
ROAD_BY_NAME = {v: k for k, v in ROAD_NAMES.items()}


class UsageError(Exception):
    """Invalid command-line input; the message is the one line to print."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, not the usage block
        raise UsageError(message)


def _coerce(name: str, raw) -> object:
    spec = PARAM_BY_NAME.get(name)
    if spec is None:
        raise UsageError(f"unknown parameter {name!r}; known: {', '.join(PARAM_BY_NAME)}")
    try:
        if spec.kind == "boolean":
            if isinstance(raw, bool):
                value = raw
            elif str(raw).lower() in ("1", "true", "yes", "on"):
                value = True
            elif str(raw).lower() in ("0", "false", "no", "off"):
                value = False
            else:
                raise ValueError
        elif spec.kind == "integer":
            if name == "road" and str(raw) in ROAD_BY_NAME:
                raw = ROAD_BY_NAME[str(raw)]
            value = int(raw)
            if isinstance(raw, float) and raw != value:
                raise ValueError
        else:
            value = float(raw)
    except (TypeError, ValueError):
        raise UsageError(f"{name} = {raw!r} is not a valid {spec.kind}; allowed "
                         f"{spec.allowed()}") from None
    problem = spec.check(value)
    if problem:
        raise UsageError(problem)
    return value


def parse_params(pairs, toml_file: Path | None) -> dict:
    """Merge a TOML file (top-level keys or a ``[params]`` table) with ``NAME=VALUE`` pairs."""
    params: dict = {}
    if toml_file is not None:
        try:
            data = tomllib.loads(Path(toml_file).read_text())
        except FileNotFoundError:
            raise UsageError(f"--params: file not found: {toml_file}") from None
        except (tomllib.TOMLDecodeError, UnicodeDecodeError, OSError) as exc:
            raise UsageError(f"--params: cannot read {toml_file} as TOML: {exc}") from None
        table = data.get("params", data)
        if not isinstance(table, dict):
            raise UsageError("--params: [params] must be a table of NAME = value")
        for name, raw in table.items():
            params[name] = _coerce(name, raw)
    for pair in pairs or []:
        name, sep, raw = pair.partition("=")
        if not sep:
            raise UsageError(f"--set {pair!r}: expected NAME=VALUE")
        params[name.strip()] = _coerce(name.strip(), raw.strip())
    return params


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


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="halftruck", description="Half-truck suspension FMU: simulate and "
                     "validate against an independent scipy reference.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    v = sub.add_parser("validate", help="FMU vs independent reference report",
                       description="Run the validation cases (linear/nonlinear x sine/bump, "
                       "random road, preloaded) on the FMU and the scipy reference; write "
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
    s.add_argument("--road", choices=sorted(ROAD_BY_NAME), help="road profile (default: sine)")
    s.add_argument("--duration", type=_positive("--duration"), default=None,
                   help="simulated time [s] (default 10 for sine/random, 5 for bump)")
    s.add_argument("--interval", type=_positive("--interval"), default=1e-3,
                   help="output (communication) interval [s] (default 0.001)")
    s.add_argument("--params", type=Path, metavar="TOML",
                   help="TOML file of parameters (top level or a [params] table)")
    s.add_argument("--set", action="append", metavar="NAME=VALUE", dest="pairs",
                   help="set one parameter (repeatable; wins over --params)")
    ga_flags = _Parser(add_help=False)
    g = ga_flags.add_argument_group("GA settings (defaults: the study's Table 2)")
    g.add_argument("--population", type=int, default=20, help="designs per generation (20)")
    g.add_argument("--generations", type=int, default=100, help="max generations (100)")
    g.add_argument("--elitism", type=int, default=2, help="elite count (2)")
    g.add_argument("--crossover", type=float, default=None,
                   help="crossover probability (0.8 linear, 0.9 nonlinear)")
    g.add_argument("--mutation", type=float, default=None,
                   help="per-gene mutation probability (default 1 / number of variables)")
    g.add_argument("--operators", choices=["sbx", "uniform"], default="sbx",
                   help="sbx: SBX crossover + polynomial mutation (default); uniform: scattered "
                   "crossover + uniform replacement (MATLAB-like)")
    g.add_argument("--parents", type=int, default=None,
                   help="parents selected by rank per generation (default: half the population)")
    g.add_argument("--stall-generations", type=int, default=50,
                   help="stop when the best improved <= tolerance over this many generations")
    g.add_argument("--tolerance", type=float, default=1e-6, help="relative stall tolerance")
    g.add_argument("--seed", type=int, default=1, help="seed of the GA (same seed, same result)")
    g.add_argument("--no-refine", action="store_true", help="skip the COBYLA refinement")
    g.add_argument("--refine-evaluations", type=int, default=150,
                   help="simulation budget of the refinement (150)")
    g.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                   help="simulation processes (1: serial; default: CPU count)")
    g.add_argument("--bounds", type=Path, metavar="TOML",
                   help="bounds overrides: [linear]/[nonlinear] tables of name = [low, high] (SI)")
    g.add_argument("--params", type=Path, metavar="TOML",
                   help="fixed FMU parameters (vehicle, mode) as for simulate")
    g.add_argument("--fmu", type=Path, default=DEFAULT_FMU, help=f"FMU (default {DEFAULT_FMU})")

    o = sub.add_parser("optimize", parents=[ga_flags], help="GA road-damage optimisation",
                       description="Minimise the FMU's road damage over the suspension for one "
                       "road and static-deflection limit s. Writes DIR/result.json and "
                       "DIR/convergence.png; checkpoints every generation and resumes when the "
                       "same command is run again.")
    o.add_argument("--suspension", required=True, choices=["linear", "nonlinear"])
    o.add_argument("--road", required=True, choices=["sine", "bump", "random"])
    o.add_argument("--s", required=True, type=float, help="allowed static deflection [m], > 0")
    o.add_argument("--out", type=Path, required=True, metavar="DIR")

    w = sub.add_parser("sweep", parents=[ga_flags], help="optimise a grid of s (study tables)",
                       description="Optimise every suspension x road x s point (default: the "
                       "study's grid) and write DIR/sweep.json, tables, Figs. 4/8 and "
                       "DIR/report.md. Finished points are never recomputed.")
    w.add_argument("--suspension", default="linear,nonlinear", help="comma list")
    w.add_argument("--road", default="sine,bump", help="comma list of sine, bump, random")
    w.add_argument("--s", default="0.05:0.23:0.02", help="START:STOP:STEP or comma list [m]")
    w.add_argument("--out", type=Path, required=True, metavar="DIR")

    f = sub.add_parser("verify", help="gap of a finished sweep to differential evolution",
                       description="For each point of a finished sweep in DIR, run scipy's "
                       "differential_evolution on the same problem with a larger budget and "
                       "add the GA's gap to the tables and report.")
    f.add_argument("dir", type=Path, metavar="DIR")
    f.add_argument("--fmu", type=Path, default=DEFAULT_FMU, help=f"FMU (default {DEFAULT_FMU})")
    f.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    f.add_argument("--seed", type=int, default=1)
    f.add_argument("--popsize", type=int, default=15, help="DE population per variable (15)")
    f.add_argument("--maxiter", type=int, default=60, help="DE generations (60)")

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


def _settings(args):
    from .optimize import GASettings

    s = GASettings(population=args.population, generations=args.generations,
                   elitism=args.elitism, crossover=args.crossover, mutation=args.mutation,
                   parents=args.parents,
                   stall_generations=args.stall_generations, tolerance=args.tolerance,
                   seed=args.seed, refine=not args.no_refine, operators=args.operators,
                   refine_evaluations=args.refine_evaluations)
    try:
        s.check()
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    if args.workers < 1:
        raise UsageError(f"--workers {args.workers} must be >= 1")
    return s


def _bounds(path: Path | None) -> dict:
    if path is None:
        return {}
    data = _read_toml(path, "--bounds")
    out = {}
    for susp, table in data.items():
        if susp not in ("linear", "nonlinear") or not isinstance(table, dict):
            raise UsageError(f"--bounds: top-level tables must be [linear] or [nonlinear], "
                             f"got {susp!r}")
        out[susp] = table
    return out


def _read_toml(path: Path, flag: str) -> dict:
    try:
        return tomllib.loads(Path(path).read_text())
    except FileNotFoundError:
        raise UsageError(f"{flag}: file not found: {path}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError, OSError) as exc:
        raise UsageError(f"{flag}: cannot read {path} as TOML: {exc}") from None


def _split(text: str, allowed: tuple, flag: str) -> list[str]:
    items = [t.strip() for t in text.split(",") if t.strip()]
    for t in items:
        if t not in allowed:
            raise UsageError(f"{flag} {t!r} unknown; allowed: {', '.join(allowed)}")
    if not items:
        raise UsageError(f"{flag} is empty; allowed: {', '.join(allowed)}")
    return items


def _interruptible():
    from . import interrupt

    interrupt.install()


def cmd_optimize(args) -> int:
    from .executors import make_executor
    from .optimize import optimize
    from .problem import ProblemError, SuspensionProblem

    settings = _settings(args)
    params = parse_params(None, args.params)
    try:
        problem = SuspensionProblem(args.suspension, args.road, args.s,
                                    bounds=_bounds(args.bounds).get(args.suspension),
                                    base_params=params)
    except ProblemError as exc:
        raise UsageError(str(exc)) from None
    _require_fmu(args.fmu)
    _check_checkpoint(args.out, problem, settings)
    _interruptible()
    executor = make_executor(args.fmu, args.workers)
    try:
        result = optimize(problem, executor, settings, out_dir=args.out, log=_log)
    finally:
        executor.close()
    best = result.best_road_damage()
    print(f"{result.message}; road damage {best:.6g} N^4 -> {args.out / 'result.json'}"
          if best is not None else f"{result.message} -> {args.out / 'result.json'}")
    return 0


def _check_checkpoint(out: Path, problem, settings) -> None:
    """Refuse, before anything is written, to mix a different run into ``out``."""
    from .optimize import check_output_dir

    try:
        check_output_dir(out, problem, settings)
    except ValueError as exc:
        raise UsageError(str(exc).replace("another output folder", "another --out")) from None


def cmd_sweep(args) -> int:
    from .executors import make_executor
    from .problem import ProblemError, SuspensionProblem
    from .sweep import parse_s_grid, point_dir, run_sweep

    settings = _settings(args)
    suspensions = _split(args.suspension, ("linear", "nonlinear"), "--suspension")
    roads = _split(args.road, ("sine", "bump", "random"), "--road")
    try:
        s_values = parse_s_grid(args.s)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    params = parse_params(None, args.params)
    bounds = _bounds(args.bounds)
    try:
        problems = [SuspensionProblem(su, ro, s, bounds=bounds.get(su), base_params=params)
                    for su in suspensions for ro in roads for s in s_values]
    except ProblemError as exc:
        raise UsageError(str(exc)) from None
    _require_fmu(args.fmu)
    for p in problems:
        _check_checkpoint(point_dir(args.out, p.suspension, p.road, p.s), p, settings)
    _interruptible()
    executor = make_executor(args.fmu, args.workers)
    try:
        run_sweep(args.out, executor, suspensions=suspensions, roads=roads, s_values=s_values,
                  settings=settings, bounds=bounds, base_params=params, log=_log)
    finally:
        executor.close()
    print(f"sweep done: {args.out / 'report.md'}")
    return 0


def cmd_verify(args) -> int:
    from .executors import make_executor
    from .verify import verify_sweep

    if not (args.dir / "sweep.json").is_file():
        raise UsageError(f"{args.dir}: no sweep.json (run halftruck sweep --out {args.dir})")
    if args.workers < 1 or args.popsize < 1 or args.maxiter < 1:
        raise UsageError("--workers, --popsize and --maxiter must be >= 1")
    _require_fmu(args.fmu)
    _interruptible()
    executor = make_executor(args.fmu, args.workers)
    try:
        verify_sweep(args.dir, executor, log=_log, seed=args.seed, popsize=args.popsize,
                     maxiter=args.maxiter)
    finally:
        executor.close()
    print(f"verified: {args.dir / 'report.md'}")
    return 0


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def cmd_validate(args) -> int:
    from .validate import CASES, run_validation

    cases = CASES
    if args.case:
        known = {c.name: c for c in CASES}
        unknown = [n for n in args.case if n not in known]
        if unknown:
            raise UsageError(f"--case {unknown[0]!r} unknown; allowed: {', '.join(known)}")
        cases = tuple(known[n] for n in args.case)
    _require_fmu(args.fmu)
    report = run_validation(args.fmu, args.out, cases)
    print(f"{'PASS' if report['passed'] else 'FAIL'}: {args.out / 'report.md'}")
    return 0 if report["passed"] else 1


def cmd_simulate(args) -> int:
    from .fmu_runner import FmuRunner
    from .plots import simulation_figure
    from .records import write_json

    params = parse_params(args.pairs, args.params)
    if args.road:
        params["road"] = ROAD_BY_NAME[args.road]
    road = params.get("road", PARAM_BY_NAME["road"].default)
    duration = args.duration or (5.0 if road == 2 else 10.0)
    if args.interval > duration:
        raise UsageError(f"--interval {args.interval:g} s exceeds --duration {duration:g} s")
    _require_fmu(args.fmu)
    with FmuRunner(args.fmu) as runner:
        run = runner.run(params, duration, output_interval=args.interval)
    args.out.mkdir(parents=True, exist_ok=True)
    names = list(run.series)
    with open(args.out / "outputs.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["time", *names])
        for i, t in enumerate(run.time):
            w.writerow([f"{t:.9g}", *(f"{run.series[n][i]:.12g}" for n in names)])
    write_json(args.out / "indices.json", {"duration": duration, **run.to_dict()})
    fig = simulation_figure(run.time, run.series,
                            title=f"{ROAD_NAMES[int(run.params['road'])]} road, {duration:g} s")
    fig.savefig(args.out / "simulation.png", dpi=110)
    print(f"road_damage = {run.indices['road_damage']:.6g} N^4, ride_rms = "
          f"{run.indices['ride_rms']:.6g} m/s^2 -> {args.out}")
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


def _require_fmu(path: Path) -> None:
    if not Path(path).is_file():
        raise UsageError(f"--fmu {path}: file not found (build it: python build_fmu.py)")


def main(argv: list[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
        return {"validate": cmd_validate, "simulate": cmd_simulate, "optimize": cmd_optimize,
                "sweep": cmd_sweep, "verify": cmd_verify, "export": cmd_export,
                "check-host": cmd_check_host}[args.command](args)
    except UsageError as exc:
        print(f"halftruck: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("halftruck: interrupted; the last finished generation is checkpointed: run the "
              "same command again to resume", file=sys.stderr)
        return 130
    except Exception as exc:  # an FMU failure and the like: one line, not a traceback
        from .fmu_runner import FmuRunError

        if isinstance(exc, FmuRunError):
            print(f"halftruck: error: {exc}", file=sys.stderr)
            return 1
        raise


if __name__ == "__main__":
    raise SystemExit(main())
