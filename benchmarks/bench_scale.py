"""Throughput of the executors on this machine, and what it extrapolates to on N workers.

Measured in this one run (medians of ``--repeats``, configurations interleaved per repeat so
that a slow spell of the machine hits all of them alike):

* **batch throughput** (simulations per second) of one batch of ``--batch`` 10-s sine runs of
  random nonlinear designs through ``map_runs``: serial; process pool with 1 and 2 workers;
  Dask (embedded LocalCluster) with 1 and 2 workers;
* **generation throughput**: the same runs in batches of 20 (one GA generation of the
  study), where each batch pays one round trip to the workers;
* **job throughput**: four short optimisations (population 20, 15 generations, no refinement;
  each ends with the six traced runs of its Annex II test) as jobs (``map_tasks``: each worker
  runs whole optimisations) on the pool and on Dask, in GA simulations per second;
* **Dask per-task overhead**: the round trip of one task that does nothing, alone, and the
  cost per task of 200 such tasks submitted at once;
* **extrapolation** to N workers (see :func:`extrapolate` for the model and its inputs).

    python benchmarks/bench_scale.py [--fmu models/HalfTruck.fmu] [--batch 400] [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
GENERATION = 20


def _noop(x):
    return x


def timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def job(local, item, log):
    """One short optimisation (a job of the job-throughput figure)."""
    from halftruck.optim.ga import GASettings
    from halftruck.studies.optimize import optimize

    problem, seed = item
    return optimize(problem, local, GASettings(generations=15, refine=False, seed=seed,
                                               stall_generations=1000)).ga.evaluations


def dask_overhead(ex, n: int = 200) -> dict:
    """Round trip of one no-op task alone, and per task of ``n`` submitted at once [ms]."""
    client = ex.client
    client.submit(_noop, 0, pure=False).result()
    single = statistics.median(timed(lambda: client.submit(_noop, 1, pure=False).result())
                               for _ in range(30))
    many = statistics.median(timed(lambda: client.gather(
        [client.submit(_noop, i, pure=False) for i in range(n)])) for _ in range(3))
    return {"dask_task_round_trip_ms": single * 1e3, "dask_per_task_in_bulk_ms": many / n * 1e3}


def extrapolate(t_sim: float, rt_pool: float, rt_dask: float, per_task: float,
                job_rate: float, job_wall: float, n_jobs: int = 40,
                workers=(1, 2, 4, 8, 16, 32, 64, 128)) -> list[dict]:
    """Throughput on N workers from measured costs (GA simulations per second).

    * generation batches (the GA in the client, one batch per generation of B = 20): a batch
      costs one round trip ``rt`` (measured with 2 workers, per executor) plus the slowest
      chunk, ``ceil(B / N) t_sim``: throughput = B / (rt + ceil(B / N) t_sim);
    * jobs (the sweep: whole optimisations on the workers): each worker keeps the measured
      serial job rate ``job_rate`` (everything a job does, its Annex II traces included), and
      the client pays ``per_task`` (Dask, measured) per job of ``job_wall`` seconds; at most
      ``n_jobs`` (the default sweep's 40 points) run at once:
      throughput = min(N, n_jobs) job_rate / (1 + per_task / job_wall).

    ``t_sim``: one 10-s sine run, serially.
    """
    rows = []
    for n in workers:
        chunk = math.ceil(GENERATION / n) * t_sim
        rows.append({
            "workers": n,
            "generation_pool": GENERATION / (rt_pool + chunk),
            "generation_dask": GENERATION / (rt_dask + chunk),
            "jobs": min(n, n_jobs) * job_rate / (1 + per_task / job_wall),
            "ideal": n / t_sim,
        })
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fmu", type=Path, default=ROOT / "models" / "HalfTruck.fmu")
    parser.add_argument("--batch", type=int, default=400)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()

    from halftruck.execution.dask_executor import DaskExecutor
    from halftruck.execution.executors import ProcessExecutor, SerialExecutor, map_tasks
    from halftruck.optim.problem import SuspensionProblem

    problem = SuspensionProblem("nonlinear", "sine", 0.15)
    rng = np.random.default_rng(0)
    runs = [problem.to_params(problem.from_unit(u))
            for u in rng.random((args.batch, problem.n_var))]
    jobs = [(SuspensionProblem("nonlinear", "sine", s), 1) for s in (0.1, 0.13, 0.16, 0.19)]

    with tempfile.TemporaryDirectory() as tmp:
        executors = {
            "serial": SerialExecutor(args.fmu, cache_dir=tmp),
            "pool_1": ProcessExecutor(args.fmu, 1, cache_dir=tmp),
            "pool_2": ProcessExecutor(args.fmu, 2, cache_dir=tmp),
            "dask_1": DaskExecutor(args.fmu, workers=1),
            "dask_2": DaskExecutor(args.fmu, workers=2),
        }
        try:
            for ex in executors.values():  # warm-up: every worker has run the FMU once
                ex.map_runs(runs[:8], problem.duration)
            batch = {k: [] for k in executors}
            gen = {k: [] for k in executors}
            job_t = {k: [] for k in ("serial", "pool_2", "dask_2")}
            job_sim = {k: [] for k in job_t}  # seconds of simulation inside the jobs
            sims_per_job = None
            for _ in range(args.repeats):
                for name, ex in executors.items():
                    batch[name].append(timed(lambda: ex.map_runs(runs, problem.duration)))
                    gen[name].append(timed(lambda: [
                        ex.map_runs(runs[i:i + GENERATION], problem.duration)
                        for i in range(0, len(runs), GENERATION)]))
                for name in job_t:
                    out = []
                    ex = executors[name]
                    before = ex.sim_seconds
                    job_t[name].append(timed(lambda: out.extend(map_tasks(ex, job, jobs))))
                    job_sim[name].append(ex.sim_seconds - before)
                    sims_per_job = sum(out)
            overhead = dask_overhead(executors["dask_2"])
            # One round trip with 2 workers: a generation batch minus its slowest chunk.
            t_sim = statistics.median(batch["serial"]) / len(runs)
            n_gen = math.ceil(len(runs) / GENERATION)
            rt = {k: max(0.0, statistics.median(gen[k]) / n_gen - GENERATION / 2 * t_sim)
                  for k in ("pool_2", "dask_2")}
            # The jobs' own work besides simulating (pygad, bookkeeping), serially.
            job_overhead = max(0.0, statistics.median(
                w / s - 1.0 for w, s in zip(job_t["serial"], job_sim["serial"])))
            job_wall = statistics.median(job_t["serial"]) / len(jobs)
        finally:
            for ex in executors.values():
                ex.close()

    figures = {"batch": len(runs), "t_sim_ms": t_sim * 1e3, **overhead,
               "round_trip_pool_2_ms": rt["pool_2"] * 1e3,
               "round_trip_dask_2_ms": rt["dask_2"] * 1e3, "job_overhead_fraction": job_overhead}
    print(f"throughput, simulations/s (10-s sine runs, nonlinear, medians of {args.repeats}; "
          f"one serial run {t_sim * 1e3:.3f} ms):")
    print(f"  {'executor':10s} {'one batch of ' + str(len(runs)):>18s} "
          f"{'batches of ' + str(GENERATION):>16s}")
    for name in executors:
        b = len(runs) / statistics.median(batch[name])
        g = len(runs) / statistics.median(gen[name])
        figures[f"batch_{name}_per_s"] = b
        figures[f"generation_{name}_per_s"] = g
        print(f"  {name:10s} {b:18.0f} {g:16.0f}")
    for name, ts in job_t.items():
        figures[f"jobs_{name}_per_s"] = sims_per_job / statistics.median(ts)
    print(f"  jobs (4 optimisations of {sims_per_job // 4} GA simulations and 6 traced Annex II "
          f"runs each): serial "
          f"{figures['jobs_serial_per_s']:.0f}, pool 2 workers {figures['jobs_pool_2_per_s']:.0f}"
          f", dask 2 workers {figures['jobs_dask_2_per_s']:.0f}")
    for name in ("pool_2", "dask_2"):
        figures[f"speedup_{name}"] = (figures[f"batch_{name}_per_s"]
                                      / figures["batch_serial_per_s"])
    print(f"  speed-up with 2 workers over serial (one batch): pool "
          f"{figures['speedup_pool_2']:.2f}, dask {figures['speedup_dask_2']:.2f}")
    print(f"Dask per-task overhead: {overhead['dask_task_round_trip_ms']:.2f} ms round trip of "
          f"one task alone, {overhead['dask_per_task_in_bulk_ms']:.2f} ms per task of 200 "
          f"submitted at once; a 20-run generation's round trip: pool "
          f"{rt['pool_2'] * 1e3:.2f} ms, dask {rt['dask_2'] * 1e3:.2f} ms")
    print(f"  a job's own work besides simulating (pygad, its bookkeeping): "
          f"{100 * job_overhead:.1f} % of its simulation time (serial)")
    print("extrapolation, GA simulations/s (model and inputs: bench_scale.extrapolate):")
    print(f"  {'workers':>7s} {'ideal':>9s} {'jobs':>9s} {'gen pool':>9s} {'gen dask':>9s}")
    rows = extrapolate(t_sim, rt["pool_2"], rt["dask_2"],
                       overhead["dask_per_task_in_bulk_ms"] / 1e3,
                       figures["jobs_serial_per_s"], job_wall)
    for row in rows:
        print(f"  {row['workers']:7d} {row['ideal']:9.0f} {row['jobs']:9.0f} "
              f"{row['generation_pool']:9.0f} {row['generation_dask']:9.0f}")
    figures["extrapolation"] = rows
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
