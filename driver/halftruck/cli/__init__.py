"""Command line: ``halftruck validate | simulate | spectral | vehicle | optimize | sweep | verify | pareto
| verify-front | road-friendly | speeds | sensitivity | build-fmu | export | check-host``.

One module per command group (:mod:`~halftruck.cli.model`, :mod:`~halftruck.cli.optimization`,
:mod:`~halftruck.cli.studies`, :mod:`~halftruck.cli.fmu`); a command is its flags, one library
call and one printed line. Shared flags are declared once (:mod:`~halftruck.cli.flags`).

Every :class:`~halftruck.core.errors.HalftruckError` (bad input or state the user can fix) exits
with status 2 and one line that names the field and what is allowed; nothing is written in that
case. A failed simulation exits with status 1, an interruption with 130.
"""

from __future__ import annotations

import sys

from halftruck_phys.files import shortened

from halftruck.cli import fmu, model, optimization, studies
from halftruck.cli.flags import Parser, design_flags
from halftruck.core import interrupt
from halftruck.core.errors import HalftruckError, SimulationFailure, UsageError

__all__ = ["build_parser", "main"]


def build_parser() -> Parser:
    parser = Parser(prog="halftruck", description="Half-truck suspension FMU: simulate and "
                    "validate against an independent scipy reference.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    design = design_flags()
    model.register(sub, design)
    optimization.register(sub)
    studies.register(sub, design)
    fmu.register(sub)
    for name in VEHICLE_PENDING:
        sub.choices[name].add_argument(
            "--vehicle", metavar="NAME|FILE", default=None,
            help="only study (the parameter table's half truck) for now: this command does "
            "not yet run other vehicles (docs/vehicles.md says which do)")
    return parser


#: The commands the issue asks to take --vehicle that still run only the study's half truck:
#: they take the flag and refuse any other vehicle in one line that says so.
VEHICLE_PENDING = ("simulate", "speeds", "optimize", "pareto", "sensitivity", "road-friendly",
                   "compare-suspensions", "semiactive")


def refuse_pending_vehicle(args) -> None:
    """A ``--vehicle`` other than ``study`` on a command of :data:`VEHICLE_PENDING`: one line."""
    vehicle = getattr(args, "vehicle", None)
    if args.command in VEHICLE_PENDING and vehicle not in (None, "study"):
        raise UsageError(f"--vehicle {vehicle}: {args.command} runs only the study's half "
                         f"truck so far; other vehicles run in spectral --vehicle, halftruck "
                         f"vehicle and their own FMUs (docs/vehicles.md)")


def main(argv: list[str] | None = None) -> int:
    interrupted = "nothing is kept"
    for stream in (sys.stdout, sys.stderr):
        # A path or message the terminal's encoding cannot show (PYTHONIOENCODING=ascii and a
        # non-ASCII --out) is printed escaped, not turned into a UnicodeEncodeError.
        if hasattr(stream, "reconfigure"):
            stream.reconfigure(errors="backslashreplace")
    try:
        args = build_parser().parse_args(argv)
        refuse_pending_vehicle(args)
        interrupted = getattr(args, "interrupted", interrupted)
        interrupt.set_note(interrupted)
        return args.run(args)
    except HalftruckError as exc:
        # One readable line, however long the input it quotes (a 5000-character path).
        print(f"halftruck: error: {shortened(' '.join(str(exc).split()), 600)}",
              file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"halftruck: interrupted; {interrupted}", file=sys.stderr)
        return 130
    except SimulationFailure as exc:  # an FMU failure: one line, no traceback
        print(f"halftruck: error: {exc}", file=sys.stderr)
        return 1
    except OSError as exc:  # the system's (a disk, a device): one line naming what and why
        where = f"{shortened(str(exc.filename))}: " if exc.filename else ""
        print(f"halftruck: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 1
