"""Command line: ``halftruck validate`` and ``halftruck simulate``.

Bad input exits with status 2 and one line that names the field and what is allowed; nothing is
written in that case.
"""

from __future__ import annotations

import argparse
import csv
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
            raise argparse.ArgumentTypeError(f"{flag} must be a number > 0, got {text!r}")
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
    return parser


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


def _require_fmu(path: Path) -> None:
    if not Path(path).is_file():
        raise UsageError(f"--fmu {path}: file not found (build it: python build_fmu.py)")


def main(argv: list[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
        return {"validate": cmd_validate, "simulate": cmd_simulate}[args.command](args)
    except UsageError as exc:
        print(f"halftruck: error: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # an FMU failure and the like: one line, not a traceback
        from .fmu_runner import FmuRunError

        if isinstance(exc, FmuRunError):
            print(f"halftruck: error: {exc}", file=sys.stderr)
            return 1
        raise


if __name__ == "__main__":
    raise SystemExit(main())
