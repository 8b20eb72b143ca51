"""One optimisation of a :class:`~halftruck.optim.problem.SuspensionProblem`: GA, then refinement.

This module only orchestrates; each concept has its own home:
:mod:`~halftruck.optim.evaluation` (simulating designs), :mod:`~halftruck.optim.ga` (pygad and the fitness
convention), :mod:`~halftruck.optim.refinement` (COBYLA), :mod:`~halftruck.storage.run_folder` (checkpoint,
result, lock), :mod:`~halftruck.records.results` (the records returned).

Checkpoints: at most every 2 s (``run_folder.CHECKPOINT_SECONDS``), and on any interruption or
failure, the evaluation log is written to ``DIR/checkpoint.json``; the same call again replays
it and continues, ending with exactly the uninterrupted result. A finished folder is returned as it is.
"""

from __future__ import annotations

import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from halftruck.core import interrupt
from halftruck.model.realizations import DEFAULT_REALIZATIONS, is_random, run_realizations
from halftruck.optim.evaluation import Evaluator
from halftruck.optim.ga import GAAborted, GASettings, make_ga, stalled
from halftruck.optim.problem import SuspensionProblem
from halftruck.optim.progress import Progress
from halftruck.optim.refinement import check_budget, refine
from halftruck.records.results import GARun, OptimizationResult
from halftruck.standards.road_friendly import road_friendly_test
from halftruck.storage.run_folder import Checkpointer, RunFolder, ended, identity, resumable


def run_folder(out_dir: Path, problem: SuspensionProblem, settings: GASettings,
               model: str, within: Path | None = None) -> RunFolder:
    """The :class:`RunFolder` of this run (settings are resolved here); ``within``: the run
    folder it is made inside (a sweep's, a front's), below which no link is followed."""
    resolved = settings.resolved(problem.suspension, problem.n_var)
    return RunFolder(out_dir, identity(problem.describe(), asdict(resolved), model),
                     bounds=problem.bound_pairs(), root=within)


def optimize(problem: SuspensionProblem, executor, settings: GASettings | None = None, *,
             out_dir: Path | None = None, log=None, progress: bool | None = None,
             stop_after: int | None = None, within: Path | None = None,
             figure: bool = True) -> OptimizationResult:
    """Run the GA (and the refinement) on ``problem``; checkpoint into ``out_dir`` if given.

    Parameters
    ----------
    problem : SuspensionProblem
    executor : Executor
        Runs the simulations; its ``model_id`` (the FMU's SHA-256) is part of the run identity.
    settings : GASettings
    out_dir : Path, optional
        Folder for ``checkpoint.json``, ``result.json`` and ``convergence.png``, locked while
        the run writes. This run's checkpoint there is resumed and its finished result
        returned; another run's files are an error (:class:`~halftruck.storage.run_folder.RunFolderError`).
    log : callable, optional
        Receives progress lines (start, end, failures).
    progress : bool, optional
        Show the terminal progress line (default: when stderr is a TTY).
    stop_after : int, optional
        Raise KeyboardInterrupt after this many generations of this call (for tests of resume).
    within : Path, optional
        The run folder ``out_dir`` lies in (a sweep's, a front's): no symbolic link between
        the two is followed.
    figure : bool
        Draw ``convergence.png`` in ``out_dir`` (a sweep draws all its points' convergence
        once, at its end, instead).
    """
    log = log or (lambda msg: None)
    settings = settings or GASettings()
    settings.check()
    resolved = settings.resolved(problem.suspension, problem.n_var)
    if resolved.refine:
        check_budget(resolved.refine_evaluations, problem.n_var)
    folder = (run_folder(out_dir, problem, settings, executor.model_id, within)
              if out_dir is not None else None)
    return resumable(folder, _label(problem), log, lambda folder, replay: _run(
        problem, executor, resolved, folder, replay, log, progress, stop_after, figure))


def annex_verdict(executor, problem: SuspensionProblem, design) -> dict:
    """Directive 96/53/EC Annex II verdict of ``design`` (six simulations); None from an
    executor that runs no time series (an analytic stand-in).

    A test that cannot be run is an error
    (:class:`~halftruck.standards.road_friendly.RoadFriendlyError`, raised), not a missing
    verdict: a result without the verdict it promises is not finished.
    """
    if not executor.runs_traces:
        return None
    if design.error:
        return {"passed": None, "error": f"the design's run failed: {design.error}"}
    return road_friendly_test(executor, problem.to_params(design.x)).verdict()


def fresh_statistics(executor, problem: SuspensionProblem, design) -> dict | None:
    """On a random road: ``design`` on :data:`~halftruck.model.realizations.DEFAULT_REALIZATIONS`
    realisations it was not optimised on (an optimum chosen on a few roads flatters itself on
    them), each index as mean and 95 % interval; None on a deterministic road."""
    if design.error or not is_random(problem.base_params):
        return None
    [(summary, error)] = run_realizations(executor, [problem.to_params(design.x)],
                                          problem.duration, DEFAULT_REALIZATIONS,
                                          skip=problem.realizations)
    return summary if summary is not None else {"error": error}


