"""How fast the command line answers: ``--help``, an argument error, and the rerun of a finished
``optimize`` (which must not start workers or import what it does not use).

Usage: ``python benchmarks/bench_cli.py [--fmu models/HalfTruck.fmu] [--repeats 7]
[--source DIR]``; ``--source`` puts another tree's ``driver`` and ``fmu_src`` first on the path,
to measure an older checkout in the same run. Prints the median of each.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def timed(cmd: list[str], env: dict, cwd: Path) -> tuple[float, subprocess.CompletedProcess]:
    t0 = time.perf_counter()
    out = subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True)
    return time.perf_counter() - t0, out


def median_of(cmd, env, cwd, repeats, expect) -> float:
    times = []
    for _ in range(repeats):
        t, out = timed(cmd, env, cwd)
        if out.returncode != expect:
            raise SystemExit(f"{' '.join(cmd)} exited {out.returncode}: {out.stderr[-500:]}")
        times.append(t)
    return statistics.median(times)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fmu", type=Path, default=ROOT / "models" / "HalfTruck.fmu")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--source", type=Path, help="measure this checkout's driver instead")
    args = ap.parse_args(argv)
    env = dict(os.environ)
    if args.source:
        src = args.source.resolve()
        env["PYTHONPATH"] = os.pathsep.join([str(src / "driver"), str(src / "fmu_src")])
    cli = [sys.executable, "-m", "halftruck"]
    fmu = str(args.fmu.resolve())
    with tempfile.TemporaryDirectory(prefix="halftruck-bench-cli-") as tmp:
        tmp = Path(tmp)
        help_s = median_of([*cli, "--help"], env, tmp, args.repeats, 0)
        error_s = median_of([*cli, "optimize", "--suspension", "bogus", "--road", "sine",
                             "--s", "0.15", "--out", "x"], env, tmp, args.repeats, 2)
        opt = [*cli, "optimize", "--suspension", "linear", "--road", "sine", "--s", "0.15",
               "--population", "20", "--generations", "30", "--fmu", fmu, "--workers", "2",
               "--out", str(tmp / "opt")]
        first_s, out = timed(opt, env, tmp)
        if out.returncode != 0:
            raise SystemExit(f"optimize failed: {out.stderr[-800:]}")
        rerun_s = median_of(opt, env, tmp, args.repeats, 0)
    print(f"source: {args.source or ROOT}")
    print(f"halftruck --help:                 {help_s:.3f} s (median of {args.repeats})")
    print(f"argument error (exit 2):          {error_s:.3f} s")
    print(f"optimize 20 x 30, 2 workers:      {first_s:.2f} s (first run)")
    print(f"rerun of the finished optimize:   {rerun_s:.3f} s = {100 * rerun_s / first_s:.1f} % "
          f"of the first run")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
