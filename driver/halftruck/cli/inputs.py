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
    """``params`` in ``mode`` (``--mode``; see :func:`halftruck.core.modes.with_mode`)."""
    from halftruck.core.modes import with_mode

    return with_mode(params, mode, explicit)


def with_speed(params: dict, kmh: float | None) -> dict:
    """``params`` with ``V`` from ``--speed`` [km/h] when given."""
    from halftruck.model.road_spec import check_speed

    if kmh is not None:
        params = {**params, "V": check_speed(kmh)}
    return params


def explicit_params(args) -> dict:
    """The parameters the user named: ``--params`` then ``--set``."""
    from halftruck.model.param_files import parse_pairs, read_params

    explicit = read_params(args.params) if args.params else {}
    explicit.update(parse_pairs(getattr(args, "pairs", None)))
    return explicit


#: Parameters a design study sets itself, and the flag that sets each: a --params entry for
#: them would be silently overwritten.
_STUDY_SETS = {"road": "--road", "road_file": "--road profile:PATH", "iso_class": "--road iso:X",
               **{n: "--bounds (a design variable)" for n in
                  ("k1", "k2", "k3", "k4", "c_sf", "c_sr")}}


def study_params(args) -> dict:
    """:func:`explicit_params` of an optimisation (``optimize``, ``sweep``, ``pareto``),
    refusing the parameters the study itself sets (a design variable, the road)."""
    explicit = explicit_params(args)
    for name, flag in _STUDY_SETS.items():
        if name in explicit:
            raise UsageError(f"--params/--set {name}: an optimisation sets {name} itself; use "
                             f"{flag} instead")
    return explicit


def realizations(k: int) -> int:
    """``--realizations`` checked."""
    from halftruck.model.realizations import check_count

    return check_count(k)


def design_params(args) -> dict:
    """FMU parameters of the design of ``--setup``, ``--result``, ``--mode``, ``--params`` and
    ``--set``, in that order (``--mode`` must not contradict a ``gravity`` of the last two)."""
    from halftruck_phys.parameters import TABLE3_LINEAR, TABLE4_NONLINEAR

    params = dict({"table3": TABLE3_LINEAR, "table4": TABLE4_NONLINEAR}.get(args.setup, {}))
    if args.result is not None:
        from halftruck.records.results import OptimizationResult
        from halftruck.storage.files import InputReadError, read_json_file

        try:
            result = OptimizationResult.from_dict(read_json_file(args.result, "--result"))
        except InputReadError as exc:
            raise UsageError(str(exc)) from None
        except (ValueError, TypeError, KeyError, AttributeError, RecursionError) as exc:
            raise UsageError(f"--result {args.result}: not a halftruck result.json "
                             f"({type(exc).__name__})") from None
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

    explicit = study_params(args)
    params = in_mode(args.mode, with_speed(explicit, args.speed), explicit)
    bounds = read_bounds(args.bounds) if args.bounds else {}
    return SuspensionProblem(args.suspension, args.road, args.s,
                             bounds=bounds.get(args.suspension), base_params=params,
                             road_friendly=args.road_friendly,
                             realizations=realizations(args.realizations),
                             lead_in=args.lead_in, length=args.length)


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
