"""The study's s-sweep: optimise every (suspension, road, s) point and write the sweep's outputs.

Outputs in the sweep folder:

* ``points/<mode>_<suspension>_<road>_s<s>/`` -- each point's run folder (``result.json``
  with the GA's history; a finished point is never recomputed, an interrupted one resumes);
* ``sweep.json``, ``tables.md``, ``table_*.csv``, ``road_damage_vs_s_*.png``,
  ``convergence_<mode>.png`` (every point's GA convergence, drawn once at the end), ``report.md``
  -- written by :mod:`halftruck.reports.sweep_report`.
"""

from __future__ import annotations

import math
from pathlib import Path

from halftruck_phys.parameters import defaults

from halftruck.core.errors import UsageError
from halftruck.execution.executors import map_tasks
from halftruck.model.realizations import (is_random, map_runs_by_stop,
                                          run_realizations)
from halftruck.model.road_spec import parse_road, road_slug
from halftruck.model.study import initial_setup
from halftruck.optim.ga import GASettings
from halftruck.optim.problem import MAX_S, SuspensionProblem
from halftruck.optim.refinement import check_budget
from halftruck.records.results import OptimizationResult
from halftruck.storage.files import read_json_file
from halftruck.storage.output_folder import OutputFolder
from halftruck.studies.optimize import optimize, run_folder

#: Most points one sweep may hold (the study's grid has 40).
MAX_POINTS = 2000


def parse_s_grid(text: str) -> list[float]:
    """``"0.05:0.23:0.02"`` (inclusive start:stop:step) or ``"0.05,0.1"`` -> list of s [m].

    Raises
    ------
    ValueError
        For malformed text, a value outside (0, MAX_S] m, more than :data:`MAX_POINTS` values,
        or two values that share a point folder (s is kept to 0.1 mm there).
    """
    text = text.strip()
    try:
        if ":" in text:
            start, stop, step = (float(v) for v in text.split(":"))
            if not (step > 0 and math.isfinite(step) and math.isfinite(start)
                    and math.isfinite(stop)):
                raise ValueError
            n = int(math.floor((stop - start) / step + 1e-9)) + 1
            if n > MAX_POINTS:
                raise OverflowError(n)
            values = [round(start + i * step, 10) for i in range(max(n, 0))]
        else:
            values = [float(v) for v in text.split(",") if v.strip()]
    except OverflowError as exc:
        raise UsageError(f"--s {text!r} gives {exc.args[0]} values; at most {MAX_POINTS} "
                         f"per sweep") from None
    except ValueError:
        raise UsageError(f"--s {text!r}: expected START:STOP:STEP (finite, step > 0) or a "
                         f"comma list of values in m") from None
    if not values:
        raise UsageError(f"--s {text!r} gives no value")
    if len(values) > MAX_POINTS:
        raise UsageError(f"--s gives {len(values)} values; at most {MAX_POINTS} per sweep")
    seen = {}
    for v in values:
        if not (math.isfinite(v) and 0 < v <= MAX_S):
            raise UsageError(f"--s value {v!r} must be a static deflection in (0, {MAX_S:g}] m")
        tag = _s_tag(v)
        if tag in seen:
            raise UsageError(f"--s values {seen[tag]!r} and {v!r} are the same point to 0.1 mm "
                             f"(folder s{tag}); give distinct values")
        seen[tag] = v
    return values


def _s_tag(s: float) -> str:
    return f"{s:.4f}"


def point_dir(root: Path, problem: SuspensionProblem) -> Path:
    """Run folder of one point: its mode, suspension, road (the specification's file-safe
    slug) and s."""
    return (Path(root) / "points" / f"{problem.mode}_{problem.suspension}_"
            f"{road_slug(problem.road)}_s{_s_tag(problem.s)}")


def sweep_problems(suspensions, roads, s_values, bounds=None, base_params=None,
                   road_friendly: bool = False, realizations: int | None = None, *,
                   lead_in: float | None = None, length: float | None = None,
                   twin: bool = True):
    """The sweep's problems, in its order (suspension, then road, then s); ``lead_in``,
    ``length`` and ``twin`` as :class:`SuspensionProblem` takes them."""
    return [SuspensionProblem(su, ro, s, bounds=(bounds or {}).get(su), base_params=base_params,
                              road_friendly=road_friendly, realizations=realizations,
                              lead_in=lead_in, length=length, twin=twin)
            for su in suspensions for ro in roads for s in s_values]


