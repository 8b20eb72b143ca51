"""What the linear twin buys: cost and precision of the random-road studies with it (the default)
and without it (``--plain``: plain means, every run from rest), in one run.

* ``runs``: one FmuRunner run of 200 s at 80 km/h (preloaded, the linear Table 3 truck): the
  sine road, ISO class C on a road already driven, with and without the twin, on a new seed,
  and the twin alone over 200 s (a stationary start's virtual lead-in). Interleaved medians.
* ``simulate``: Table 4's cubic springs with 5 kN s/m dampers, no tyre damping, ISO C at
  80 km/h, the defaults (128 realisations), with and without the twin.
* ``speeds``: ``speeds --setup table3 --set c_tf=0 --set c_tr=0 --road iso:C --speed
  60,80,100`` with and without the twin.
* ``optimize``: ``optimize --suspension linear --road iso:C --s 0.15 --speed 80`` with the
  twin, without it and on the sine road; ``optimize-nonlinear`` the same with ``--suspension
  nonlinear``.

Prints per command its wall time, the driving its runs simulated (full model and twin alone
apart), the DLC and road-damage half-widths and, where one exists, how the figure stands
against the exact stationary value.

    python benchmarks/bench_twin.py [--fmu models/HalfTruck.fmu] [--workers 2]
        [--only runs,simulate,speeds,optimize,optimize-nonlinear]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))

NONLINEAR_5K = ["--set", "k1=66824.4", "--set", "k2=3098210", "--set", "k3=66824.4",
                "--set", "k4=2098120", "--set", "c_sf=5000", "--set", "c_sr=5000",
                "--set", "c_tf=0", "--set", "c_tr=0"]
SIMULATE = ["simulate", *NONLINEAR_5K, "--road", "iso:C", "--speed", "80"]
SPEEDS = ["speeds", "--setup", "table3", "--set", "c_tf=0", "--set", "c_tr=0", "--road",
          "iso:C", "--speed", "60,80,100"]
OPTIMIZE = ["optimize", "--suspension", "linear", "--road", "iso:C", "--s", "0.15",
            "--speed", "80"]


def commands(out: Path) -> dict[str, list[str]]:
    return {
        "simulate": [*SIMULATE, "--out", str(out / "simulate")],
        "simulate-plain": [*SIMULATE, "--plain", "--out", str(out / "simulate_plain")],
        "speeds": [*SPEEDS, "--out", str(out / "speeds")],
        "speeds-plain": [*SPEEDS, "--plain", "--out", str(out / "speeds_plain")],
        "optimize": [*OPTIMIZE, "--out", str(out / "optimize")],
        "optimize-plain": [*OPTIMIZE, "--plain", "--out", str(out / "optimize_plain")],
        "optimize-sine": ["optimize", "--suspension", "linear", "--road", "sine", "--s", "0.15",
                          "--out", str(out / "optimize_sine")],
        "optimize-nonlinear": [*OPTIMIZE[:2], "nonlinear", *OPTIMIZE[3:], "--out",
                               str(out / "optimize_nonlinear")],
    }


def per_run(fmu: Path, repeat: int = 15) -> dict:
    """Median seconds of one 200-s run at 80 km/h per case, interleaved within two groups: the
    roads already driven (their step plans cached), then new seeds (which would evict them)."""
    from halftruck.fmu.runner import FmuRunner
    from halftruck_phys.parameters import TABLE3_LINEAR

    v = 80 / 3.6
    base = {**TABLE3_LINEAR, "V": v, "gravity": True}
    iso = {**base, "road": 4, "iso_class": 3, "road_seed": 1}
    seeds = iter(range(1000, 100000))
    groups = [{
        "sine": lambda: base | {"road": 1},
        "iso": lambda: iso,
        "iso+twin": lambda: iso | {"twin": True},
        "twin alone": lambda: iso | {"lead_in": 200 * v, "twin_lead_in": 200 * v},
    }, {
        "iso new seed": lambda: iso | {"road_seed": next(seeds)},
        "iso new seed+twin": lambda: iso | {"road_seed": next(seeds), "twin": True},
    }]
    times = {}
    with FmuRunner(fmu) as runner:
        for cases in groups:
            for make in cases.values():
                runner.run(make(), 200.0)
            found = {name: [] for name in cases}
            for _ in range(repeat):
                for name, make in cases.items():
                    params = make()
                    t0 = time.perf_counter()
                    runner.run(params, 200.0)
                    found[name].append(time.perf_counter() - t0)
            times.update({name: statistics.median(ts) for name, ts in found.items()})
    return times


def timed_simulate(cmd: list[str], fmu: Path) -> dict | None:
    """``python -m halftruck simulate ...`` (one process, no executor): its wall time."""
    import subprocess

    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "halftruck", *cmd, "--fmu", str(fmu)],
                          capture_output=True, text=True, cwd=ROOT)
    if proc.returncode != 0:
        print(f"simulate: exit {proc.returncode}: {proc.stderr.strip()[-500:]}")
        return None
    wall = time.perf_counter() - t0
    return {"command_wall_s": wall, "simulation_s": math.nan}


def figures_of(name: str, folder: Path) -> dict:
    """Half-widths [%] of the DLC and road damage, and against-exact, of a command's folder."""
    def half(x):
        if not x or x.get("ci95") is None:
            return None
        return 50.0 * (x["ci95"][1] - x["ci95"][0]) / x["mean"]

    from halftruck.model.realizations import inside as contains

    out = {}
    if name.startswith("simulate"):
        rec = json.loads((folder / "indices.json").read_text())
        ind = rec["indices"]
        plan = rec["record"]
        out = {"dlc_f_half_pct": half(ind["dlc_f"]), "dlc_r_half_pct": half(ind["dlc_r"]),
               "road_damage_half_pct": half(ind["road_damage"]),
               "dlc_f": ind["dlc_f"]["mean"], "variance_reduction_dlc_f":
               ind["dlc_f"].get("variance_reduction"),
               "full_model_m": plan["realizations"] * (plan["lead_in_m"] - plan.get(
                   "twin_lead_in_m", 0.0) + plan["length_m"]),
               "twin_alone_m": plan["realizations"] * plan.get("twin_lead_in_m", 0.0)}
    elif name.startswith("speeds"):
        rec = json.loads((folder / "speeds.json").read_text())
        out = {"full_model_m": 0.0, "twin_alone_m": 0.0, "full_model_s": 0.0,
               "twin_alone_s": 0.0, "dlc_half_pct": [], "all_inside_exact": True}
        for p in rec["points"]:
            plan = p["record"]
            k, speed = plan["realizations"], p["speed_kmh"] / 3.6
            full = k * (plan["lead_in_m"] - plan.get("twin_lead_in_m", 0.0) + plan["length_m"])
            twin = k * plan.get("twin_lead_in_m", 0.0)
            out["full_model_m"] += full
            out["twin_alone_m"] += twin
            out["full_model_s"] += full / speed  # seconds of driving: each at its own speed
            out["twin_alone_s"] += twin / speed
            for n in ("dlc_f", "dlc_r"):
                out["dlc_half_pct"].append(half(p[n]))
                out["all_inside_exact"] &= contains(p[n], p["exact"][n])
    elif name.startswith("optimize"):
        rec = json.loads((folder / "result.json").read_text())
        out = {"road_damage": rec["road_damage"], "road_damage_ci95": rec.get("road_damage_ci95"),
               "training_road_damage": (rec.get("training") or {}).get("road_damage"),
               "x": rec["x"]}
        if rec.get("road_damage_ci95"):
            lo, hi = rec["road_damage_ci95"]
            out["road_damage_half_pct"] = 50.0 * (hi - lo) / rec["road_damage"]
    return out


