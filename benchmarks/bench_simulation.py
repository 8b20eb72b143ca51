"""Speed of one 10-s sine-road simulation: FMU path vs compiled kernel vs scipy reference.

The FMU path (indices only, as the studies' executors run it; and with every output sampled
at both ends), the model called directly and the kernel integration alone are timed in turn
within each round (blocks of 10 calls each), so that a slow spell of the machine hits all
of them alike; a run on a new
road each time (the step plan and road table built afresh, as for the first run of a study)
is timed the same way. Prints medians over the rounds (after a warm-up), their ratios measured
in this one run, the
start-up of the FMU in fresh processes (fresh extraction with the shipped numba cache, again,
and with the kernels compiled from scratch), and the
time per reset-and-run cycle early and late in 2000 cycles (no slowdown expected).

    python benchmarks/bench_simulation.py [--fmu models/HalfTruck.fmu] [--repeat 200]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def interleaved_medians(fns: dict, repeat: int, block: int = 10) -> dict:
    """Median seconds of each callable over ``repeat`` calls, timed in turn in blocks of
    ``block`` calls (the first of each block, which finds the caches cold, is not counted)."""
    times = {name: [] for name in fns}
    for _ in range(max(1, repeat // block)):
        for name, fn in fns.items():
            fn()
            for _ in range(block):
                t0 = time.perf_counter()
                fn()
                times[name].append(time.perf_counter() - t0)
    return {name: statistics.median(ts) for name, ts in times.items()}


def kernel_run(params: dict, stop_time: float):
    """A callable running the kernel's ``integrate`` alone over the run of ``params`` to
    ``stop_time`` [s] (step plan and road table made once, outside the timing)."""
    from halftruck_phys import HalfTruckModel
    from halftruck_phys import kernel as K

    m = HalfTruckModel()
    m.update(params)
    m.initialize(0.0, stop_time)
    pts = m.step_boundaries(stop_time)
    road = m._road_at(K.stage_times(pts))
    work = K.work_arrays()
    return lambda: K.integrate(m.state.copy(), pts, m._pvec, road, np.zeros(K.N_PEAKS), work,
                               np.zeros(1), K.recorder(), m._air_vec, m._damper_vec)


def median_time(fn, repeat: int) -> float:
    fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def startup(fmu: Path, cache: Path, numba_cache: Path | None = None) -> float:
    """Seconds from process start (after imports) to the first 10-s result, in a new process.

    With ``numba_cache`` set (an empty folder) numba cannot use the cache shipped in the FMU and
    compiles the kernels from scratch.
    """
    env = dict(os.environ)
    if numba_cache is not None:
        env["NUMBA_CACHE_DIR"] = str(numba_cache)
    code = (
        "import time, sys; from halftruck.fmu.runner import FmuRunner;"
        f"t0 = time.perf_counter(); r = FmuRunner({str(fmu)!r}, cache_dir={str(cache)!r});"
        "r.run({}, 10.0); print(time.perf_counter() - t0)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env=env)
    return float(out.stdout.strip().splitlines()[-1])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fmu", type=Path, default=ROOT / "models" / "HalfTruck.fmu")
    parser.add_argument("--repeat", type=int, default=200)
    parser.add_argument("--cycles", type=int, default=2000)
    args = parser.parse_args()

    from halftruck.fmu.runner import FmuRunner
    from halftruck.model.reference import ReferenceModel
    from halftruck_phys import HalfTruckModel
    from halftruck_phys.parameters import TABLE4_NONLINEAR

    params = {**TABLE4_NONLINEAR, "road": 1}
    with tempfile.TemporaryDirectory() as tmp:
        runner = FmuRunner(args.fmu, cache_dir=tmp)

        def model_run():
            m = HalfTruckModel()
            m.update(params)
            m.initialize(0.0, 10.0)
            m.advance(10.0)
            return m.indices()

        kernel_only = kernel_run(params, 10.0)
        # The same truck on air springs with reservoirs (preloaded: they need their load), and
        # its steel twin in the same mode: what the air springs' states and flow law cost.
        air = {"gravity": True, "spring_f": 1, "spring_r": 1, "air_reservoir_f": 0.04,
               "air_reservoir_r": 0.03, "air_pipe_diameter_f": 0.006,
               "air_pipe_diameter_r": 0.005}
        kernel_air = kernel_run({**params, **air}, 10.0)
        kernel_steel_preloaded = kernel_run({**params, "gravity": True}, 10.0)
        # Its semi-active twin: the hybrid law behind the valve's 15-ms lag, the force limited
        # (the gains of docs/optimization.md's design): what the control and the valve cost.
        semiactive = {"gravity": True, "damping": 2, "damper_lag": 0.015, "G_sky_f": 28e3,
                      "G_sky_r": 24.4e3, "G_gnd_f": 1e3, "G_gnd_r": 0.9e3, "c_min": 5e3,
                      "c_max": 60e3}
        kernel_semiactive = kernel_run({**params, **semiactive}, 10.0)

        fresh = iter(range(1, 10**9))

        def new_road():  # a road frequency never seen before: no cached step plan
            runner.run({**params, "omega": 41.2 + 1e-6 * next(fresh)}, 10.0, outputs=())

        timed = {
            "fmu": lambda: runner.run(params, 10.0, outputs=()),
            "fmu_all_outputs": lambda: runner.run(params, 10.0),
            "fmu_new_road": new_road,
            "model": model_run,
            "kernel": kernel_only,
            "kernel_air": kernel_air,
            "kernel_steel_preloaded": kernel_steel_preloaded,
            "kernel_semiactive": kernel_semiactive,
        }
        medians = interleaved_medians(timed, args.repeat)
        t_fmu, t_model, t_kernel = medians["fmu"], medians["model"], medians["kernel"]
        ref = ReferenceModel(params)
        t_ref = median_time(lambda: ref.simulate(10.0, np.array([10.0])), max(3, min(5, args.repeat // 10)))

        def cycle():
            runner.run({"road": 2, "bump_start": 0.0}, 0.5)

        cyc = []
        for _ in range(args.cycles):
            t0 = time.perf_counter()
            cycle()
            cyc.append(time.perf_counter() - t0)
        runner.close()

        compiled = startup(args.fmu, Path(tmp) / "c1", Path(tmp) / "empty_numba_cache")
        cold = startup(args.fmu, Path(tmp) / "c2")
        warm = startup(args.fmu, Path(tmp) / "c2")
    early = statistics.median(cyc[:200])
    late = statistics.median(cyc[-200:])
    figures = {
        "fmu_runner_ms": t_fmu * 1e3,
        "fmu_all_outputs_ms": medians["fmu_all_outputs"] * 1e3,
        "fmu_new_road_ms": medians["fmu_new_road"] * 1e3,
        "model_direct_ms": t_model * 1e3,
        "kernel_integrate_ms": t_kernel * 1e3,
        "kernel_air_ms": medians["kernel_air"] * 1e3,
        "kernel_steel_preloaded_ms": medians["kernel_steel_preloaded"] * 1e3,
        "ratio_air_over_steel": medians["kernel_air"] / medians["kernel_steel_preloaded"],
        "kernel_semiactive_ms": medians["kernel_semiactive"] * 1e3,
        "ratio_semiactive_over_steel": (medians["kernel_semiactive"]
                                        / medians["kernel_steel_preloaded"]),
        "scipy_reference_ms": t_ref * 1e3,
        "ratio_fmu_over_model": t_fmu / t_model,
        "ratio_fmu_over_kernel": t_fmu / t_kernel,
        "ratio_reference_over_fmu": t_ref / t_fmu,
        "startup_jit_compile_s": compiled,
        "jit_startup_cold_s": cold,
        "jit_startup_warm_s": warm,
        "reset_cycle_first200_ms": early * 1e3,
        "reset_cycle_last200_ms": late * 1e3,
        "reset_cycle_slowdown": late / early,
    }
    print(f"10-s sine road, Table 4 suspension, medians of {args.repeat} runs in interleaved blocks "
          f"(numba kernel, 1 ms RK4):")
    print(f"  FMU via FmuRunner (reset + params + one doStep + indices): "
          f"{figures['fmu_runner_ms']:8.3f} ms")
    print(f"    the same, every output read at both ends:              "
          f"{figures['fmu_all_outputs_ms']:8.3f} ms")
    print(f"    the same on a new road each run (plan and road table): "
          f"{figures['fmu_new_road_ms']:8.3f} ms")
    print(f"  HalfTruckModel direct (new model, initialize, advance):    "
          f"{figures['model_direct_ms']:8.3f} ms")
    print(f"  kernel integrate() alone:                                  "
          f"{figures['kernel_integrate_ms']:8.3f} ms")
    print(f"    preloaded, steel springs / air springs with reservoirs:  "
          f"{figures['kernel_steel_preloaded_ms']:8.3f} / {figures['kernel_air_ms']:.3f} ms "
          f"(ratio {figures['ratio_air_over_steel']:.2f})")
    print(f"    preloaded, semi-active (hybrid law, 15-ms valve lag):    "
          f"{figures['kernel_semiactive_ms']:8.3f} ms "
          f"(ratio to steel {figures['ratio_semiactive_over_steel']:.2f})")
    print(f"  scipy reference (DOP853, rtol 1e-10):                      "
          f"{figures['scipy_reference_ms']:8.1f} ms")
    print(f"  ratio FMU / direct model: {figures['ratio_fmu_over_model']:.2f}   "
          f"FMU / kernel alone: {figures['ratio_fmu_over_kernel']:.2f} (target <= 1.2)   "
          f"reference / FMU: {figures['ratio_reference_over_fmu']:.0f}")
    print(f"  start-up to the first result in a new process: {cold:.2f} s on a fresh extraction "
          f"(numba cache shipped in the FMU), {warm:.2f} s again, {compiled:.2f} s when numba "
          f"must compile (empty NUMBA_CACHE_DIR)")
    print(f"  reset cycle (0.5-s bump run): first 200 {early * 1e3:.3f} ms, last 200 "
          f"{late * 1e3:.3f} ms of {args.cycles} (ratio {late / early:.2f})")
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    os.environ.setdefault("PYTHONHASHSEED", "0")
    raise SystemExit(main())
