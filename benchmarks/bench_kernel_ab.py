"""The kernel's ``integrate`` of two source trees against each other, interleaved in one run.

Each tree's ``fmu_src/halftruck_phys`` is imported in a process of its own (two kernels of the
same module name cannot share one); the parent asks the two processes in turn (A B A B ...)
for a block of timed calls and prints the medians over the rounds and the median of the
per-round ratios B / A. It also checks that the two trees' final states agree on the states
both have (a tree may append states; the first ``min(N_STATE)`` are compared) and on the peaks.

    python benchmarks/bench_kernel_ab.py /tmp/base-aa978ed . [--case sine|iso|semiactive|air]
        [--rounds 41] [--block 10]

Cases: ``sine`` Table 4's cubic truck (passive steel) on the 10-s sine, ``iso`` the same on
1000 s of ISO C at 80 km/h, ``semiactive`` the preloaded truck with the hybrid law behind a
15-ms valve (the semi-active case of bench_simulation), ``air`` the preloaded truck on air
springs with reservoirs.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

SEMIACTIVE = {"gravity": True, "damping": 2, "damper_lag": 0.015, "G_sky_f": 28e3,
              "G_sky_r": 24.4e3, "G_gnd_f": 1e3, "G_gnd_r": 0.9e3, "c_min": 5e3,
              "c_max": 60e3}
AIR = {"gravity": True, "spring_f": 1, "spring_r": 1, "air_reservoir_f": 0.04,
       "air_reservoir_r": 0.03, "air_pipe_diameter_f": 0.006, "air_pipe_diameter_r": 0.005}


def case_params(case: str):
    """The parameters and stop time [s] of a benchmark case."""
    from halftruck_phys.parameters import TABLE4_NONLINEAR

    sine = {**TABLE4_NONLINEAR, "road": 1}
    return {
        "sine": (sine, 10.0),
        "iso": ({**TABLE4_NONLINEAR, "road": 4, "iso_class": 3, "road_seed": 1,
                 "V": 80.0 / 3.6}, 1000.0),
        "semiactive": ({**sine, **SEMIACTIVE}, 10.0),
        "air": ({**sine, **AIR}, 10.0),
    }[case]


def worker(root: str, case: str) -> None:
    """Serve timing requests on stdin for the tree at ``root``: ``<n>`` times n calls."""
    sys.path.insert(0, str(Path(root) / "fmu_src"))
    import numpy as np
    from halftruck_phys import HalfTruckModel
    from halftruck_phys import kernel as K

    params, stop = case_params(case)
    m = HalfTruckModel()
    m.update(params)
    m.initialize(0.0, stop)
    pts = m.step_boundaries(stop)
    road = m._road_at(K.stage_times(pts))
    work = K.work_arrays()
    # A tree before the passive dampers' pruning takes no damper vector.
    extra = (m._damper_vec,) if hasattr(m, "_damper_vec") else ()

    def run():
        s = m.state.copy()
        peaks = np.zeros(K.N_PEAKS)
        K.integrate(s, pts, m._pvec, road, peaks, work, np.zeros(1), K.recorder(), m._air_vec,
                    *extra)
        return s, peaks

    s, peaks = run()
    print(json.dumps({"state": s.tolist(), "peaks": peaks.tolist(),
                      "file": K.__file__}), flush=True)
    for line in sys.stdin:
        n = int(line)
        times = []
        for _ in range(n):
            t0 = time.perf_counter()
            run()
            times.append(time.perf_counter() - t0)
        print(json.dumps(statistics.median(times)), flush=True)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("a", help="root of tree A (the base)")
    parser.add_argument("b", help="root of tree B")
    parser.add_argument("--case", default="sine", choices=("sine", "iso", "semiactive", "air"))
    parser.add_argument("--rounds", type=int, default=41)
    parser.add_argument("--block", type=int, default=10)
    parser.add_argument("--worker", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        worker(args.worker, args.case)
        return 0
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    procs, first = {}, {}
    for name, root in (("A", args.a), ("B", args.b)):
        procs[name] = subprocess.Popen(
            [sys.executable, __file__, "--worker", str(Path(root).resolve()), "--case", args.case,
             "x", "y"], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env)
        first[name] = json.loads(procs[name].stdout.readline())
    n = min(len(first["A"]["state"]), len(first["B"]["state"]))
    diff_state = max(abs(x - y) / max(1.0, abs(x)) for x, y in
                     zip(first["A"]["state"][:n], first["B"]["state"][:n]))
    diff_peaks = max(abs(x - y) / max(1.0, abs(x)) for x, y in
                     zip(first["A"]["peaks"], first["B"]["peaks"]))
    identical = (first["A"]["state"][:n] == first["B"]["state"][:n]
                 and first["A"]["peaks"] == first["B"]["peaks"])
    times = {"A": [], "B": []}
    for _ in range(args.rounds):
        for name in ("A", "B"):
            procs[name].stdin.write(f"{args.block}\n")
            procs[name].stdin.flush()
            times[name].append(json.loads(procs[name].stdout.readline()))
    for p in procs.values():
        p.stdin.close()
        p.wait()
    ratios = [b / a for a, b in zip(times["A"], times["B"])]
    med_a, med_b = statistics.median(times["A"]), statistics.median(times["B"])
    print(f"case {args.case}: A {first['A']['file']}\n            B {first['B']['file']}")
    print(f"  {args.rounds} rounds A B A B ..., each the median of {args.block} calls")
    print(f"  median A {med_a * 1e3:.3f} ms, B {med_b * 1e3:.3f} ms, ratio of medians "
          f"{med_b / med_a:.3f}; per-round ratio B/A median {statistics.median(ratios):.3f} "
          f"(quartiles {statistics.quantiles(ratios, n=4)[0]:.3f}-"
          f"{statistics.quantiles(ratios, n=4)[2]:.3f})")
    print(f"  final states (first {n}) and peaks: "
          f"{'bit-identical' if identical else 'differ'}; largest relative difference "
          f"{max(diff_state, diff_peaks):.3g}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
