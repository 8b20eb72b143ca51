"""The co-simulation's coupling error: HalfTruck.fmu on Road.fmu against HalfTruck.fmu alone on
its internal road, per host, communication step and input scheme.

For each road (the study's Table 4 set-up on the bump, the sine and an ISO 8608 class C road at
50 km/h; with --controller also the ground-hook system), each communication step (1, 2, 5,
10 ms), with held inputs and with input derivatives, and each host (the project's Python
master, its C master, libcosim: Jacobi; libcosim takes no derivatives) it prints the relative
error of road damage, front DLC and the weighted r.m.s. acceleration, the largest over the
compared indices (halftruck.cosim.hosts.COMPARED), and the wall time of the run.

    python benchmarks/bench_coupling.py [--roads bump,sine,iso:C] [--controller] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

STEPS = (1e-3, 2e-3, 5e-3, 10e-3)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--roads", default="bump,sine,iso:C")
    parser.add_argument("--controller", action="store_true",
                        help="also the ground-hook system (G_gnd = 5000 N s/m per axle)")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    from halftruck.cosim import hosts
    from halftruck.cosim.master import CosimSettings
    from halftruck.cosim.ssp import write_ssp
    from halftruck.cosim.system import truck_system
    from halftruck.fmu.build import build_components
    from halftruck.model.road_spec import parse_road

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        fmus = build_components({n: Path(tmp) / f"{n}.fmu"
                                 for n in ("HalfTruck", "Road", "Controller")}, quiet=True)
        systems = []
        for text in args.roads.split(","):
            spec = parse_road(text)
            stop = 20.0 if spec.kind == "iso" else spec.duration
            systems.append((text, truck_system(dict(spec.params)), stop))
            if args.controller:
                systems.append((f"{text}+ground-hook", truck_system(
                    dict(spec.params), controller={"G_gnd_f": 5000.0, "G_gnd_r": 5000.0}),
                    stop))
        print(f"{'system':22s} {'host':9s} {'step':>6s} {'inputs':9s} {'road dmg':>9s} "
              f"{'DLC f':>9s} {'a_w rms':>9s} {'largest':>9s} {'time':>7s}")
        for label, system, stop in systems:
            ref = hosts.internal_reference(system, fmus["HalfTruck"], stop)
            ssp = write_ssp(system, {n: fmus[n] for n in system.elements},
                            Path(tmp) / f"{len(rows)}.ssp", stop)
            for step in STEPS:
                for derivatives in (False, True):
                    for host in hosts.HOSTS:
                        if host == "libcosim" and derivatives:
                            continue
                        settings = CosimSettings(stop=stop, step=step, derivatives=derivatives)
                        t0 = time.perf_counter()
                        result = hosts.run_in_host(host, system, fmus, settings, ssp=ssp,
                                                   record=("y_s",))
                        seconds = time.perf_counter() - t0
                        err = hosts.coupling_error(result.indices, ref)
                        worst = max(err.values(), key=abs)
                        rows.append({"system": label, "host": host, "step": step,
                                     "derivatives": derivatives, "errors": err,
                                     "largest": worst, "seconds": seconds})
                        print(f"{label:22s} {host:9s} {step * 1e3:5.0f}ms "
                              f"{'derivs' if derivatives else 'held':9s} "
                              f"{err['road_damage'] * 100:+8.3f}% {err['dlc_f'] * 100:+8.3f}% "
                              f"{err['ride_rms_w'] * 100:+8.3f}% {worst * 100:+8.3f}% "
                              f"{seconds:6.2f}s", flush=True)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
