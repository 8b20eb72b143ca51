"""Time to synthesise an ISO 8608 road and the cost a fresh realisation adds to a run.

Prints medians over several seeds (each a road never generated before in the process):

* an 80-km class C road on the default 5-cm grid (1.6 million samples), with numba, and in a
  plain Python without numpy (``-I -S``: the FMU's path in a host with no packages) for a
  shorter road, scaled per km;
* a 500-m run at 50 km/h (the default speed study's) on a fresh seed against the same run on
  a seed already generated, the difference being what a realisation costs beyond its physics.

    python benchmarks/bench_roads.py [--seeds 5]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "fmu_src"))

from halftruck_phys import HalfTruckModel, roads  # noqa: E402
from halftruck_phys.parameters import defaults  # noqa: E402

PLAIN = """
import json, sys, time
sys.path.insert(0, sys.argv[1])
from halftruck_phys import roads, _jit
from halftruck_phys.parameters import defaults
p = {**defaults(), "road": 4, "iso_class": 3}
out = []
for seed in range(1, int(sys.argv[3]) + 1):
    roads._iso_cache.clear()
    t0 = time.perf_counter()
    roads.iso_road_samples({**p, "road_seed": 1000 + seed}, int(float(sys.argv[2]) / 0.05) + 4)
    out.append(time.perf_counter() - t0)
print(json.dumps({"backend": _jit.BACKEND, "times": out}))
"""


def road_seconds(length_m: float, seeds: int) -> list[float]:
    p = {**defaults(), "road": 4, "iso_class": 3}
    roads.iso_road_samples(p, 1000)  # compile
    times = []
    for seed in range(1, seeds + 1):
        roads._iso_cache.clear()
        t0 = time.perf_counter()
        roads.iso_road_samples({**p, "road_seed": 100 + seed}, int(length_m / 0.05) + 4)
        times.append(time.perf_counter() - t0)
    return times


def run_seconds(seed_of, count: int) -> list[float]:
    p = {**defaults(), "road": 4, "iso_class": 3, "V": 50 / 3.6, "gravity": True}
    t_end = 500.0 / p["V"]
    times = []
    for i in range(count):
        m = HalfTruckModel()
        m.update({**p, "road_seed": seed_of(i)})
        t0 = time.perf_counter()
        m.initialize(0.0, t_end)
        m.advance(t_end)
        m.outputs()
        times.append(time.perf_counter() - t0)
    return times


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    args = ap.parse_args()
    t80 = road_seconds(80_000.0, args.seeds)
    print(f"80-km class C road, numba: median {statistics.median(t80):.3f} s over {args.seeds} "
          f"seeds (min {min(t80):.3f}, max {max(t80):.3f})")
    plain = subprocess.run([sys.executable, "-I", "-S", "-c", PLAIN, str(ROOT / "fmu_src"),
                            "5000", str(args.seeds)], capture_output=True, text=True,
                           check=True)
    got = json.loads(plain.stdout)
    med = statistics.median(got["times"])
    print(f"5-km class C road, plain Python ({got['backend']}): median {med:.3f} s "
          f"({med / 5:.3f} s per km; 80 km would take about {16 * med:.0f} s)")
    run_seconds(lambda i: 1, 3)  # compile and cache seed 1
    fresh = run_seconds(lambda i: 5000 + i, 20)
    same = run_seconds(lambda i: 1, 20)
    print(f"500-m run at 50 km/h: fresh seed median {1e3 * statistics.median(fresh):.2f} ms, "
          f"same seed {1e3 * statistics.median(same):.2f} ms; a realisation adds "
          f"{1e3 * (statistics.median(fresh) - statistics.median(same)):.2f} ms")


if __name__ == "__main__":
    main()
