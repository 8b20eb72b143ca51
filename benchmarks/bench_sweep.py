"""Speed of the optimisation: per-evaluation cost through the driver, and the full study.

Prints, measured in this one run:

* the median time of one fitness evaluation through the driver (Evaluator -> serial executor
  -> FmuRunner -> FMU, 10-s sine) against the direct compiled kernel (HalfTruckModel in this
  process) on the same designs, and their ratio (target <= 2);
* a Pareto front (linear, sine road, s = 0.15 m, road damage vs weighted r.m.s., NSGA-II with
  population 64 over 100 generations: 6,400 simulations) and one ``optimize`` GA (20 x 100,
  no refinement) on the same problem and executor, each as wall time per 1,000 designs, and
  their ratio (target <= 10 s per 1,000 designs, and no more overhead per design than
  ``optimize``): five alternating repeats, medians;
* the wall time of the full default study (linear + nonlinear x 10 values of s x sine + bump,
  GA 20 x 100 with refinement, all cores), its simulations and evaluations per second
  (target <= 3 min on this 2-core machine).

    python benchmarks/bench_sweep.py [--fmu models/HalfTruck.fmu] [--workers N] [--quick]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fmu", type=Path, default=ROOT / "models" / "HalfTruck.fmu")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--designs", type=int, default=300)
    parser.add_argument("--quick", action="store_true", help="skip the full study")
    parser.add_argument("--repeats", type=int, default=5, help="front/optimize repeats (5)")
    args = parser.parse_args()

    from halftruck.execution.executors import SerialExecutor
    from halftruck.execution.factory import make_executor
    from halftruck.optim.evaluation import Evaluator
    from halftruck.optim.ga import GASettings
    from halftruck.optim.problem import SuspensionProblem
    from halftruck.model.study import STUDY_S
    from halftruck.studies.sweep import run_sweep, sweep_problems
    from halftruck_phys import HalfTruckModel

    problem = SuspensionProblem("nonlinear", "sine", 0.15)
    rng = np.random.default_rng(0)
    designs = [problem.from_unit(u) for u in rng.random((args.designs, problem.n_var))]

    with tempfile.TemporaryDirectory() as tmp:
        ex = SerialExecutor(args.fmu, cache_dir=tmp)
        ev = Evaluator(problem, ex)
        ev.evaluate(designs[:3])  # warm-up
        per_eval = []
        for x in designs[3:]:
            t0 = time.perf_counter()
            ev.evaluate([x])
            per_eval.append(time.perf_counter() - t0)
        ex.close()

    def direct(x):
        m = HalfTruckModel()
        m.update(problem.to_params(x))
        m.initialize(0.0, problem.duration)
        m.advance(problem.duration)
        return m.outputs()

    direct(designs[0])
    per_direct = []
    for x in designs[3:]:
        t0 = time.perf_counter()
        direct(x)
        per_direct.append(time.perf_counter() - t0)
    t_eval = statistics.median(per_eval)
    t_direct = statistics.median(per_direct)
    figures = {"per_evaluation_driver_ms": t_eval * 1e3, "per_evaluation_direct_ms":
               t_direct * 1e3, "ratio_driver_over_direct": t_eval / t_direct}
    print(f"one evaluation (nonlinear, 10-s sine, {len(per_eval)} random designs, medians):")
    print(f"  through the driver (Evaluator -> FmuRunner -> FMU): {t_eval * 1e3:7.3f} ms")
    print(f"  direct compiled kernel (HalfTruckModel):            {t_direct * 1e3:7.3f} ms")
    print(f"  ratio: {t_eval / t_direct:.2f} (target <= 2)")

    figures.update(front_vs_optimize(args.fmu, args.workers, args.repeats))

    if not args.quick:
        with tempfile.TemporaryDirectory() as out:
            ex = make_executor(args.fmu, args.workers)
            t0 = time.perf_counter()
            problems = sweep_problems(("linear", "nonlinear"), ("sine", "bump"), STUDY_S)
            rows = run_sweep(Path(out), ex, problems, GASettings(), log=lambda m: None)
            wall = time.perf_counter() - t0
            ex.close()
        ga_sims = sum(r.ga.evaluations for r in rows if r.ga)
        ref_sims = sum(r.refinement.evaluations for r in rows if r.refinement)
        ga_time = sum(r.wall_time_s for r in rows)
        figures.update({"full_study_wall_s": wall, "points": len(rows),
                        "ga_simulations": ga_sims, "refine_simulations": ref_sims,
                        "simulations_per_s": (ga_sims + ref_sims) / wall,
                        "workers": args.workers, "sum_point_time_s": ga_time})
        print(f"full default study ({len(rows)} points, GA 20 x 100 + refinement, "
              f"{args.workers} workers):")
        print(f"  wall time {wall:.1f} s (target <= 180 s); {ga_sims} GA + {ref_sims} "
              f"refinement simulations; {(ga_sims + ref_sims) / wall:.0f} evaluations/s")
    print(json.dumps(figures))
    return 0


def front_vs_optimize(fmu: Path, workers: int, repeats: int) -> dict:
    """Wall time per 1,000 designs of a 64 x 100 front and of a 20 x 100 GA, same executor."""
    from halftruck.execution.factory import make_executor
    from halftruck.optim.ga import GASettings
    from halftruck.studies.optimize import optimize
    from halftruck.optim.nsga import ParetoSettings
    from halftruck.studies.pareto import pareto_front
    from halftruck.optim.pareto_problem import ParetoProblem
    from halftruck.optim.problem import SuspensionProblem

    base = SuspensionProblem("linear", "sine", 0.15)
    problem = ParetoProblem(base, "road_damage,ride_rms_w")
    ex = make_executor(fmu, workers)
    front_ms, ga_ms = [], []
    try:
        for _ in range(repeats):  # alternate, so drifts of the machine hit both alike
            t0 = time.perf_counter()
            front = pareto_front(problem, ex, ParetoSettings(population=64, generations=100,
                                                             stall_generations=1000),
                                 single_settings=False)
            front_ms.append((time.perf_counter() - t0) / front.evaluations * 1e6)
            t0 = time.perf_counter()
            ga = optimize(base, ex, GASettings(refine=False, stall_generations=1000))
            ga_ms.append((time.perf_counter() - t0) / ga.evaluations * 1e6)
    finally:
        ex.close()
    f, g = statistics.median(front_ms), statistics.median(ga_ms)
    print(f"per 1,000 designs ({workers} workers, linear sine, {repeats} alternating repeats, "
          f"medians):")
    print(f"  Pareto front 64 x 100 ({front.evaluations} designs, {len(front.front)} on the "
          f"front): {f / 1e3:6.2f} s (target <= 10 s)")
    print(f"  optimize GA 20 x 100 ({ga.evaluations} designs):                  "
          f"{g / 1e3:6.2f} s")
    print(f"  ratio front / optimize: {f / g:.2f}")
    return {"front_s_per_1000": f / 1e3, "optimize_s_per_1000": g / 1e3,
            "front_over_optimize": f / g, "front_designs": front.evaluations}


if __name__ == "__main__":
    raise SystemExit(main())
