"""What a front's folder shows: ``front.csv``, pairwise front plots, the hypervolume history
and ``report.md``. Functions here compute text and figures from a
:class:`~halftruck.records.front.ParetoResult`; :func:`write_outputs` is the one that writes files.
Every number in the report comes from the result it is given.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from halftruck.core.modes import mode_of
from halftruck.optim.front import best_within
from halftruck.optim.objectives import OBJECTIVES
from halftruck.optim.problem import limit_text
from halftruck.standards.road_friendly import NOT_MEASURED, verdict_label
from halftruck.storage.files import atomic_write, save_figure
from halftruck.storage.tables import csv_text

#: Relaxations of one objective above its minimum that the trade-off table prices.
RELAXATIONS = (0.05, 0.10, 0.50, 1.00)


def _fmt(v) -> str:
    return "" if v is None else f"{v:.6g}"


def front_csv(result) -> str:
    """One row per front design: design variables and the six suspension parameters (SI),
    objectives, constraint values, static deflections, the linearised Annex II verdict."""
    if not result.front:
        return csv_text(["index"], [])
    names = list(result.problem["bounds"])
    params = list(result.front[0].design.params)
    cons = list(result.front[0].design.constraints)
    objs = result.objectives
    head = (["index", "knee"] + [f"x_{n}" for n in names] + params + objs + cons
            + ["static_front_m", "static_rear_m", "rf_passed", "rf_outcome", "rf_frequency_hz",
               "rf_damping", "rf_damping_removed"])
    rows = []
    for i, p in enumerate(result.front):
        d, rf = p.design, p.road_friendly
        row = ([str(i), "1" if i == result.knee else "0"] + [_fmt(v) for v in d.x]
               + [_fmt(d.params[k]) for k in params] + [_fmt(p.objectives[o]) for o in objs]
               + [_fmt(d.constraints[c]) for c in cons]
               + [_fmt(d.static_deflection["front"]), _fmt(d.static_deflection["rear"]),
                  str(bool(rf["passed"])).lower(), verdict_label(rf), _fmt(rf["frequency_hz"]),
                  _fmt(rf["damping"]),
                  _fmt(rf["damping_removed"])])
        rows.append(row)
    return csv_text(head, rows)


def pair_figure(result, a: str, b: str) -> Figure:
    """The front in objectives ``a`` (x) and ``b`` (y), knee and single-objective optimum marked."""
    fig = Figure(figsize=(6.4, 4.8))
    ax = fig.add_subplot()
    v = result.values()
    ia, ib = result.objectives.index(a), result.objectives.index(b)
    if len(v):
        order = np.argsort(v[:, ia])
        ax.plot(v[order, ia], v[order, ib], ".", color="tab:blue", ms=5,
                label=f"front ({len(v)} designs)")
        if result.knee is not None:
            ax.plot(v[result.knee, ia], v[result.knee, ib], "*", color="tab:red", ms=14,
                    label="knee")
    single = result.single_objective or {}
    if single.get("objectives"):
        so = single["objectives"]
        ax.plot(so[a], so[b], "x", color="k", ms=10, mew=2,
                label="single-objective optimum (road damage)")
    for name, axis in ((a, "x"), (b, "y")):
        if OBJECTIVES[name].log:
            getattr(ax, f"set_{axis}scale")("log")
    ax.set_xlabel(OBJECTIVES[a].axis_label())
    ax.set_ylabel(OBJECTIVES[b].axis_label())
    base = result.problem
    limit = "no s" if base["s"] is None else f"s = {base['s']:g} m"
    ax.set_title(f"{base['suspension']} suspension, {base['road']} road, {limit}")  # short
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def hypervolume_figure(result) -> Figure:
    fig = Figure(figsize=(6.4, 3.6))
    ax = fig.add_subplot()
    gens = [h["generation"] for h in result.history if h["hypervolume"] is not None]
    hv = [h["hypervolume"] for h in result.history if h["hypervolume"] is not None]
    ax.plot(gens, hv, "-", color="tab:green")
    ax.set_xlabel("generation")
    ax.set_ylabel("hypervolume (normalised)")
    ax.set_title("hypervolume of the front so far")
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return fig


def tradeoffs(result) -> list[dict]:
    """For each ordered pair of objectives (budget, target) and each relaxation r of
    :data:`RELAXATIONS`: the best target on the front with the budget at most (1 + r) times
    its minimum, against the target at the budget's minimum."""
    v = result.values()
    out = []
    if len(v) < 2:
        return out
    objs = result.objectives
    for (i, a), (j, b) in itertools.permutations(enumerate(objs), 2):
        at_min = int(np.argmin(v[:, i]))
        for r in RELAXATIONS:
            k = best_within(v, i, v[at_min, i] * (1.0 + r), j)
            out.append({"budget": a, "relaxation": r, "target": b,
                        "target_at_budget_min": float(v[at_min, j]),
                        "target_best": float(v[k, j]),
                        "improvement_pct": 100.0 * (v[at_min, j] - v[k, j]) / v[at_min, j],
                        "design": k})
    return out


