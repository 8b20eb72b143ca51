"""The command line's shared flags, each declared once, and the parser that turns a bad flag
into one line.

Nothing here imports matplotlib, scipy, pymoo, SALib, dask or numba: ``halftruck --help`` and
an argument error cost only the parser (``benchmarks/bench_cli.py``). Defaults come from their
one home (settings dataclasses, :mod:`halftruck.core.modes`, :mod:`halftruck.model.realizations`).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import re
from pathlib import Path

from halftruck.core.errors import UsageError
from halftruck.fmu import DEFAULT_FMU

MAX_WORKERS = 256


class Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, not the usage block
        raise UsageError(message)


def parent() -> Parser:
    """A parser that only holds flags for others to inherit (``parents=[...]``)."""
    return Parser(add_help=False)


def positive(flag: str):
    def conv(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{flag} must be a number > 0, got {text!r}") from None
        if not v > 0 or v == float("inf"):
            raise argparse.ArgumentTypeError(f"{flag} must be a finite number > 0, got {text!r}")
        return v
    return conv


def finite(flag: str):
    def conv(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            v = float("nan")
        if v != v or v in (float("inf"), float("-inf")):
            raise argparse.ArgumentTypeError(f"{flag} must be a finite number, got {text!r}")
        return v
    return conv


def add_settings_flags(group, settings_class, choices: dict) -> None:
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
        kind = (int if f.type.startswith("int") else str if f.type == "str"
                else finite(flag))
        shown = ("" if default is None else f" (default {default})" if isinstance(default, str)
                 else f" (default {default:g})")
        group.add_argument(flag, dest=f.name, type=kind, default=default,
                           help=help_text + shown)


def settings_from(args, settings_class):
    """The settings of ``settings_class`` from their generated flags, checked."""
    s = settings_class(**{f.name: getattr(args, f.name)
                          for f in dataclasses.fields(settings_class)})
    try:
        s.check()
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    return s


def check_path_length(text: str) -> None:
    """Refuse a path the system cannot take (:mod:`halftruck.core.paths`; argparse names the
    flag)."""
    from halftruck.core.paths import path_length_problem

    problem = path_length_problem(text)
    if problem is not None:
        raise argparse.ArgumentTypeError(problem)


def folder_path(flag: str):
    """A folder's path; an empty text is refused (``Path("")`` is the current folder), and so
    is one the system cannot take."""
    def conv(text: str) -> Path:
        if not text.strip():
            raise argparse.ArgumentTypeError(f"{flag} is empty; name a folder")
        check_path_length(text)
        return Path(text)
    return conv


def file_path(flag: str):
    """A file's path, checked as :func:`folder_path` checks a folder's."""
    def conv(text: str) -> Path:
        if not text.strip():
            raise argparse.ArgumentTypeError(f"{flag} is empty; name a file")
        check_path_length(text)
        return Path(text)
    return conv


#: Address forms of a Dask scheduler: ``tcp://host:port`` (or tls, ucx, ws, wss, inproc) or
#: ``host:port``.
_SCHEDULER = re.compile(r"^(?:(?:tcp|tls|ucx|ws|wss|inproc)://[^\s/]+|[^\s/:]+:\d+)/?$")


def scheduler_address(text: str) -> str:
    if not _SCHEDULER.match(text.strip()):
        raise argparse.ArgumentTypeError(
            f"--scheduler {text!r} is not a Dask scheduler address; use tcp://HOST:PORT "
            f"(or tls://, ucx://, HOST:PORT)")
    return text.strip()


def add_out(parser, required: bool = True, help: str = "output folder") -> None:
    parser.add_argument("--out", type=folder_path("--out"), required=required, metavar="DIR",
                        help=help)


def add_fmu(group) -> None:
    group.add_argument("--fmu", type=file_path("--fmu"), default=DEFAULT_FMU,
                       help=f"FMU (default {DEFAULT_FMU})")


def add_speed(group, help: str = "forward speed [km/h] (default: the parameter V, 50 km/h)"):
    group.add_argument("--speed", type=finite("--speed"), metavar="KMH", help=help)


#: ``--load``'s words: the payload fraction each stands for.
LOAD_WORDS = {"laden": 1.0, "unladen": 0.0}


def load_fraction(text: str) -> float:
    """``--load``: laden, unladen or the payload fraction in [0, 1]."""
    word = text.strip().lower()
    if word in LOAD_WORDS:
        return LOAD_WORDS[word]
    try:
        value = float(word)
    except ValueError:
        value = float("nan")
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"--load must be laden, unladen or a payload fraction "
                                         f"in [0, 1], got {text!r}")
    return value


def add_params(group, help: str = "TOML file of parameters (top level or a [params] table)",
               pairs: bool = True) -> None:
    """--params TOML (and --set NAME=VALUE): parameters over the FMU's defaults; --load the
    load case (the parameter ``load``)."""
    group.add_argument("--params", type=file_path("--params"), metavar="TOML", help=help)
    if pairs:
        group.add_argument("--set", action="append", metavar="NAME=VALUE", dest="pairs",
                           help="set one parameter (repeatable; wins over --params)")
    group.add_argument("--load", type=load_fraction, metavar="LOAD",
                       help="load case: laden (the vehicle parameters, load = 1), unladen "
                            "(load = 0: the body without its payload, docs/model.md) or the "
                            "payload fraction in between (default: the parameter load, 1)")


def add_mode(group, both: bool = False) -> None:
    """--mode: the model's mode (``both``: the sweep's side-by-side choice)."""
    from halftruck.core.modes import DEFAULT_MODE, MODE_TEXT, MODES

    choices = [*MODES, "both"] if both else list(MODES)
    default = "both" if both else DEFAULT_MODE
    text = "; ".join(f"{m}: {t}" for m, t in MODE_TEXT.items())
    given = "--params" if both else "--params/--set/--result"
    group.add_argument("--mode", choices=choices, default=None,
                       help=f"{text}{'; both: each, side by side' if both else ''} (default "
                            f"{default}, or the mode of a gravity in {given})")


class _Given(argparse.Action):
    """Store the value and note that the flag was given (``<dest>_given``): a default and an
    explicit request of the same value are not the same request."""

    def __call__(self, parser, namespace, values, option_string=None):
        setattr(namespace, self.dest, values)
        setattr(namespace, f"{self.dest}_given", True)


def given(args, dest: str) -> bool:
    """Whether the flag of ``dest`` (one stored with :class:`_Given`) was on the command line."""
    return bool(getattr(args, f"{dest}_given", False))


def add_realizations(group, default: int | None = None, what: str = "",
                     own_twin: bool = False) -> None:
    """--realizations K: independent realisations of a random road (``own_twin``: left None
    by default, the problem choosing fewer where every design is its own linear twin)."""
    from halftruck.model.realizations import DEFAULT_REALIZATIONS
    from halftruck.model.record_plan import OWN_TWIN_REALIZATIONS

    default = DEFAULT_REALIZATIONS if default is None else default
    text = (f"{default}; {OWN_TWIN_REALIZATIONS} on an ISO road where every design is its own "
            f"linear twin, its figures exact" if own_twin else f"{default}")
    group.add_argument("--realizations", type=int, default=None if own_twin else default,
                       metavar="K", action=_Given,
                       help=f"independent realisations of a random road (iso, random; seeds "
                            f"road_seed .. road_seed + K - 1){what}: every index as mean and "
                            f"95 %% confidence interval (default {text})")


def add_record(group, length: bool = True) -> None:
    """--lead-in M (and --length M, --plain): the road before the analysed record, the record,
    and whether the linear twin serves as control variate and stationary start."""
    group.add_argument("--lead-in", dest="lead_in", type=finite("--lead-in"), metavar="M",
                       help="road driven before the analysed record [m]: every index counts "
                            "only after it (default on a random road: 4 decay times of the "
                            "design's slowest mode, linearised, driven by its linear twin, "
                            "then 3 s or 2.5 decay times of the full model; a given one is "
                            "the full model's own; elsewhere 0)")
    if length:
        group.add_argument("--length", type=positive("--length"), metavar="M",
                           help="analysed record after the lead-in [m] (default on an ISO road: "
                                "long enough that the pooled DLC's standard error is 2.5 %% "
                                "(with the twin: for 4x less variance; 10 s for a design that "
                                "is its own twin); 2000 on the study's random road)")
        group.add_argument("--plain", action="store_true",
                           help="plain Monte-Carlo estimates: no linear twin (no control "
                                "variate, no stationary start: every run drives its whole "
                                "lead-in from rest), for comparison (default: the twin on "
                                "random roads, docs/model.md)")


def add_executor(group) -> None:
    """--fmu, --workers, --executor and --scheduler: what runs and where."""
    from halftruck.execution.factory import EXECUTORS

    add_fmu(group)
    group.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                       help="simulation processes (1: serial; default: CPU count); with "
                            "--executor dask the workers of the embedded LocalCluster")
    group.add_argument("--executor", choices=EXECUTORS, default="local",
                       help="local: this machine's processes (default); dask: a Dask cluster "
                            "(an embedded LocalCluster of --workers processes, or --scheduler)")
    group.add_argument("--scheduler", metavar="ADDRESS", type=scheduler_address,
                       help="join the Dask cluster of this scheduler (e.g. tcp://host:8786); "
                            "implies --executor dask")


def add_max_simulated(group) -> None:
    """--max-simulated S: the study's size limit in seconds of driving."""
    from halftruck.core.workload import MAX_SIMULATED_S, max_simulated

    group.add_argument("--max-simulated", type=max_simulated, default=MAX_SIMULATED_S,
                       metavar="S", help=f"refuse a study that would simulate more than S "
                       f"seconds of driving in all, before it starts (default {MAX_SIMULATED_S:g}, "
                       f"about 3 CPU-hours)")