def check_sweep_folder(out: Path, problems, settings: GASettings, model: str) -> None:
    """Refuse, before anything is written, a sweep folder that cannot be written or holds
    other runs' points (or another command's results)."""
    OutputFolder(out, "sweep").check()
    for p in problems:
        if settings.refine:
            check_budget(settings.refine_evaluations, p.n_var)
        run_folder(point_dir(out, p), p, settings, model, within=out).check()


def run_sweep(out: Path, executor, problems, settings: GASettings, *, log=print,
              progress=None) -> list[OptimizationResult]:
    """Optimise every problem (keeping finished points) and write the sweep's outputs.

    The points are independent jobs (:func:`~halftruck.execution.executors.map_tasks`): on a pool each
    worker runs whole optimisations, simulating in its own process, so no generation waits for
    this process; a point's result does not depend on where it ran. A point on a random road
    is not one job: its optimisation runs here, one after another, and each generation's
    designs and realisations are spread over all the workers (a single ISO point would
    otherwise run on one core while the others idle).
    """
    from halftruck.reports.sweep_report import write_outputs

    out = Path(out)
    check_sweep_folder(out, problems, settings, executor.model_id)
    in_process = executor.in_process
    items = [(problem, settings, point_dir(out, problem),
              progress if in_process else False, f"[{i}/{len(problems)}]")
             for i, problem in enumerate(problems, 1)]
    finished = [0]

    def done(index, result):
        finished[0] += 1
        if not in_process:
            log(f"{finished[0]}/{len(problems)} points done")

    spread = ([] if in_process else
              [i for i, problem in enumerate(problems) if is_random(problem.base_params)])
    whole = [i for i in range(len(items)) if i not in spread]
    with OutputFolder(out, "sweep"):
        results = [None] * len(items)
        # Longest runs first (the results come back in the sweep's order).
        found = map_tasks(executor, optimize_point, [items[i] for i in whole],
                          on_done=lambda index, result: done(whole[index], result), log=log,
                          folder=out, cost=lambda item: item[0].duration) if whole else []
        for i, result in zip(whole, found):
            results[i] = result
        for i in spread:
            problem, point_settings, folder, _, tag = items[i]
            results[i] = optimize_point(executor, (problem, point_settings, folder, progress,
                                                   tag), log)
            done(i, results[i])
        initial = initial_setups(executor, problems)
        standards = standards_check(executor, results, problems, log)
        # Finished points never change, so an earlier verification still applies to them.
        verify_path = out / "verify.json"
        verify = read_json_file(verify_path) if verify_path.is_file() else None
        write_outputs(out, results, initial, verify=verify, standards=standards)
    return results


def optimize_point(executor, item, log) -> OptimizationResult:
    """One sweep point's optimisation in its folder (a job of :func:`run_sweep`)."""
    problem, settings, folder, progress, tag = item
    log(f"{tag} {problem.mode}/{problem.suspension}/{problem.road}/s={problem.s:g}")
    return optimize(problem, executor, settings, out_dir=folder, log=log, progress=progress,
                    within=folder.parent.parent, figure=False)


#: The road every sweep's optima are also judged on.
JUDGING_ROAD = "iso:C"
#: Realisations of that road each judged design runs on. The record is planned for them
#: (:mod:`halftruck.model.record_plan`: the same pooled precision as 128 shorter records),
#: so fewer realisations mean fewer lead-ins, which dominate a lightly damped design's cost:
#: a quarter of the lead-ins at 128's precision.
JUDGING_REALIZATIONS = 32


