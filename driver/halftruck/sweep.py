"""The study's s-sweep: optimise every (suspension, road, s), tabulate, compare, verify.

Outputs in the sweep folder:

* ``points/<suspension>_<road>_s<s>/`` -- each point's ``result.json`` and convergence plot
  (a finished point is never recomputed; an interrupted one resumes from its checkpoint);
* ``sweep.json`` -- the list of point results;
* ``tables.md`` and ``table_<suspension>_<road>.csv`` -- laid out like the study's Tables 5/6
  (sine) and 9/10 (bump);
* ``road_damage_vs_s_<road>.png`` -- the study's Figs. 4/8;
* ``report.md`` -- our numbers beside the study's, the comparisons of Tables 7, 8, 11, and
  (after ``halftruck verify``) the GA's gap to an independent global optimiser.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from halftruck_phys.parameters import TABLE3_LINEAR, TABLE4_NONLINEAR

from .optimize import GASettings, OptimizationResult, check_output_dir, optimize
from .problem import SuspensionProblem
from .records import write_json

STUDY_S = (0.05, 0.07, 0.09, 0.11, 0.13, 0.15, 0.17, 0.19, 0.21, 0.23)
#: The study's road-damage PI [10^13 N^4] per s in STUDY_S (Tables 5, 6, 9, 10).
STUDY_PI = {
    ("nonlinear", "sine"): (2.17, 2.72, 2.85, 2.29, 2.57, 2.34, 2.52, 2.35, 2.29, 1.76),
    ("linear", "sine"): (4.91, 6.68, 6.07, 4.97, 4.23, 4.94, 4.92, 5.02, 4.00, 6.09),
    ("nonlinear", "bump"): (1.97, 1.97, 1.93, 1.94, 1.93, 1.96, 1.88, 1.90, 1.89, 1.91),
    ("linear", "bump"): (2.18, 2.12, 2.10, 2.05, 2.08, 2.02, 2.23, 2.13, 2.19, 2.16),
}
STUDY_TABLE = {("nonlinear", "sine"): 5, ("linear", "sine"): 6, ("nonlinear", "bump"): 9,
               ("linear", "bump"): 10}
#: The study's comparisons: % less road damage, % better ride comfort.
STUDY_VS_INITIAL = {  # Tables 7 (sine) and 11 (bump)
    ("nonlinear", "sine"): (82.98, 1.96), ("linear", "sine"): (77.32, 15.67),
    ("nonlinear", "bump"): (18.96, 28.07), ("linear", "bump"): (13.67, 16.11),
}
STUDY_NL_VS_LIN = {"sine": (69.87, 3.59)}  # Table 8
INITIAL_SETUP = {"linear": TABLE3_LINEAR, "nonlinear": TABLE4_NONLINEAR}
SUSPENSION_KEYS = ("k1", "k2", "k3", "k4", "c_sf", "c_sr")


def parse_s_grid(text: str) -> list[float]:
    """``"0.05:0.23:0.02"`` (inclusive start:stop:step) or ``"0.05,0.1"`` -> list of s [m]."""
    text = text.strip()
    try:
        if ":" in text:
            start, stop, step = (float(v) for v in text.split(":"))
            if not step > 0:
                raise ValueError
            n = int(math.floor((stop - start) / step + 1e-9)) + 1
            values = [round(start + i * step, 10) for i in range(max(n, 0))]
        else:
            values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ValueError(f"--s {text!r}: expected START:STOP:STEP (step > 0) or a comma list "
                         f"of values in m") from None
    if not values:
        raise ValueError(f"--s {text!r} gives no value")
    for v in values:
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"--s value {v!r} must be a static deflection > 0 m")
    return values


def point_dir(root: Path, suspension: str, road: str, s: float) -> Path:
    return Path(root) / "points" / f"{suspension}_{road}_s{s:.4f}"


def run_sweep(out: Path, executor, *, suspensions, roads, s_values, settings: GASettings,
              bounds: dict | None = None, base_params: dict | None = None, log=print,
              progress=None) -> list[dict]:
    """Optimise every point (skipping finished ones) and write the sweep outputs."""
    out = Path(out)
    problems = [SuspensionProblem(su, ro, s, bounds=(bounds or {}).get(su),
                                  base_params=base_params)
                for su in suspensions for ro in roads for s in s_values]
    from . import interrupt

    rows = []
    for i, problem in enumerate(problems, 1):
        interrupt.check()
        pdir = point_dir(out, problem.suspension, problem.road, problem.s)
        done = check_output_dir(pdir, problem, settings)
        if done is not None:
            log(f"[{i}/{len(problems)}] {problem.suspension}/{problem.road}/s={problem.s:g}: "
                f"finished earlier, kept")
            result = done
        else:
            log(f"[{i}/{len(problems)}] {problem.suspension}/{problem.road}/s={problem.s:g}")
            result = optimize(problem, executor, settings, out_dir=pdir, log=log,
                              progress=progress)
        rows.append(_row(result))
    initial = initial_setups(executor, sorted({r["road"] for r in rows}),
                             sorted({r["suspension"] for r in rows}), base_params)
    # Finished points never change, so an earlier verification still applies to them.
    verify_path = out / "verify.json"
    verify = json.loads(verify_path.read_text()) if verify_path.exists() else None
    write_outputs(out, rows, initial, verify=verify)
    return rows


def _row(result: OptimizationResult) -> dict:
    d = result.to_dict()
    d["best_road_damage"] = result.best_road_damage()
    best = result.best_params()
    d["best_params"] = best
    d["best_ride_rms"] = (result.refined["ride_rms"] if result.refined and
                          result.refined.get("accepted") else result.ride_rms)
    d.pop("history", None)
    return d


def initial_setups(executor, roads, suspensions, base_params=None) -> dict:
    """Road damage and ride of the study's initial set-ups (Tables 3, 4) on each road."""
    from halftruck_phys.parameters import defaults

    from .problem import DURATION, ROAD_CODE

    out = {}
    for road in roads:
        for susp in suspensions:
            # Only the suspension comes from Table 3/4: vehicle, tyres and road stay those of
            # the optimisation, so that the comparison isolates the suspension design.
            setup = {k: INITIAL_SETUP[susp][k] for k in SUSPENSION_KEYS}
            params = {**defaults(), **(base_params or {}), **setup, "road": ROAD_CODE[road]}
            (indices, error), = executor.map_runs([params], DURATION[road])
            out[f"{susp}/{road}"] = {"road_damage": indices["road_damage"] if indices else None,
                                     "ride_rms": indices["ride_rms"] if indices else None,
                                     "error": error}
    return out