def _design_row(label: str, objectives: dict, objs: list, minima: dict, rf) -> str:
    cells = [f"{objectives[o]:.4g} ({100 * (objectives[o] / minima[o] - 1):+.1f} %)"
             for o in objs]
    return f"| {label} | " + " | ".join(cells) + f" | {rf} |"


def _rf_text(verdict) -> str:
    if not verdict:
        return "--"
    if verdict.get("passed") is None:
        return f"no verdict ({verdict.get('error', verdict.get('note', ''))})"
    f, d = verdict.get("frequency_hz"), verdict.get("damping_mean")
    return (f"{verdict_label(verdict)}: "
            + (f"{f:.2f} Hz" if f is not None else "frequency not measured") + ", "
            + (f"D {100 * d:.1f} %" if d is not None else "D not measured")
            + (f" (from {verdict['measurement']})" if verdict.get("measurement") else ""))


def report(result, verify: dict | None = None) -> str:
    """``report.md`` of a front (and of its ``verify-front`` check when given)."""
    p = result.problem
    objs = result.objectives
    s = result.settings
    lines = [f"# Pareto front: {', '.join(objs)}", "",
             f"{p['suspension'].capitalize()} suspension, road `{p['road']}`, "
             f"{limit_text(p['s'])}, travel <= {p['travel_limit']:g} m"
             + (", Annex II conditions (linearised)" if p.get("road_friendly") else "")
             + f", {p['duration']:g} s at {p['base_params']['V'] * 3.6:.4g} km/h, "
             f"{mode_of(p['base_params'])} mode"
             + (f", every design on the same {p['realizations']} realisations of the road "
                f"(its objectives their means)" if p.get("realizations", 1) > 1 else "")
             + ".", "",
             f"{s['algorithm'].upper()} (pymoo, constraint domination), population "
             f"{s['population']}, seed {s['seed']}: {result.message}; "
             f"{result.evaluations} simulations in {result.wall_time_s:.1f} s.", ""]
    if not result.front:
        return "\n".join(lines + ["No feasible design was found: there is no front.", ""])
    v = result.values()
    minima = {o: float(v[:, j].min()) for j, o in enumerate(objs)}
    lines += ["## The front's corners and its knee", "",
              "Each cell: the value, and how far it is above that objective's minimum on the "
              "front. Annex II: the simulated road-friendly test (step, pull-down, drop).", "",
              "| design | " + " | ".join(OBJECTIVES[o].axis_label() for o in objs)
              + " | Annex II |", "|---" * (len(objs) + 2) + "|"]
    for name, i in result.extremes.items():
        lines.append(_design_row(f"min {name}", result.front[i].objectives, objs, minima,
                                 _rf_text(result.annex.get(f"min {name}"))))
    if result.knee is not None:
        lines.append(_design_row("**knee**", result.front[result.knee].objectives, objs,
                                 minima, _rf_text(result.annex.get("knee"))))
    single = result.single_objective or {}
    if single.get("objectives"):
        lines.append(_design_row("single-objective optimum", single["objectives"], objs,
                                 minima, _rf_text(result.annex.get("single-objective"))))
    lines += ["", "The knee is the front design farthest below the plane (line, for two "
              "objectives) through the designs that minimise each objective, after scaling "
              "each objective to [0, 1] over the front (road damage and road stress on a log "
              "scale): there, improving any objective costs the most of the others.", ""]
    if single.get("front_gap_pct") is not None:
        gap = single["front_gap_pct"]
        lines += [f"The single-objective road-damage optimum of the same problem (pygad GA + "
                  f"COBYLA, as `halftruck optimize`) has road damage "
                  f"{single['objectives']['road_damage']:.6g} N^4; the front's lowest is "
                  f"{minima['road_damage']:.6g} N^4, {gap:+.2f} % from it"
                  + (" (within 1 %)." if abs(gap) <= 1.0 else "."), ""]
    elif single.get("objectives"):
        lines += [f"The single-objective road-damage optimum of the same problem (pygad GA + "
                  f"COBYLA, as `halftruck optimize`; road damage "
                  f"{single['design']['road_damage']:.6g} N^4) is marked; road damage is not "
                  f"an objective of this front, so the table shows where that design stands in "
                  f"the front's objectives.", ""]
    elif single.get("message"):
        lines += [f"Single-objective optimum: {single['message']}.", ""]
    kp = result.front[result.knee].design.params if result.knee is not None else None
    if kp:
        lines += ["Knee design [SI]: " + ", ".join(f"{k} = {v:.6g}" for k, v in kp.items())
                  + ".", ""]
    lines += ["## What a little more of one buys in the others", "",
              "| if this may be | above its minimum by | then the best | is | "
              "instead of | better by |", "|---|---|---|---|---|---|"]
    priced = tradeoffs(result)
    for t in priced:
        lines.append(f"| {t['budget']} | {100 * t['relaxation']:.0f} % | {t['target']} | "
                     f"{t['target_best']:.4g} | {t['target_at_budget_min']:.4g} | "
                     f"{t['improvement_pct']:.1f} % |")
    first = [t for t in priced if t["budget"] == objs[0] and t["relaxation"] == 0.10]
    if first:
        lines += ["", "In words: " + "; ".join(
            f"{100 * t['relaxation']:.0f} % more {OBJECTIVES[objs[0]].label} than the minimum "
            f"buys {t['improvement_pct']:.0f} % less {OBJECTIVES[t['target']].label}"
            for t in first) + "."]
    passed = sum(bool(pt.road_friendly["passed"]) for pt in result.front)
    unmeasured = sum(verdict_label(pt.road_friendly) == NOT_MEASURED for pt in result.front)
    lines += ["", "## Road-friendliness along the front", "",
              f"{passed} of {len(result.front)} front designs meet Directive 96/53/EC Annex II "
              f"by the linearised model (body frequency, damping and damping with the dampers "
              f"removed; `front.csv` columns `rf_*`); {unmeasured} are damped so much that the "
              f"Annex's test would see no second compression peak (not measured, not a pass).",
              ""]
    hv = [h for h in result.history if h["hypervolume"] is not None]
    if hv:
        lines += ["## Convergence", "",
                  f"Hypervolume (normalised, reference point 1.1) {hv[0]['hypervolume']:.4f} at "
                  f"generation {hv[0]['generation']}, {hv[-1]['hypervolume']:.4f} at generation "
                  f"{hv[-1]['generation']} (`hypervolume.png`); front of {len(result.front)} "
                  f"designs from an archive of every feasible design evaluated.", ""]
    if verify:
        lines += verify_markdown(verify)
    lines += ["## Files", "", "`front.json` (the record), `front.csv`, "
              + ", ".join(f"`{n}`" for n in figure_names(result))
              + ", `hypervolume.png`, `single_objective/` (the road-damage optimum's run)", ""]
    return "\n".join(lines)