def standards_check(executor, results: list[OptimizationResult], problems,
                    log=print) -> dict | None:
    """Each (mode, suspension, road)'s best design and the study's initial set-up of that
    suspension in that mode on an ISO 8608 class C road (the optimisation's vehicle, speed and
    mode, every design over one lead-in and record planned over all of them,
    :mod:`halftruck.model.record_plan`,
    each index pooled with its 95 % interval over
    :data:`JUDGING_REALIZATIONS` realisations, the exact stationary
    figures beside those of a linear design), with the Annex II verdict of each; None from an
    executor that runs no time series (an analytic stand-in has no FMU)."""
    if not executor.runs_traces:
        return None
    from halftruck.model.spectral import exact_figures
    from halftruck.standards.road_friendly import road_friendly_tests
    from halftruck.reports.sweep_report import best_points

    iso = parse_road(JUDGING_ROAD)
    log(f"judging the optima on {iso.text} and by Directive 96/53/EC Annex II")
    rows, jobs = [], []
    first = {}
    for p in problems:
        first.setdefault((p.mode, p.suspension), p)
    for (mode, susp, road), r in sorted(best_points(results).items()):
        prob = SuspensionProblem.from_description(r.problem)
        rows.append({"mode": mode, "suspension": susp, "road": road,
                     "design": f"optimum at s = {r.s:g} m", "road_friendly": r.road_friendly})
        jobs.append({**prob.to_params(r.design.x), **iso.params})
    initial_params = {key: {**p.base_params, **initial_setup(key[1])}
                      for key, p in sorted(first.items())}
    # The Annex II test runs at full load under gravity whatever the mode: one per suspension.
    per_suspension = {susp: params for (_, susp), params in initial_params.items()}
    suspensions = sorted(per_suspension)
    # A test that cannot be run stops the sweep (RoadFriendlyError): not "no verdict".
    tested = road_friendly_tests(executor, [per_suspension[s] for s in suspensions])
    verdicts = {susp: v.verdict() for susp, v in zip(suspensions, tested)}
    for (mode, susp), params in initial_params.items():
        rows.append({"mode": mode, "suspension": susp, "road": "-",
                     "road_friendly": verdicts[susp],
                     "design": f"initial set-up (Table {3 if susp == 'linear' else 4})"})
        jobs.append({**params, **iso.params})
    speed = jobs[0]["V"] if jobs else 50 / 3.6
    jobs = [{k: v for k, v in params.items() if k != "lead_in"} for params in jobs]
    plan = judging_plan(jobs)
    for row, params in zip(rows, jobs):
        row.update({"record": plan.to_dict(), "exact": exact_figures(params)})
    # One record for every design: the same stretch of the same roads (common random
    # numbers), and one batch, realisation-major, in which each road's step plan serves all.
    outcomes = run_realizations(executor, [{**params, **plan.run_params()}
                                           for params in jobs], plan.duration,
                                JUDGING_REALIZATIONS)
    for row, (summary, error) in zip(rows, outcomes):
        row.update({"indices": summary, "error": error})
    return {"iso": {"road": iso.text, "speed_kmh": speed * 3.6,
                    "realizations": JUDGING_REALIZATIONS, "record": plan.to_dict(),
                    "rows": rows}}


def judging_plan(jobs: list[dict]):
    """The lead-in and record every judged design drives, planned over all of them for
    :data:`JUDGING_REALIZATIONS` realisations (:func:`~halftruck.model.record_plan.plan_over`:
    the slowest design's lead-in, the narrowest's record; a design whose linearised motion
    does not decay, a paper-mode cubic spring without linear stiffness, is left out of the
    plan and the plan's notes say so)."""
    from halftruck.model.record_plan import plan_over

    return plan_over(jobs, JUDGING_REALIZATIONS)


def initial_setups(executor, problems) -> dict:
    """Road damage and ride of the study's initial set-ups (Tables 3, 4) on each road, in each
    mode (keys ``mode/suspension/road``).

    Only the suspension comes from Table 3/4: vehicle, tyres, road and mode stay those of the
    optimisation (of the first problem of each mode, suspension and road), so that the
    comparison isolates the suspension design.
    """
    firsts: dict = {}
    for p in problems:
        firsts.setdefault(f"{p.mode}/{p.suspension}/{p.road}", p)
    outcomes = dict(zip(firsts, map_runs_by_stop(executor, [
        ({**defaults(), **p.base_params, **initial_setup(p.suspension)}, p.duration)
        for p in firsts.values()])))
    out = {}
    for key, p in firsts.items():
        indices, error = outcomes[key]
        out[key] = {"road_damage": indices["road_damage"] if indices else None,
                    "ride_rms": indices["ride_rms"] if indices else None,
                    "static_deflection": dict(zip(("front", "rear"), p.static_deflections(
                        p.to_x(initial_setup(p.suspension))))),
                    "error": error}
    return out