def _pct_less(ref, new):
    if ref in (None, 0) or new is None:
        return None
    return 100.0 * (ref - new) / ref


def comparisons(rows: list[dict], initial: dict) -> dict:
    """Tables 7/11 (best design vs initial set-up) and Table 8 (nonlinear vs linear)."""
    best = {}
    for key in {(r["suspension"], r["road"]) for r in rows}:
        pts = [r for r in rows if (r["suspension"], r["road"]) == key and r["feasible"]
               and r["best_road_damage"] is not None]
        if not pts:
            continue
        low = min(r["best_road_damage"] for r in pts)
        # Where the static limit is not active the optimum is flat in s: report the smallest s
        # that reaches it (within 1e-6), as the study reports the s of its minimum.
        best[key] = min((r for r in pts if r["best_road_damage"] <= low * (1 + 1e-6)),
                        key=lambda r: r["s"])
    vs_initial = []
    for (susp, road), r in sorted(best.items()):
        init = initial.get(f"{susp}/{road}", {})
        setup = SuspensionProblem(susp, road, 1.0)
        d_f, d_r = setup.static_deflections(
            [INITIAL_SETUP[susp][k] for k in (("k1", "k3", "c_sf", "c_sr") if susp == "linear"
                                              else SUSPENSION_KEYS)])
        vs_initial.append({
            "initial_static_deflection": {"front": d_f, "rear": d_r},
            "suspension": susp, "road": road, "s": r["s"], "params": r["best_params"],
            "road_damage": r["best_road_damage"], "ride_rms": r["best_ride_rms"],
            "initial_road_damage": init.get("road_damage"),
            "initial_ride_rms": init.get("ride_rms"),
            "road_damage_less_pct": _pct_less(init.get("road_damage"), r["best_road_damage"]),
            "ride_better_pct": _pct_less(init.get("ride_rms"), r["best_ride_rms"]),
            "study": STUDY_VS_INITIAL.get((susp, road)),
        })
    nl_vs_lin = []
    for road in sorted({road for _, road in best}):
        lin, nl = best.get(("linear", road)), best.get(("nonlinear", road))
        if lin and nl:
            nl_vs_lin.append({
                "road": road, "linear_s": lin["s"], "nonlinear_s": nl["s"],
                "road_damage_less_pct": _pct_less(lin["best_road_damage"],
                                                  nl["best_road_damage"]),
                "ride_better_pct": _pct_less(lin["best_ride_rms"], nl["best_ride_rms"]),
                "study": STUDY_NL_VS_LIN.get(road),
            })
    return {"vs_initial": vs_initial, "nonlinear_vs_linear": nl_vs_lin}