def figure_names(result) -> list[str]:
    return [f"front_{a}_{b}.png" for a, b in itertools.combinations(result.objectives, 2)]


def write_outputs(out_dir: Path, result, verify: dict | None = None) -> None:
    """``front.csv``, the pairwise plots, ``hypervolume.png`` and ``report.md`` into ``out_dir``
    (``front.json`` is the run folder's to write)."""
    out_dir = Path(out_dir)
    atomic_write(out_dir / "front.csv", front_csv(result))
    for (a, b), name in zip(itertools.combinations(result.objectives, 2), figure_names(result)):
        save_figure(pair_figure(result, a, b), out_dir / name)
    save_figure(hypervolume_figure(result), out_dir / "hypervolume.png")
    atomic_write(out_dir / "report.md", report(result, verify))


def eps_text(eps: dict) -> str:
    return ", ".join(f"{o} <= {v:.4g}" for o, v in eps.items())


def verify_markdown(verify: dict) -> list[str]:
    """The report section of a ``verify-front`` record."""
    names = verify["objectives"]
    compared = [r for r in verify["levels"] if r["compared"]]
    lines = ["## Independent check (epsilon-constraint, differential evolution)", "",
             f"At {len(verify['levels'])} levels, scipy's differential evolution (population "
             f"{verify['settings']['popsize']} per variable, {verify['settings']['maxiter']} "
             f"generations, seed {verify['settings']['seed']}, then COBYLA) minimised "
             f"{names[0]} with {', '.join(names[1:])} bounded by a front design's values: "
             f"{verify['simulations']} simulations. Epsilon: how far the best DE point lies "
             f"beyond the front (<= 0: the front has a design as good or better); more than "
             f"{verify['tolerance_pct']:g} % fails the front.", "",
             "| level | front " + names[0] + " | DE " + names[0] + " | front vs DE | epsilon "
             "| verdict |", "|---|---|---|---|---|---|"]
    for r in verify["levels"]:
        level = eps_text(r["bounds"])
        if not r["compared"]:
            lines.append(f"| {level} | {r['front_objectives'][names[0]]:.5g} | -- | -- | -- | "
                         f"{r['note']} |")
            continue
        lines.append(f"| {level} | {r['front_objectives'][names[0]]:.5g} | "
                     f"{r['de_objectives'][names[0]]:.5g} | {r['first_objective_gap_pct']:+.3f} % "
                     f"| {r['epsilon_pct']:+.3f} % | {'ok' if r['passed'] else 'fails'} |")
    verdict = ("passes" if verify["passed"] else "fails")
    largest = verify["largest_epsilon_pct"]
    lines += ["", f"The front {verdict} the check: {len(compared)} of {len(verify['levels'])} "
              f"levels compared" + (f", largest epsilon {largest:+.3f} %." if compared else
                                    "."), ""]
    return lines