def exact_of(problem: SuspensionProblem, design) -> dict | None:
    """The exact stationary figures of ``design`` when it is linear on an ISO road."""
    from halftruck.model.spectral import exact_figures

    if design is None or design.error:
        return None
    return exact_figures(problem.to_params(design.x))


def _label(problem: SuspensionProblem) -> str:
    return f"{problem.suspension}/{problem.road}/{problem.point_label()}"


def _base(problem, settings, executor) -> dict:
    return dict(suspension=problem.suspension, road=problem.road, s=problem.s,
                problem=problem.describe(), settings=asdict(settings), model=executor.model_id)


def _run(problem, executor, settings, folder, replay, log, progress,
         stop_after, figure) -> OptimizationResult:
    t_start = time.monotonic()
    label = _label(problem)
    why = problem.static_infeasibility()
    if why is not None:
        d_f, d_r = problem.min_static_deflection()
        msg = f"infeasible: {why}"
        log(f"{label}: {msg}")
        result = OptimizationResult(message=msg, design=None,
                                    min_static_deflection={"front": d_f, "rear": d_r},
                                    **_base(problem, settings, executor))
        if folder is not None:
            folder.write_result(result)
        return result

    evaluator = Evaluator(problem, executor, log, replay=replay)
    if replay:
        log(f"{label}: resuming: replaying {len(replay)} logged evaluations")
    history: list[dict] = []
    bar = Progress(label, settings.generations, progress)
    generations_this_call = [0]

    save = Checkpointer(folder, evaluator).save

    def designs(units):
        return evaluator.evaluate([problem.from_unit(np.clip(u, 0.0, 1.0)) for u in units])

    def on_generation(ga):
        best = min(designs(ga.population), key=lambda d: d.rank_key())
        history.append({"generation": ga.generations_completed,
                        "best_road_damage": best.road_damage if best.feasible else None,
                        "best_violation": best.violation,
                        "simulations": evaluator.simulations})
        bar.update(ga.generations_completed, best)
        save()
        generations_this_call[0] += 1
        if interrupt.STOP.is_set() or (stop_after is not None
                                       and generations_this_call[0] >= stop_after):
            raise interrupt.Interrupted()
        return "stop" if stalled(history, settings) else None

    try:
        ga = make_ga(problem.n_var, settings, designs, on_generation)
        ga.run()
        bar.close()
        ga_best = evaluator.best()  # the cache holds every design the GA evaluated
        ga_run = GARun(design=ga_best, generations_run=ga.generations_completed,
                       evaluations=evaluator.simulations, stalled=stalled(history, settings),
                       history=history)
        if ga_best.feasible:
            message = (f"feasible optimum after {ga_run.generations_run} generations"
                       + (" (stalled)" if ga_run.stalled else ""))
        else:
            message = (f"no feasible design found in {ga_run.generations_run} generations; the "
                       f"least violating design is reported (violation {ga_best.violation:.3g})")
        log(f"{label}: {message}; road damage {ga_best.road_damage:.5g} N^4, "
            f"{evaluator.simulations} simulations")
        refinement = None
        if settings.refine and ga_best.feasible:
            refinement = refine(evaluator, ga_best, settings.refine_evaluations)
            log(f"{label}: refined road damage {refinement.design.road_damage:.5g} N^4 "
                f"({refinement.improvement_pct:+.2f} %, {refinement.evaluations} simulations, "
                f"{refinement.wall_time_s:.2f} s of which {refinement.sim_seconds:.2f} s "
                f"simulating{'' if refinement.accepted else ', not accepted'})")
        accepted = refinement is not None and refinement.accepted
        final = refinement.design if accepted else ga_best
        # The answer and the refinement's start, when they came from a replayed checkpoint,
        # are simulated again: an altered log line fails here instead of becoming the result.
        evaluator.recheck([final, ga_best])
        result = OptimizationResult(message=message, design=final,
                                    chosen="refinement" if accepted else "ga", ga=ga_run,
                                    refinement=refinement, **_base(problem, settings, executor),
                                    road_friendly=annex_verdict(executor, problem, final),
                                    fresh_realizations=fresh_statistics(executor, problem,
                                                                        final),
                                    exact=exact_of(problem, final))
    except GAAborted as aborted:
        raise ended(aborted, bar, save, aborted.error) from None
    except BaseException as exc:  # whatever ended the run, what was simulated is kept
        raise ended(exc, bar, save) from None
    result.wall_time_s = time.monotonic() - t_start
    if folder is not None:
        drawn = None
        if figure:
            from halftruck.reports.plots import convergence_figure

            drawn = convergence_figure(history, title=f"{problem.suspension} suspension, "
                                       f"{problem.road} road, "
                                       f"{problem.point_label().replace('=', ' = ')}")
        folder.write_result(result, drawn)
    return result