def _fmt(v, scale=1.0, digits=4):
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    return f"{v / scale:.{digits}g}"


def _table(rows: list[dict], susp: str, road: str, verify: dict | None):
    """Header and rows (lists of strings) of one study-style table."""
    pts = sorted((r for r in rows if r["suspension"] == susp and r["road"] == road),
                 key=lambda r: r["s"])
    study = dict(zip(STUDY_S, STUDY_PI.get((susp, road), ())))
    if susp == "nonlinear":
        head = ["s [m]", "k1 [kN/m]", "k2 [10^4 kN/m^3]", "k3 [kN/m]", "k4 [10^4 kN/m^3]",
                "c_sf [kN s/m]", "c_sr [kN s/m]"]
    else:
        head = ["s [m]", "k_sf [kN/m]", "k_sr [kN/m]", "c_sf [kN s/m]", "c_sr [kN s/m]"]
    head += ["PI GA [10^13 N^4]", "PI refined [10^13 N^4]", "static f/r [m]",
             "PI study [10^13 N^4]"]
    if verify:
        head += ["PI DE [10^13 N^4]", "GA gap to DE [%]", "GA+refine gap [%]"]
    body = []
    for r in pts:
        p = r.get("best_params") or {}
        if susp == "nonlinear":
            cells = [_fmt(p.get("k1"), 1e3), _fmt(p.get("k2"), 1e7), _fmt(p.get("k3"), 1e3),
                     _fmt(p.get("k4"), 1e7)]
        else:
            cells = [_fmt(p.get("k1"), 1e3), _fmt(p.get("k3"), 1e3)]
        cells += [_fmt(p.get("c_sf"), 1e3), _fmt(p.get("c_sr"), 1e3)]
        refined = r.get("refined") or {}
        sd = r.get("static_deflection") or {}
        if r["feasible"]:
            ga_pi = _fmt(r["road_damage"], 1e13)
            ref_pi = _fmt(refined.get("road_damage"), 1e13) if refined else "-"
            static = f"{_fmt(sd.get('front'), 1, 3)}/{_fmt(sd.get('rear'), 1, 3)}"
        else:
            ms = r.get("min_static_deflection") or {}
            ga_pi, ref_pi = "infeasible", "-"
            static = (f"min {_fmt(ms.get('front'), 1, 3)}/{_fmt(ms.get('rear'), 1, 3)}"
                      if ms else "-")
        row = [f"{r['s']:g}", *cells, ga_pi, ref_pi, static,
               _fmt(study.get(round(r["s"], 4)), 1, 3)]
        if verify:
            v = verify.get(f"{susp}/{road}/{r['s']:.4f}", {})
            row += [_fmt(v.get("de_road_damage"), 1e13), _fmt(v.get("ga_gap_pct"), 1, 3),
                    _fmt(v.get("refined_gap_pct"), 1, 3)]
        body.append(row)
    return head, body


