"""The ISO-road optimisation against the sine one, alternating in one run, for one or more trees.

Each round runs, per tree, ``optimize --suspension linear --road iso:C --s 0.15 --speed 80``
and the same with ``--road sine`` (fresh output folders, the tree's own code and FMU), and
prints the median wall times, the median of the per-round ratios iso / sine, and the iso
optimum of each tree (its x and road damage: a change that is only faster must find the same
design).

    python benchmarks/bench_optimize_ab.py --tree new=.:models/HalfTruck.fmu
        [--tree base=/tmp/base:/tmp/base/HalfTruck.fmu] [--rounds 3] [--workers 2]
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

COMMAND = ["optimize", "--suspension", "linear", "--s", "0.15", "--speed", "80"]
ROADS = ("iso:C", "sine")


def timed(root: Path, fmu: Path, road: str, out: Path, workers: int) -> float:
    """Wall time [s] of one optimisation with the code of ``root``."""
    env = dict(os.environ, PYTHONPATH=f"{root / 'driver'}{os.pathsep}{root / 'fmu_src'}",
               HALFTRUCK_CACHE_DIR=str(out.parent / "cache"))
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "halftruck", *COMMAND, "--road", road,
                           "--fmu", str(fmu), "--workers", str(workers), "--out", str(out)],
                          env=env, capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"{root}: {road}: exit {proc.returncode}: {proc.stderr[-800:]}")
    return time.perf_counter() - t0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tree", action="append", required=True,
                        help="NAME=ROOT:FMU (the tree's code and its FMU)")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    trees = {}
    for spec in args.tree:
        name, rest = spec.split("=", 1)
        root, fmu = rest.split(":", 1)
        trees[name] = (Path(root).resolve(), Path(fmu).resolve())
    times = {(t, r): [] for t in trees for r in ROADS}
    optimum = {}
    print(f"load average before: {os.getloadavg()}", flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.rounds):
            for name, (root, fmu) in trees.items():
                for road in ROADS:
                    out = Path(tmp) / name / f"{road.replace(':', '_')}_{k}"
                    out.parent.mkdir(parents=True, exist_ok=True)
                    times[name, road].append(timed(root, fmu, road, out, args.workers))
                    rec = json.loads((out / "result.json").read_text())
                    optimum[name, road] = (rec["x"], rec["road_damage"])
                    print(f"round {k} {name:6s} {road:6s} {times[name, road][-1]:6.2f} s",
                          flush=True)
    print(f"load average after: {os.getloadavg()}")
    for name in trees:
        iso, sine = times[name, "iso:C"], times[name, "sine"]
        ratios = [a / b for a, b in zip(iso, sine)]
        print(f"{name}: iso:C median {statistics.median(iso):.2f} s, sine "
              f"{statistics.median(sine):.2f} s; per-round ratio median "
              f"{statistics.median(ratios):.2f} ({', '.join(f'{r:.2f}' for r in ratios)})")
        for road in ROADS:
            x, damage = optimum[name, road]
            print(f"  {road} optimum x = {x}, road damage {damage!r}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
