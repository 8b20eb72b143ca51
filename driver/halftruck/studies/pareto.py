"""A Pareto front of a :class:`~halftruck.optim.pareto_problem.ParetoProblem`: NSGA-II / NSGA-III.

pymoo's NSGA-II (2 objectives) or NSGA-III (3 objectives, Das-Dennis reference directions)
runs through its ask-and-tell interface; every population is simulated through the one
:class:`~halftruck.optim.evaluation.Evaluator` (and so through any executor). Constraints are handled
by pymoo's constraint domination, Deb's rules: a feasible design beats an infeasible one,
infeasible ones compare by total violation (the same sum of positive normalised ``g`` as the
single-objective study), in both the binary tournament and the survival.

* **Front**: the non-dominated set of *every* feasible design the run evaluated (an external
  archive), not only the last population: a design that crowding pushed out but nothing
  dominates stays on the front.
* **Hypervolume** of that front after each generation, normalised once (see
  :mod:`halftruck.optim.front`); the run stops when it grew by no more than ``tolerance`` (relative)
  over ``stall_generations`` generations.
* **Checkpoint and exact resume**: as for ``optimize`` (:mod:`halftruck.storage.run_folder`). pymoo's
  run is a deterministic function of its seed and the values it is told, so the same call
  replays the logged evaluations and continues exactly where it stopped.
* **Single-objective optimum**: the same problem's road-damage optimum (pygad GA + COBYLA, as
  ``optimize``, in ``DIR/single_objective``) is put next to the front.
"""

from __future__ import annotations

import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from halftruck.core import interrupt
from halftruck.execution.executors import map_tasks
from halftruck.optim.evaluation import Evaluator
from halftruck.optim.front import frozen_scale, hypervolume, knee_index, non_dominated
from halftruck.optim.nsga import ParetoSettings, algorithm, hv_stalled
from halftruck.optim.pareto_problem import ParetoProblem
from halftruck.optim.progress import Progress
from halftruck.records.front import FRONT, FrontPoint, ParetoResult
from halftruck.standards.road_friendly import linear_verdict
from halftruck.storage.run_folder import Checkpointer, RunFolder, ended, identity, resumable


def front_folder(out_dir: Path, problem: ParetoProblem, settings: ParetoSettings,
                 model: str) -> RunFolder:
    resolved = settings.resolved(problem.n_obj)
    return RunFolder(out_dir, identity(problem.describe(), asdict(resolved), model),
                     result_name=FRONT, result_type=ParetoResult,
                     bounds=problem.base.bound_pairs(), command="pareto")


def pareto_front(problem: ParetoProblem, executor, settings: ParetoSettings | None = None, *,
                 out_dir: Path | None = None, log=None, progress: bool | None = None,
                 stop_after: int | None = None, single_settings=None) -> ParetoResult:
    """The Pareto front of ``problem``; checkpointed into ``out_dir`` when given.

    Parameters
    ----------
    problem : ParetoProblem
    executor : Executor
    settings : ParetoSettings
    out_dir : Path, optional
        Folder for the checkpoint and ``front.json`` (locked while the run writes); this run's
        checkpoint there is resumed and its finished record returned. The single-objective
        optimum runs in ``out_dir / "single_objective"``.
    log : callable, optional
    progress : bool, optional
        The terminal progress line with the hypervolume (default: when stderr is a TTY).
    stop_after : int, optional
        Raise KeyboardInterrupt after this many generations of this call (tests of resume).
    single_settings : GASettings, optional
        Of the single-objective optimum (default: the study's, with this run's seed); pass
        ``False`` to leave it out.
    """
    log = log or (lambda msg: None)
    settings = settings or ParetoSettings()
    settings.check()
    resolved = settings.resolved(problem.n_obj)
    folder = (front_folder(out_dir, problem, settings, executor.model_id)
              if out_dir is not None else None)
    return resumable(folder, _label(problem), log, lambda folder, replay: _run(
        problem, executor, resolved, folder, replay, log, progress, stop_after,
        single_settings))


