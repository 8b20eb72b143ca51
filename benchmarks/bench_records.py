"""What the random roads' lead-ins and longer records cost: the commands as a user runs them
(all cores, ``HALFTRUCK_TIMING=1``), each beside the same command over the old records (10 s or
500 m from rest), in one run.

* ``sweep``: the default sweep (sine and bump, both modes: 80 points), whose report judges the
  optima on ISO class C over their planned records;
* ``iso-point``: one more sweep point on ISO class C (linear, s = 0.15 m, preloaded, 50 km/h):
  what adding an ISO point to a sweep costs, its own judging table included;
* ``optimize``: ``optimize --suspension linear --road iso:C --s 0.15 --speed 80`` (planned
  lead-in and record), and ``optimize-from-rest`` the same with ``--lead-in 0 --length 222.2``
  (the old default: 10 s from rest);
* ``speeds``: the Table 3 truck without tyre damping on class C at 60, 80 and 100 km/h (planned),
  and ``speeds-from-rest`` with ``--lead-in 0 --length 500`` (the old default).

Prints each command's wall time, its simulations' time and the ratio of the planned to the old
record's command, and for the optimisations the exact stationary road damage of the design found
(``halftruck.optim.stationary``).

    python benchmarks/bench_records.py [--fmu models/HalfTruck.fmu] [--workers 2]
        [--only sweep,iso-point,optimize,optimize-from-rest,speeds,speeds-from-rest]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))

OPTIMIZE = ["optimize", "--suspension", "linear", "--road", "iso:C", "--s", "0.15",
            "--speed", "80"]
SPEEDS = ["speeds", "--setup", "table3", "--set", "c_tf=0", "--set", "c_tr=0", "--road",
          "iso:C", "--speed", "60,80,100"]


def commands(out: Path) -> dict[str, list[str]]:
    return {
        "sweep": ["sweep", "--out", str(out / "sweep")],
        "iso-point": ["sweep", "--suspension", "linear", "--road", "iso:C", "--s", "0.15",
                      "--mode", "preloaded", "--out", str(out / "iso_point")],
        "optimize": [*OPTIMIZE, "--out", str(out / "optimize")],
        "optimize-from-rest": [*OPTIMIZE, "--lead-in", "0", "--length", f"{10 * 80 / 3.6:.4f}",
                               "--out", str(out / "optimize_from_rest")],
        "speeds": [*SPEEDS, "--out", str(out / "speeds")],
        "speeds-from-rest": [*SPEEDS, "--lead-in", "0", "--length", "500", "--out",
                             str(out / "speeds_from_rest")],
    }


def exact_of_optimum(folder: Path) -> float:
    """The exact stationary road damage [N^4] of an optimize folder's design."""
    from halftruck.optim.problem import SuspensionProblem
    from halftruck.optim.stationary import stationary_road_damage

    result = json.loads((folder / "result.json").read_text())
    problem = SuspensionProblem.from_description(result["problem"])
    return stationary_road_damage(problem, result["x"])


def main() -> int:
    from bench_studies import timed_commands

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fmu", type=Path, default=ROOT / "models" / "HalfTruck.fmu")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--only", default="sweep,iso-point,optimize,optimize-from-rest,"
                                           "speeds,speeds-from-rest")
    args = parser.parse_args()
    wanted = args.only.split(",")
    figures = {"load_average_before": os.getloadavg()}
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        for name, timed in timed_commands(commands(out), wanted, args.fmu, args.workers):
            figures[name] = timed
            line = (f"{name:19s} command {timed['command_wall_s']:7.1f} s; simulations "
                    f"{timed['simulation_s']:8.1f} s over {timed['workers']} workers")
            if name.startswith("optimize"):
                exact = exact_of_optimum(out / name.replace("-", "_"))
                timed["exact_road_damage"] = exact
                line += f"; the design's exact stationary road damage {exact:.5g} N^4"
            print(line, flush=True)
        for planned, old in (("optimize", "optimize-from-rest"), ("speeds", "speeds-from-rest")):
            if planned in figures and old in figures:
                ratio = figures[planned]["command_wall_s"] / figures[old]["command_wall_s"]
                figures[f"{planned}_cost_ratio"] = ratio
                print(f"{planned}: the planned record costs {ratio:.2f} x the old one",
                      flush=True)
        if "optimize" in figures and "optimize-from-rest" in figures:
            from halftruck.core.modes import with_mode
            from halftruck.optim.problem import SuspensionProblem
            from halftruck.optim.stationary import exact_optimum

            problem = SuspensionProblem("linear", "iso:C", 0.15,
                                        base_params=with_mode({"V": 80 / 3.6}, None))
            best = exact_optimum(problem)["road_damage"]
            figures["exact_optimum_road_damage"] = best
            for name in ("optimize", "optimize-from-rest"):
                gap = figures[name]["exact_road_damage"] / best - 1.0
                figures[name]["gap_to_exact_optimum"] = gap
                print(f"{name}: {100 * gap:+.2f} % above the exact stationary optimum "
                      f"({best:.5g} N^4)", flush=True)
    figures["load_average_after"] = os.getloadavg()
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
