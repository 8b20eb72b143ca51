"""Each study's wall time against the time of its simulations alone, on this machine.

Runs the commands as a user does (``python -m halftruck ...``, default settings, all cores) with
``HALFTRUCK_TIMING=1``, which makes the command report the seconds its executor's workers
spent inside simulations (FMU runs, summed over the workers). For each command it prints:

* the command's whole wall time (process start to exit, worker start-up included);
* the executor's wall time (from its start to its close) and the simulations' time divided
  by the workers: what the study would cost with no coordination at all;
* their ratio (target <= 1.15).

Studies: the default sweep (with ``--compare``: its ``sweep.json`` against an earlier one,
ignoring the FMU's hash and wall times), ``verify`` of that sweep, a default ``pareto`` front
(linear, sine, s = 0.15 m), a ``speeds`` study (Table 4 set-up, ISO classes A-E, 30-110 km/h
in 5-km/h steps, 5 km of road per run: 85 runs) and a ``sensitivity`` study (Table 4 set-up,
ISO class C, 80 km/h).

    python benchmarks/bench_studies.py [--fmu models/HalfTruck.fmu] [--workers 2]
        [--compare results/sweep/sweep.json] [--only sweep,verify,pareto,speeds,sensitivity]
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
TIMING = re.compile(r"halftruck timing: wall ([0-9.]+) s, simulations ([0-9.]+) s over "
                    r"(\d+) workers")
#: Keys that name the run rather than its results.
VOLATILE = {"model", "wall_time_s"}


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


def stripped(data):
    if isinstance(data, dict):
        return {k: stripped(v) for k, v in data.items() if k not in VOLATILE}
    if isinstance(data, list):
        return [stripped(v) for v in data]
    return data


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fmu", type=Path, default=ROOT / "models" / "HalfTruck.fmu")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--compare", type=Path, help="an earlier default sweep.json")
    parser.add_argument("--only", default="sweep,verify,pareto,speeds,sensitivity")
    args = parser.parse_args()
    wanted = args.only.split(",")
    if "verify" in wanted and "sweep" not in wanted:
        parser.error("verify checks the sweep of this run: keep sweep in --only")

    figures = {}
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        env = {**os.environ, "HALFTRUCK_TIMING": "1"}
        for name, cmd in studies(out).items():
            if name not in wanted:
                continue
            full = [sys.executable, "-m", "halftruck", *cmd, "--fmu", str(args.fmu),
                    "--workers", str(args.workers)]
            t0 = time.perf_counter()
            proc = subprocess.run(full, capture_output=True, text=True, env=env, cwd=ROOT)
            whole = time.perf_counter() - t0
            if proc.returncode != 0:
                print(f"{name}: exit {proc.returncode}: {proc.stderr.strip()[-500:]}")
                return 1
            found = TIMING.findall(proc.stderr)
            wall, sims, workers = (float(found[-1][0]), float(found[-1][1]),
                                   int(found[-1][2]))
            alone = sims / workers
            figures[name] = {"command_wall_s": whole, "executor_wall_s": wall,
                             "simulation_s": sims, "workers": workers,
                             "simulations_alone_s": alone, "ratio": wall / alone,
                             "ratio_whole_command": whole / alone}
            print(f"{name:12s} command {whole:7.1f} s, executor {wall:7.1f} s; simulations "
                  f"{sims:7.1f} s over {workers} workers = {alone:7.1f} s alone; ratio "
                  f"{wall / alone:.3f} (whole command {whole / alone:.3f}; target <= 1.15)",
                  flush=True)
            if name == "sweep" and args.compare:
                new = stripped(json.loads((out / "sweep" / "sweep.json").read_text()))
                old = stripped(json.loads(args.compare.read_text()))
                same = new == old
                figures["sweep"]["identical_to_compare"] = same
                print(f"             sweep.json {'identical to' if same else 'DIFFERS from'} "
                      f"{args.compare} (FMU hash and wall times aside)")
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
