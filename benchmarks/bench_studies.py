"""Each study's wall time against the time of its simulations alone, on this machine, and the
per-run costs behind them.

Runs the commands as a user does (``python -m halftruck ...``, default settings, all cores) with
``HALFTRUCK_TIMING=1``, which makes the command report the seconds its executor's workers
spent inside simulations (FMU runs, summed over the workers). For each command it prints:

* the command's whole wall time (process start to exit, worker start-up included);
* the executor's wall time (from its start to its close) and the simulations' time divided
  by the workers: what the study would cost with no coordination at all;
* their ratio (targets: the default sweep, both modes, <= 1.2 and <= 60 s; pareto <= 1.25).

Studies: the default sweep (both modes; with ``--compare``: its ``sweep.json`` against an
earlier one by ``compare_sweeps.py``: every point within +0.1 % road damage or better), ``verify``
of that sweep, a default ``pareto`` front (linear, sine, s = 0.15 m, 64 x 200), a ``speeds``
study (Table 4 set-up, ISO classes A-E, 30-110 km/h in 5-km/h steps, 5 km of road per run: 85
runs) and a ``sensitivity`` study (Table 4 set-up, ISO class C, 80 km/h). And, in this process:

* ``per-run``: a 10-s sine run (Table 4) through ``FmuRunner`` (reset, parameters,
  initialisation, one doStep, the indices) against the kernel's ``integrate`` of the same run,
  medians of interleaved blocks (target <= 1.3);
* ``traced``: the same run through fmpy with 1-ms communication steps, every output read at
  every step (a host that samples as it goes): microseconds per step;
* ``annex``: the Annex II tests (six runs each) of the default sweep's 38 preloaded optima and
  the Table 3/4 set-ups, 240 tests, serial: their simulation seconds (target <= 2 s).

The machine's load average is printed before and after (what else it was doing).

    python benchmarks/bench_studies.py [--fmu models/HalfTruck.fmu] [--workers 2]
        [--compare results/sweep/sweep.json] [--keep DIR]
        [--only sweep,verify,pareto,speeds,sensitivity,per-run,traced,annex]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))  # bench_simulation, compare_sweeps
TIMING = re.compile(r"halftruck timing: wall ([0-9.]+) s, simulations ([0-9.]+) s over "
                    r"(\d+) workers")


def studies(out: Path) -> dict[str, list[str]]:
    return {
        "sweep": ["sweep", "--out", str(out / "sweep")],
        "verify": ["verify", str(out / "sweep")],
        "pareto": ["pareto", "--suspension", "linear", "--road", "sine", "--s", "0.15",
                   "--out", str(out / "front")],
        "speeds": ["speeds", "--setup", "table4", "--road", "iso:A,iso:B,iso:C,iso:D,iso:E",
                   "--speed", "30:110:5", "--length", "5000", "--out", str(out / "speeds")],
        "sensitivity": ["sensitivity", "--setup", "table4", "--road", "iso:C", "--speed", "80",
                        "--set", "gravity=true", "--out", str(out / "sensitivity")],
    }


#: Ratio targets of the studies (executor wall / simulations alone).
TARGETS = {"sweep": 1.2, "pareto": 1.25}


def per_run(fmu: Path, repeat: int = 300) -> dict:
    """FmuRunner's 10-s sine run (Table 4, indices only) against the kernel's integrate of the
    same run: medians of interleaved blocks, in this process."""
    from bench_simulation import interleaved_medians, kernel_run
    from halftruck.fmu.runner import FmuRunner
    from halftruck_phys.parameters import TABLE4_NONLINEAR

    params = {**TABLE4_NONLINEAR, "road": 1}
    with tempfile.TemporaryDirectory() as tmp:
        runner = FmuRunner(fmu, cache_dir=tmp)
        medians = interleaved_medians({
            "fmu_runner": lambda: runner.run(params, 10.0, outputs=()),
            "kernel": kernel_run(params, 10.0)}, repeat)
        runner.close()
    ratio = medians["fmu_runner"] / medians["kernel"]
    print(f"per run      FmuRunner {1e3 * medians['fmu_runner']:.3f} ms, kernel integrate "
          f"{1e3 * medians['kernel']:.3f} ms (10-s sine, Table 4; medians of {repeat}); ratio "
          f"{ratio:.3f} (target <= 1.3)", flush=True)
    return {"fmu_runner_ms": 1e3 * medians["fmu_runner"], "kernel_ms": 1e3 * medians["kernel"],
            "ratio": ratio}


def traced(fmu: Path, repeat: int = 7) -> dict:
    """A 10-s sine run through fmpy in 1-ms communication steps, every output read at every
    step: median microseconds per step (doStep and getReal)."""
    import statistics

    from halftruck.fmu.runner import FmuRunner
    from halftruck_phys.parameters import TABLE4_NONLINEAR

    params = {**TABLE4_NONLINEAR, "road": 1}
    with tempfile.TemporaryDirectory() as tmp:
        runner = FmuRunner(fmu, cache_dir=tmp)
        runner.run(params, 1.0, output_interval=1e-3)
        times = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            runner.run(params, 10.0, output_interval=1e-3)
            times.append(time.perf_counter() - t0)
        runner.close()
    us = statistics.median(times) / 10_000 * 1e6
    print(f"traced       1-ms steps, all {len(runner.output_names)} outputs read every step: "
          f"{us:.1f} us per step (median of {repeat} 10-s runs)", flush=True)
    return {"us_per_step": us}


def annex(fmu: Path) -> dict:
    """The Annex II tests of the sweep's 38 preloaded optima and Table 3/4 (240 tests), serial:
    simulation seconds and wall seconds."""
    from halftruck.execution.executors import SerialExecutor
    from halftruck.standards.road_friendly import road_friendly_tests
    from halftruck_phys.parameters import TABLE3_LINEAR, TABLE4_NONLINEAR, defaults

    data = json.loads((ROOT / "tests" / "data" / "annex_designs.json").read_text())
    designs = [{**defaults(), **d["suspension"]} for d in data["designs"]]
    designs += [{**defaults(), **TABLE3_LINEAR}, {**defaults(), **TABLE4_NONLINEAR}]
    with tempfile.TemporaryDirectory() as tmp:
        executor = SerialExecutor(fmu, tmp)
        road_friendly_tests(executor, designs[:1])  # start-up (extraction, JIT cache) apart
        executor.sim_seconds = 0.0
        t0 = time.perf_counter()
        road_friendly_tests(executor, designs)
        wall = time.perf_counter() - t0
        sims = executor.sim_seconds
        executor.close()
    print(f"annex        {6 * len(designs)} Annex II tests ({len(designs)} designs): "
          f"{sims:.2f} s of simulation, {wall:.2f} s wall, serial (target <= 2 s)", flush=True)
    return {"tests": 6 * len(designs), "simulation_s": sims, "wall_s": wall}


def timed_command(cmd: list[str], fmu: Path, workers: int) -> dict | None:
    """``python -m halftruck CMD`` with ``HALFTRUCK_TIMING=1``: the whole command's wall time,
    the executor's, the simulations' (summed over the workers) and their ratio; None (with the
    error printed) when the command fails."""
    env = {**os.environ, "HALFTRUCK_TIMING": "1"}
    full = [sys.executable, "-m", "halftruck", *cmd, "--fmu", str(fmu), "--workers",
            str(workers)]
    t0 = time.perf_counter()
    proc = subprocess.run(full, capture_output=True, text=True, env=env, cwd=ROOT)
    whole = time.perf_counter() - t0
    if proc.returncode != 0:
        print(f"{' '.join(cmd[:1])}: exit {proc.returncode}: {proc.stderr.strip()[-500:]}")
        return None
    found = TIMING.findall(proc.stderr)
    wall, sims, workers = float(found[-1][0]), float(found[-1][1]), int(found[-1][2])
    alone = sims / workers
    return {"command_wall_s": whole, "executor_wall_s": wall, "simulation_s": sims,
            "workers": workers, "simulations_alone_s": alone, "ratio": wall / alone,
            "ratio_whole_command": whole / alone}


def timed_commands(commands: dict, wanted: list, fmu: Path, workers: int):
    """``(name, timed_command(...))`` of each command of ``commands`` named in ``wanted``, in
    order; a command that fails ends the benchmark (exit status 1, its error printed)."""
    for name, cmd in commands.items():
        if name not in wanted:
            continue
        timed = timed_command(cmd, fmu, workers)
        if timed is None:
            raise SystemExit(1)
        yield name, timed


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fmu", type=Path, default=ROOT / "models" / "HalfTruck.fmu")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--compare", type=Path, help="an earlier default sweep.json")
    parser.add_argument("--only", default="sweep,verify,pareto,speeds,sensitivity,per-run,"
                                           "traced,annex")
    parser.add_argument("--keep", type=Path, help="write the studies' folders here (kept)")
    args = parser.parse_args()
    wanted = args.only.split(",")
    if "verify" in wanted and "sweep" not in wanted:
        parser.error("verify checks the sweep of this run: keep sweep in --only")

    figures = {"load_average_before": os.getloadavg()}
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())} "
          f"({os.cpu_count()} cores)", flush=True)
    for name, measure in (("per-run", per_run), ("traced", traced), ("annex", annex)):
        if name in wanted:
            figures[name] = measure(args.fmu)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) if args.keep is None else args.keep
        out.mkdir(parents=True, exist_ok=True)
        for name, timed in timed_commands(studies(out), wanted, args.fmu, args.workers):
            figures[name] = timed
            whole, wall, sims, workers, alone = (timed["command_wall_s"],
                                                 timed["executor_wall_s"],
                                                 timed["simulation_s"], timed["workers"],
                                                 timed["simulations_alone_s"])
            target = TARGETS.get(name)
            print(f"{name:12s} command {whole:7.1f} s, executor {wall:7.1f} s; simulations "
                  f"{sims:7.1f} s over {workers} workers = {alone:7.1f} s alone; ratio "
                  f"{wall / alone:.3f} (whole command {whole / alone:.3f}"
                  + (f"; target <= {target}" if target else "") + ")", flush=True)
            if name == "sweep" and args.compare:
                from compare_sweeps import compare

                rows, problems = compare(json.loads(args.compare.read_text()),
                                         json.loads((out / "sweep" / "sweep.json").read_text()))
                worst = max(r[3] for r in rows) if rows else 0.0
                figures["sweep"].update({"compared_points": len(rows),
                                         "worst_road_damage_change": worst,
                                         "within_rule": not problems})
                print(f"             sweep.json against {args.compare}: {len(rows)} points, "
                      f"worst road damage change {100 * worst:+.4f} %; "
                      + ("within +0.1 % or better" if not problems else
                         "; ".join(problems)), flush=True)
    figures["load_average_after"] = os.getloadavg()
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