def check_workers(n: int) -> None:
    if not 1 <= n <= MAX_WORKERS:
        raise UsageError(f"--workers {n} must be in [1, {MAX_WORKERS}]")


def split(text: str, allowed: tuple, flag: str) -> list[str]:
    """A comma list of ``allowed`` values, each once."""
    items = [t.strip() for t in text.split(",") if t.strip()]
    for t in items:
        if t not in allowed:
            raise UsageError(f"{flag} {t!r} unknown; allowed: {', '.join(allowed)}")
    if not items:
        raise UsageError(f"{flag} is empty; allowed: {', '.join(allowed)}")
    if len(set(items)) != len(items):
        raise UsageError(f"{flag} {text!r} names a value twice")
    return items


def design_flags() -> Parser:
    """The design of ``road-friendly``, ``speeds``, ``sensitivity`` and ``spectral``."""
    design = parent()
    dg = design.add_argument_group("the design (parameters over the FMU's defaults)")
    dg.add_argument("--setup", choices=("table3", "table4"),
                    help="start from the study's Table 3 (linear) or Table 4 (nonlinear) "
                    "validation set: vehicle, tyres, suspension, road amplitude, 50 km/h")
    dg.add_argument("--result", type=file_path("--result"), metavar="JSON",
                    help="an optimize result.json: its final design and fixed parameters")
    add_params(dg, help="TOML file of parameters (over --result)")
    add_mode(dg)
    add_executor(dg)
    return design
