"""The FMU in a C host with no Python in the process: time of a 10-s sine run per physics path.

For each path (plain Python: the system python3 with no packages, ``PATH=/usr/bin:/bin``;
numba: this environment's Python with numpy and numba, through ``HALFTRUCK_PYTHON``) and each
stepping (1 ms communication steps, one 10-s step) it runs the C master ``--repeat`` times in
new processes and prints the median time of the run itself (fmi2DoStep calls, from the
master's monotonic clock) and of the whole process (start-up, instantiation, exit). Also the
FMU's size.

    python benchmarks/bench_hosts.py [--fmu models/HalfTruck.fmu] [--repeat 5]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fmu", type=Path, default=ROOT / "models" / "HalfTruck.fmu")
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    from halftruck.fmu import host_check as hc

    figures = {"fmu_size_kib": args.fmu.stat().st_size / 1024}
    with tempfile.TemporaryDirectory() as tmp:
        master, reason = hc.compile_master(Path(tmp))
        if master is None:
            print(f"no C master: {reason}")
            return 1
        unzip = hc.extract(args.fmu, Path(tmp) / "fmu")
        md = hc.read_description(unzip)
        paths = {"plain Python (system python3, no packages)": {"PATH": hc.CLEAN_PATH},
                 "numba (this environment's Python)": {"PATH": hc.CLEAN_PATH,
                                                       "HALFTRUCK_PYTHON": sys.executable}}
        for label, env in paths.items():
            for step_label, step in (("1 ms steps", 1e-3), ("one 10-s step", 10.0)):
                runs, walls, backend = [], [], None
                for _ in range(args.repeat):
                    t0 = time.perf_counter()
                    proc = hc.run_master(master, unzip, hc.master_commands(md, step=step),
                                         env=env)
                    walls.append(time.perf_counter() - t0)
                    out = hc.parse_master(proc.stdout)
                    if proc.returncode != 0 or out["seconds"] is None:
                        print(f"{label}, {step_label}: failed (status {proc.returncode}) "
                              f"{proc.stderr.strip()[-500:]}")
                        return 1
                    runs.append(out["seconds"])
                    backend = next((m for m in out["log"] if "physics backend" in m), backend)
                key = f"{label}, {step_label}"
                figures[key] = {"run_ms": statistics.median(runs) * 1e3,
                                "process_s": statistics.median(walls)}
                print(f"  {key:62s} run {figures[key]['run_ms']:8.1f} ms   whole process "
                      f"{figures[key]['process_s']:6.2f} s   ({backend.split(': ', 1)[-1]})")
    print(f"  FMU size: {figures['fmu_size_kib']:.0f} KiB; medians of {args.repeat} processes")
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