def write_outputs(out: Path, rows: list[dict], initial: dict, verify: dict | None = None):
    """sweep.json, tables (Markdown + CSV), Figs. 4/8 and report.md."""
    from .plots import sweep_figure

    out = Path(out)
    comp = comparisons(rows, initial)
    write_json(out / "sweep.json", {"points": rows, "initial_setup": initial,
                                    "comparisons": comp, "verify": verify})
    md = ["# Optimised suspensions, laid out like the study's tables", ""]
    combos = sorted({(r["suspension"], r["road"]) for r in rows},
                    key=lambda k: (k[1], k[0] != "nonlinear"))
    for susp, road in combos:
        head, body = _table(rows, susp, road, verify)
        with open(out / f"table_{susp}_{road}.csv", "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(head)
            w.writerows(body)
        n = STUDY_TABLE.get((susp, road))
        md += [f"## {susp.capitalize()} suspension, {road} road"
               + (f" (study Table {n})" if n else ""), "",
               "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        md += ["| " + " | ".join(row) + " |" for row in body]
        md.append("")
    md += _comparison_md(comp)
    (out / "tables.md").write_text("\n".join(md) + "\n")
    for road in sorted({r["road"] for r in rows}):
        fig = sweep_figure(rows, road=road)
        fig.savefig(out / f"road_damage_vs_s_{road}.png", dpi=110)
        import matplotlib.pyplot as plt

        plt.close(fig)
    (out / "report.md").write_text(_report(rows, comp, verify, "\n".join(md)))


def _comparison_md(comp: dict) -> list[str]:
    md = ["## Best design vs the initial set-up (study Tables 7 and 11)", "",
          "The initial set-up's springs are far softer than any static limit of the sweep "
          "allows (its static deflection is in the last column but one), so on a road where "
          "soft springs pay, it can beat every feasible optimum.", "",
          "| suspension | road | best s [m] | road damage [10^13 N^4] | initial [10^13 N^4] | "
          "road damage less [%] | ride better [%] | initial static f/r [m] | "
          "study: less / better [%] |",
          "|---|---|---|---|---|---|---|---|---|"]
    for c in comp["vs_initial"]:
        study = c["study"]
        md.append(f"| {c['suspension']} | {c['road']} | {c['s']:g} | "
                  f"{_fmt(c['road_damage'], 1e13)} | {_fmt(c['initial_road_damage'], 1e13)} | "
                  f"{_fmt(c['road_damage_less_pct'], 1, 4)} | {_fmt(c['ride_better_pct'], 1, 4)}"
                  f" | {_fmt(c['initial_static_deflection']['front'], 1, 3)}/"
                  f"{_fmt(c['initial_static_deflection']['rear'], 1, 3)}"
                  f" | {f'{study[0]} / {study[1]}' if study else '-'} |")
    md += ["", "## Nonlinear vs linear optimum (study Table 8)", "",
           "| road | linear s [m] | nonlinear s [m] | road damage less [%] | ride better [%] | "
           "study: less / better [%] |", "|---|---|---|---|---|---|"]
    for c in comp["nonlinear_vs_linear"]:
        study = c["study"]
        md.append(f"| {c['road']} | {c['linear_s']:g} | {c['nonlinear_s']:g} | "
                  f"{_fmt(c['road_damage_less_pct'], 1, 4)} | {_fmt(c['ride_better_pct'], 1, 4)}"
                  f" | {f'{study[0]} / {study[1]}' if study else '-'} |")
    md.append("")
    return md


def _static_facts() -> dict:
    """Numbers the report quotes, computed rather than typed in."""
    from halftruck_phys.statics import cubic_spring_deflection

    stiffest = SuspensionProblem("nonlinear", "sine", 1.0).min_static_deflection()
    w_f, w_r = SuspensionProblem("nonlinear", "sine", 1.0).loads
    # The study's Table 5 design at s = 0.05 m (k in kN/m, k2 and k4 in 10^4 kN/m^3)
    study_f = cubic_spring_deflection(361.08e3, 5.25e7, w_f)
    study_r = cubic_spring_deflection(198.56e3, 2.70e7, w_r)
    return {"w_f": w_f, "w_r": w_r, "stiff_f": stiffest[0], "stiff_r": stiffest[1],
            "study_f": study_f, "study_r": study_r}


def _physics_notes(rows, comp) -> list[str]:
    """Explanations that depend on the designs found, computed from them."""
    from halftruck_phys.parameters import defaults

    p = defaults()
    notes = []
    lin = [r for r in rows if r["suspension"] == "linear" and r["road"] == "sine"
           and r["feasible"]]
    verdict = {c["road"]: c["road_damage_less_pct"] for c in comp["nonlinear_vs_linear"]}
    if lin and verdict.get("sine") is not None and verdict["sine"] < 0:
        best = min(lin, key=lambda r: r["best_road_damage"])["best_params"]
        w_f = math.sqrt(best["k1"] / p["m_uf"])
        w_r = math.sqrt(best["k3"] / p["m_ur"])
        notes.append(
            f"- **A tuned absorber on the sine road.** A single-frequency input rewards tuning, "
            f"not softness: the best linear design puts each wheel's frequency on its suspension "
            f"spring, sqrt(k_sf/m_uf) = {w_f:.1f} rad/s and sqrt(k_sr/m_ur) = {w_r:.1f} rad/s, "
            f"near the road's {p['omega']:.1f} rad/s, with the dampers at their lower bound, so "
            f"the wheel absorbs the input and the tyre force falls. The nonlinear suspension "
            f"cannot tune that far (k1, k3 <= 500 kN/m by eq. 14, and the cubic term adds little "
            f"stiffness at millimetre amplitudes), which is why it loses on the sine road "
            f"({-verdict['sine']:.0f} % more road damage than the linear optimum). The study "
            f"reports the opposite there.")
    bump = [r for r in rows if r["road"] == "bump" and r["feasible"]]
    if bump:
        notes.append(
            f"- **The bump's size.** Our hump (H = {p['bump_height']:g} m, L = "
            f"{p['bump_length']:g} m at {p['V'] * 3.6:.0f} km/h, docs/model.md) is our reading of "
            f"a profile the study shows only as a figure; road damage grows with the fourth "
            f"power of the tyre force, so its absolute PI is not comparable with Tables 9/10, "
            f"only the trends are.")
    return notes


def _report(rows, comp, verify, tables_md: str) -> str:
    n_feas = sum(r["feasible"] for r in rows)
    f = _static_facts()
    lines = [
        "# Road-damage optimisation: our results beside the study's", "",
        f"{len(rows)} optimisations ({n_feas} feasible). Each fitness evaluation is a run of "
        "`HalfTruck.fmu` through fmpy (10 s sine, 5 s bump, paper mode unless the parameters "
        "say otherwise); the GA is pygad with the study's Table 2 settings; 'refined' is a "
        "COBYLA polish of the GA's best (like MATLAB ga's HybridFcn), reported separately. "
        "Road damage (PI) is the time-mean of F_tf^4 + rho F_tr^4 in 10^13 N^4, the study's "
        "unit.", "",
        "## How to read the differences", "",
        f"- **Static deflection.** The static constraint uses the axle loads W_f = m_s g a2/l = "
        f"{f['w_f'] / 1e3:.1f} kN and W_r = m_s g a1/l = {f['w_r'] / 1e3:.1f} kN. With the "
        f"eq. 14 bounds the stiffest nonlinear springs still deflect {f['stiff_f']:.4f} m "
        f"(front) and {f['stiff_r']:.4f} m (rear), so s below that is infeasible for the "
        f"nonlinear suspension: we say so instead of returning a design. The study's Table 5 "
        f"design for s = 0.05 m deflects {f['study_f']:.4f} m / {f['study_r']:.4f} m by the "
        f"same formula.",
        "- **The study's designs break its own bounds.** Table 6 reports k_sf = 2.0 kN/m (eq. 14:"
        " >= 100 kN/m) and Table 10 designs partly outside too; we keep every design inside the "
        "bounds (see docs/paper-deviations.md).",
        "- **Noisy optimiser.** The study's PI jumps up and down with s (e.g. Table 5: 2.85 at "
        "s = 0.09, 2.29 at 0.11) although a larger s only enlarges the feasible set, so the "
        "true optimum can only fall (weakly) as s grows. Its GA runs were far from converged; "
        "ours are checked against an independent global optimiser by `halftruck verify`.",
        "- **Road and model readings.** Rear sine flat until t_d, wheelbase a1 + a2 (not 2.987 m)"
        ", the hump profile (the study's is only a figure), and the wheel-equation sign "
        "corrections change the absolute numbers (docs/paper-deviations.md).",
        *_physics_notes(rows, comp),
        "- **Where s stops mattering.** When the static constraint is not active at the optimum "
        "(the optimal springs are stiffer than s demands), the optimum is the same for every "
        "larger s; a flat stretch in the curve is that, not a failure.",
        "",
    ]
    if verify:
        gaps = [v["refined_gap_pct"] for v in verify.values()
                if v.get("refined_gap_pct") is not None]
        ga_gaps = [v["ga_gap_pct"] for v in verify.values() if v.get("ga_gap_pct") is not None]
        if gaps:
            lines += ["## Verification against differential evolution", "",
                      f"Gap of the GA to scipy's differential_evolution (same objective and "
                      f"constraints, larger budget, polished the same way): pure GA median "
                      f"{np.median(ga_gaps):.3g} %, max {max(ga_gaps):.3g} %; GA + refinement "
                      f"median {np.median(gaps):.3g} %, max {max(gaps):.3g} % over "
                      f"{len(gaps)} points (goal: within 1 %). A negative gap means the GA "
                      f"found the better design.", ""]
    for road in sorted({r["road"] for r in rows}):
        lines += [f"![{road}](road_damage_vs_s_{road}.png)", ""]
    lines.append(tables_md)
    return "\n".join(lines) + "\n"