def _label(problem: ParetoProblem) -> str:
    b = problem.base
    return f"front {','.join(problem.objective_names)} {b.suspension}/{b.road}/{b.point_label()}"


def _run(problem, executor, settings, folder, replay, log, progress, stop_after,
         single_settings) -> ParetoResult:
    from pymoo.core.evaluator import Evaluator as PymooEvaluator
    from pymoo.core.problem import Problem
    from pymoo.problems.static import StaticProblem

    t_start = time.monotonic()
    label = _label(problem)
    base = problem.base
    why = base.static_infeasibility()
    if why is not None:
        from halftruck.optim.problem import ProblemError

        raise ProblemError(f"infeasible: {why}")
    evaluator = Evaluator(base, executor, log, replay=replay)
    if replay:
        log(f"{label}: resuming: replaying {len(replay)} logged evaluations")
    space = Problem(n_var=problem.n_var, n_obj=problem.n_obj,
                    n_ieq_constr=len(problem.constraint_names), xl=0.0, xu=1.0)
    search = algorithm(settings, problem.n_obj)
    search.setup(space, termination=("n_gen", settings.generations), seed=settings.seed,
                    verbose=False)
    bar = Progress(label, settings.generations, progress)
    history: list[dict] = []
    front_keys: list[bytes] = []  # the archive's non-dominated designs
    front_f = np.empty((0, problem.n_obj))  # their scaled objectives, row by row
    scale: dict = {}

    save = Checkpointer(folder, evaluator).save

    def merge(designs, f, usable):
        """Fold the batch's usable designs into the archive's non-dominated set."""
        nonlocal front_keys, front_f
        known = set(front_keys)
        new = {}
        for d, fi, ok in zip(designs, f, usable):
            k = evaluator.key(d.x)
            if ok and k not in known and k not in new:
                new[k] = fi
        if not new:
            return
        keys = front_keys + list(new)
        cand = np.vstack([front_f, np.array(list(new.values()))])
        if not scale:
            scale["ideal"], scale["nadir"] = frozen_scale(cand)
        keep = non_dominated(cand)
        front_keys, front_f = [keys[i] for i in keep], cand[keep]

    generation = 0
    try:
        while search.has_next():
            pop = search.ask()
            units = np.clip(pop.get("X"), 0.0, 1.0)
            designs = evaluator.evaluate([base.from_unit(u) for u in units])
            f = np.array([problem.scaled(d) for d in designs])
            usable = [problem.usable(d, fi) for d, fi in zip(designs, f)]
            g = np.array([problem.constraint_vector(d, fi) for d, fi in zip(designs, f)])
            PymooEvaluator().eval(StaticProblem(space, F=f, G=g), pop)
            search.tell(infills=pop)
            generation += 1
            merge(designs, f, usable)
            hv = hypervolume(front_f, scale["ideal"], scale["nadir"]) if scale else None
            history.append({"generation": generation, "hypervolume": hv,
                            "front_size": len(front_keys), "feasible": int(sum(usable)),
                            "simulations": evaluator.simulations})
            bar.show(generation, f"hypervolume {hv:.4f}, front {len(front_keys)}"
                     if hv is not None else "no feasible design yet")
            save()
            if interrupt.STOP.is_set() or (stop_after is not None
                                           and generation >= stop_after):
                raise interrupt.Interrupted()
            if hv_stalled(history, settings):
                break
        bar.close()
    except BaseException as exc:  # whatever ended the run, what was simulated is kept
        raise ended(exc, bar, save) from None
    stalled = hv_stalled(history, settings)
    order = np.argsort(front_f[:, 0], kind="stable")  # scaling is monotone: same order
    front = [evaluator.cache[front_keys[i]] for i in order]
    evaluator.recheck(front)  # a front resting on a replayed checkpoint is simulated again
    scaled = front_f[order]
    points = [FrontPoint(design=d, objectives=problem.values(d), road_friendly={})
              for d in front]
    if points:
        knee = knee_index(scaled)
        extremes = {n: int(np.argmin(scaled[:, j])) for j, n in
                    enumerate(problem.objective_names)}
        message = (f"{len(points)} non-dominated feasible designs after {generation} "
                   f"generations" + (" (hypervolume stalled)" if stalled else ""))
    else:
        knee, extremes = None, {}
        message = f"no feasible design found in {generation} generations"
    log(f"{label}: {message}, {evaluator.simulations} simulations")
    result = ParetoResult(message=message, front=points, knee=knee, extremes=extremes,
                          history=history, scale=scale, generations_run=generation,
                          evaluations=evaluator.simulations, stalled=stalled,
                          problem=problem.describe(), settings=asdict(settings),
                          model=executor.model_id)
    _finish(problem, executor, result, folder, single_settings, settings.seed, log)
    result.wall_time_s = time.monotonic() - t_start
    if folder is not None:
        from halftruck.reports.pareto_report import write_outputs

        write_outputs(folder.path, result)
        folder.write_result(result)
    return result


