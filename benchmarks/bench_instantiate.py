"""Memory per fmi2Instantiate / fmi2FreeInstance cycle of HalfTruck.fmu in one process.

A host that makes and frees instances (a co-simulation master restarting a slave, a test
suite) must not grow. The binary is loaded once; each cycle instantiates and frees one
instance through fmpy's ctypes wrappers. RSS is read from /proc after a warm-up, and the
figure is the median growth per cycle over several rounds, in bytes.

    python benchmarks/bench_instantiate.py [--fmu models/HalfTruck.fmu] [--cycles 2000]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def rss_bytes() -> int:
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fmu", type=Path, default=ROOT / "models" / "HalfTruck.fmu")
    ap.add_argument("--cycles", type=int, default=2000, help="cycles per round (2000)")
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args(argv)

    from fmpy import read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(args.fmu))
    with tempfile.TemporaryDirectory() as tmp:
        with zipfile.ZipFile(args.fmu) as z:
            z.extractall(tmp)
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=tmp,
                        modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bench")

        def cycle():
            fmu.instantiate(loggingOn=False)
            fmu.fmi2FreeInstance(fmu.component)

        for _ in range(200):  # warm-up: imports, allocator pools, first-time caches
            cycle()
        per_cycle = []
        for _ in range(args.rounds):
            before = rss_bytes()
            for _ in range(args.cycles):
                cycle()
            per_cycle.append((rss_bytes() - before) / args.cycles)
        fmu.freeLibrary()
    print(f"instantiate/free cycles: {args.rounds} rounds of {args.cycles}")
    print(f"RSS growth per cycle [bytes]: median {statistics.median(per_cycle):.0f} "
          f"(rounds: {', '.join(f'{v:.0f}' for v in per_cycle)})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