def main() -> int:
    from bench_studies import timed_commands

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fmu", type=Path, default=ROOT / "models" / "HalfTruck.fmu")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--only", default="runs,simulate,speeds,optimize,optimize-nonlinear")
    args = parser.parse_args()
    wanted = args.only.split(",")
    figures = {"load_average_before": os.getloadavg()}
    if "runs" in wanted:
        runs = per_run(args.fmu)
        figures["runs"] = runs
        for name, t in runs.items():
            print(f"run {name:18s} {1000 * t:6.1f} ms  ({t / runs['sine']:.2f} x sine)",
                  flush=True)
    names = []
    for group in wanted:
        if group == "optimize":
            names += ["optimize", "optimize-plain", "optimize-sine"]
        elif group in ("simulate", "speeds"):
            names += [group, f"{group}-plain"]
        elif group == "optimize-nonlinear":
            names.append(group)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        cmds = commands(out)
        pool = {n: c for n, c in cmds.items() if not n.startswith("simulate")}
        timed_all = [(n, timed_simulate(cmds[n], args.fmu)) for n in names
                     if n.startswith("simulate")]
        if any(t is None for _, t in timed_all):
            return 1
        timed_all += list(timed_commands(pool, names, args.fmu, args.workers))
        for name, timed in timed_all:
            found = figures_of(name, out / name.replace("-", "_"))
            timed.update(found)
            figures[name] = timed
            print(f"{name:19s} command {timed['command_wall_s']:7.1f} s; simulations "
                  f"{timed['simulation_s']:8.1f} s; {json.dumps(found)}", flush=True)
        for a, b in (("optimize", "optimize-sine"), ("optimize", "optimize-plain"),
                     ("speeds", "speeds-plain"), ("simulate", "simulate-plain")):
            if a in figures and b in figures:
                ratio = figures[a]["command_wall_s"] / figures[b]["command_wall_s"]
                figures[f"{a}_over_{b}"] = ratio
                print(f"{a} / {b}: {ratio:.2f} x the wall time", flush=True)
        if "optimize" in figures or "optimize-nonlinear" in figures:
            from halftruck.core.modes import with_mode
            from halftruck.optim.problem import SuspensionProblem
            from halftruck.optim.stationary import exact_optimum, stationary_road_damage

            problem = SuspensionProblem("linear", "iso:C", 0.15,
                                        base_params=with_mode({"V": 80 / 3.6}, None))
            best = exact_optimum(problem)["road_damage"]
            figures["exact_optimum_road_damage"] = best
            for name in ("optimize", "optimize-plain", "optimize-nonlinear"):
                if name in figures:
                    rec = json.loads((out / name.replace("-", "_") / "result.json").read_text())
                    own = SuspensionProblem.from_description(rec["problem"])
                    exact = stationary_road_damage(own, rec["x"]) if own.suspension == \
                        "linear" else None
                    figures[name]["exact_of_design"] = exact
                    print(f"{name}: top-level road damage {rec['road_damage']:.5g} N^4 "
                          f"({100 * (rec['road_damage'] / best - 1):+.2f} % of the exact "
                          f"optimum {best:.5g})"
                          + (f"; the design's exact {exact:.5g} "
                             f"({100 * (exact / best - 1):+.2f} %)" if exact else ""),
                          flush=True)
    figures["load_average_after"] = os.getloadavg()
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