def _finish(problem, executor, result, folder, single_settings, seed, log) -> None:
    """What follows the front, as two jobs of about equal length on the workers: the
    single-objective optimum (a whole GA in one worker, in ``DIR/single_objective``), and the
    linearised Annex II verdict of every front design with the simulated test of the knee and
    the extremes. The single-objective optimum's own test comes with its result."""
    from halftruck.optim.ga import GASettings

    out = folder.path / "single_objective" if folder is not None else None
    picks = {}
    if result.knee is not None:
        picks["knee"] = result.front[result.knee].design
    for name, i in result.extremes.items():
        picks[f"min {name}"] = result.front[i].design
    items = [("front", (problem.base, [p.design for p in result.front], picks))]
    if single_settings is not False:
        items.append(("single", (problem.base, single_settings or GASettings(seed=seed), out)))

    outcomes = dict(zip((kind for kind, _ in items),
                        map_tasks(executor, _finish_job, items, log=log,
                                  folder=folder.path if folder is not None else None)))
    verdicts, annex = outcomes["front"]
    for point, verdict in zip(result.front, verdicts):
        point.road_friendly = verdict
    single = outcomes.get("single")
    if single is not None:
        result.single_objective = _single_record(problem, result, single, out)
        if single.design is not None and single.design.feasible:
            annex["single-objective"] = single.road_friendly
    result.annex = annex


def _finish_job(executor, item, log):
    """One of :func:`_finish`'s jobs."""
    kind, args = item
    if kind == "single":
        from halftruck.studies.optimize import optimize

        base, settings, out = args
        return optimize(base, executor, settings, out_dir=out, log=log, progress=False,
                        within=out.parent if out is not None else None)
    from halftruck.studies.optimize import annex_verdict

    base, designs, picks = args
    verdicts = [linear_verdict(base.to_params(d.x)) for d in designs]
    tested: dict = {}  # a knee that is also an extreme is tested once
    for d in picks.values():
        if tuple(d.x) not in tested:
            tested[tuple(d.x)] = annex_verdict(executor, base, d)
    return verdicts, {label: tested[tuple(d.x)] for label, d in picks.items()}


def _single_record(problem, result, single, out) -> dict:
    """The single-objective optimum as the front's record holds it."""
    if single.design is None or not single.design.feasible:
        return {"message": single.message, "design": None, "objectives": None,
                "front_gap_pct": None, "run_dir": str(out) if out else None}
    values = problem.values(single.design)
    gap = None
    if result.front and "road_damage" in problem.objective_names:
        lowest = min(p.objectives["road_damage"] for p in result.front)
        gap = 100.0 * (lowest - single.design.road_damage) / single.design.road_damage
    return {"message": single.message, "design": single.design.to_dict(), "objectives": values,
            "front_gap_pct": gap, "run_dir": "single_objective" if out else None}

