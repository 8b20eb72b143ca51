"""The sweep's outputs: ``sweep.json``, study-style tables, Figs. 4/8 and ``report.md``.

Every number in the report comes from the sweep's own results and settings (its bounds, vehicle,
road, GA settings) or from :mod:`halftruck.model.study` when it is the study's; a sentence whose
premise does not hold for this run is left out.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from halftruck_phys.statics import cubic_spring_deflection

from halftruck.core.modes import MODE_TEXT, MODES
from halftruck.model.realizations import plus_minus
from halftruck.model.road_spec import road_slug
from halftruck.model.study import (STUDY_NL_VS_LIN, STUDY_PI, STUDY_S, STUDY_TABLE,
                                   STUDY_TABLE5_S005, STUDY_TABLE6_K_SF, STUDY_VS_INITIAL)
from halftruck.optim.ga import GASettings
from halftruck.optim.problem import SuspensionProblem
from halftruck.records.results import OptimizationResult
from halftruck.records.sweep import SweepRecord
from halftruck.standards.road_friendly import NOT_MEASURED, verdict_label, verdict_why
from halftruck.storage.files import atomic_write, read_json_file, save_figure, write_json
from halftruck.storage.tables import csv_text


def _pct_less(ref, new):
    if ref in (None, 0) or new is None:
        return None
    return 100.0 * (ref - new) / ref


def by_mode(results: list[OptimizationResult]) -> dict:
    """mode -> its results, in :data:`~halftruck.core.modes.MODES` order (modes present only)."""
    out = {m: [r for r in results if r.mode == m] for m in MODES}
    return {m: rs for m, rs in out.items() if rs}


def best_points(results: list[OptimizationResult]) -> dict:
    """(mode, suspension, road) -> the point of least road damage (the smallest s that
    reaches it)."""
    best: dict[tuple, OptimizationResult] = {}
    for key in {(r.mode, r.suspension, r.road) for r in results}:
        pts = [r for r in results if (r.mode, r.suspension, r.road) == key and r.feasible]
        if not pts:
            continue
        low = min(r.design.road_damage for r in pts)
        # Where the static limit is not active the optimum is flat in s: report the smallest s
        # that reaches it (within 1e-6), as the study reports the s of its minimum.
        best[key] = min((r for r in pts if r.design.road_damage <= low * (1 + 1e-6)),
                        key=lambda r: r.s)
    return best


def comparisons(results: list[OptimizationResult], initial: dict) -> dict:
    """Tables 7/11 (best design vs initial set-up) and Table 8 (nonlinear vs linear), per mode
    (``initial`` keyed ``mode/suspension/road``)."""
    best = best_points(results)
    vs_initial = []
    for (mode, susp, road), r in sorted(best.items()):
        init = initial.get(f"{mode}/{susp}/{road}", {})
        vs_initial.append({
            "mode": mode,
            "initial_static_deflection": init.get("static_deflection"),
            "suspension": susp, "road": road, "s": r.s, "params": r.design.params,
            "road_damage": r.design.road_damage, "ride_rms": r.design.ride_rms,
            "initial_road_damage": init.get("road_damage"),
            "initial_ride_rms": init.get("ride_rms"),
            "road_damage_less_pct": _pct_less(init.get("road_damage"), r.design.road_damage),
            "ride_better_pct": _pct_less(init.get("ride_rms"), r.design.ride_rms),
            "study": STUDY_VS_INITIAL.get((susp, road)),
        })
    nl_vs_lin = []
    for mode, road in sorted({(mode, road) for mode, _, road in best}):
        lin, nl = best.get((mode, "linear", road)), best.get((mode, "nonlinear", road))
        if lin and nl:
            nl_vs_lin.append({
                "mode": mode, "road": road, "linear_s": lin.s, "nonlinear_s": nl.s,
                "road_damage_less_pct": _pct_less(lin.design.road_damage, nl.design.road_damage),
                "ride_better_pct": _pct_less(lin.design.ride_rms, nl.design.ride_rms),
                "study": STUDY_NL_VS_LIN.get(road),
                "nonlinear_params": nl.design.params,
                "nonlinear_static_deflection": nl.design.static_deflection,
            })
    return {"vs_initial": vs_initial, "nonlinear_vs_linear": nl_vs_lin}


#: A difference in road damage within this many per cent is no difference: the GA's answers
#: are checked to be within 1 % of an independent global optimiser (``halftruck verify``).
SAME_PCT = 1.0


def _verdict(less_pct) -> str:
    """Does a '% less road damage' reproduce a reduction the study claims?"""
    if less_pct is None:
        return "-"
    if less_pct > SAME_PCT:
        return f"yes ({less_pct:.3g} % less)"
    if less_pct >= -SAME_PCT:
        return f"no: the same within {SAME_PCT:g} % ({less_pct:+.2g} %)"
    return f"no: reversed ({-less_pct:.3g} % more)"


def conclusions(comp: dict) -> list[dict]:
    """Which of the study's road-damage conclusions hold in each mode: one row per comparison
    with the study's figure and each mode's (None where the run has no such point)."""
    rows = []
    nl = {(c["mode"], c["road"]): c for c in comp["nonlinear_vs_linear"]}
    for road in sorted({road for _, road in nl}):
        study = STUDY_NL_VS_LIN.get(road)
        rows.append({"comparison": f"nonlinear vs linear optimum, {road} road",
                     "study_less_pct": study[0] if study else None,
                     **{f"{m}_less_pct": nl[(m, road)]["road_damage_less_pct"]
                        if (m, road) in nl else None for m in MODES}})
    vi = {(c["mode"], c["suspension"], c["road"]): c for c in comp["vs_initial"]}
    for susp, road in sorted({(susp, road) for _, susp, road in vi}):
        study = STUDY_VS_INITIAL.get((susp, road))
        rows.append({"comparison": f"{susp} optimum vs its initial set-up, {road} road",
                     "study_less_pct": study[0] if study else None,
                     **{f"{m}_less_pct": vi[(m, susp, road)]["road_damage_less_pct"]
                        if (m, susp, road) in vi else None for m in MODES}})
    for row in rows:
        row["holds_preloaded"] = _verdict(row["preloaded_less_pct"])
    return rows


def _pm(x: dict, scale=1.0, digits=4) -> str:
    """A mean with its 95 % half-width, scaled (:func:`halftruck.model.realizations.plus_minus`)."""
    return plus_minus(x, f".{digits}g", scale)


def _fmt(v, scale=1.0, digits=4):
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    return f"{v / scale:.{digits}g}"


def _table(results: list[OptimizationResult], mode: str, susp: str, road: str,
           verify: dict | None):
    """Header and rows (lists of strings) of one study-style table."""
    pts = sorted((r for r in results if (r.mode, r.suspension, r.road) == (mode, susp, road)),
                 key=lambda r: r.s)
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
        p = r.design.params if r.design is not None else {}
        if susp == "nonlinear":
            cells = [_fmt(p.get("k1"), 1e3), _fmt(p.get("k2"), 1e7), _fmt(p.get("k3"), 1e3),
                     _fmt(p.get("k4"), 1e7)]
        else:
            cells = [_fmt(p.get("k1"), 1e3), _fmt(p.get("k3"), 1e3)]
        cells += [_fmt(p.get("c_sf"), 1e3), _fmt(p.get("c_sr"), 1e3)]
        if r.feasible:
            ga_pi = _fmt(r.ga.design.road_damage, 1e13)
            ref_pi = _fmt(r.refinement.design.road_damage, 1e13) if r.refinement else "-"
            sd = r.design.static_deflection
            static = f"{_fmt(sd.get('front'), 1, 3)}/{_fmt(sd.get('rear'), 1, 3)}"
        else:
            ms = r.min_static_deflection or {}
            ga_pi, ref_pi = "infeasible", "-"
            static = (f"min {_fmt(ms.get('front'), 1, 3)}/{_fmt(ms.get('rear'), 1, 3)}"
                      if ms else "-")
        row = [f"{r.s:g}", *cells, ga_pi, ref_pi, static, _fmt(study.get(round(r.s, 4)), 1, 3)]
        if verify:
            v = verify.get(r.point_key, {})
            row += [_fmt(v.get("de_road_damage"), 1e13), _fmt(v.get("ga_gap_pct"), 1, 3),
                    _fmt(v.get("refined_gap_pct"), 1, 3)]
        body.append(row)
    return head, body


def write_outputs(out: Path, results: list[OptimizationResult], initial: dict,
                  verify: dict | None = None, standards: dict | None = None) -> None:
    """Tables (Markdown + CSV), Figs. 4/8, report.md per mode, and last sweep.json (the
    record comes after everything it describes, so a folder that has it is whole)."""
    from halftruck.reports.plots import sweep_convergence_figure, sweep_figure

    out = Path(out)
    comp = comparisons(results, initial)
    if standards is None:  # a re-write (verify) keeps the standards check of the run
        old = out / "sweep.json"
        standards = (SweepRecord.from_dict(read_json_file(old)).standards
                     if old.is_file() else None)
    md = ["# Optimised suspensions, laid out like the study's tables", ""]
    combos = sorted({(r.mode, r.suspension, r.road) for r in results},
                    key=lambda k: (MODES.index(k[0]), k[2], k[1] != "nonlinear"))
    for mode, susp, road in combos:
        head, body = _table(results, mode, susp, road, verify)
        atomic_write(out / f"table_{mode}_{susp}_{road_slug(road)}.csv", csv_text(head, body))
        n = STUDY_TABLE.get((susp, road))
        md += [f"## {mode.capitalize()} mode: {susp} suspension, {road} road"
               + (f" (study Table {n})" if n else ""), "",
               "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        md += ["| " + " | ".join(row) + " |" for row in body]
        md.append("")
    for mode, results_m in by_mode(results).items():
        md += _comparison_md(comp, results_m, mode)
    atomic_write(out / "tables.md", "\n".join(md) + "\n")
    for mode, road in sorted({(r.mode, r.road) for r in results}):
        save_figure(sweep_figure([r for r in results if r.mode == mode], road=road,
                                 mode=mode),
                    out / f"road_damage_vs_s_{mode}_{road_slug(road)}.png")
    for mode in by_mode(results):
        save_figure(sweep_convergence_figure(results, mode=mode), out / f"convergence_{mode}.png")
    atomic_write(out / "report.md", report_text(results, comp, verify, "\n".join(md))
                 + standards_md(results, standards))
    write_json(out / "sweep.json", SweepRecord(
        modes=list(by_mode(results)), points=results, initial_setup=initial, comparisons=comp,
        conclusions=conclusions(comp), verify=verify, standards=standards).to_dict())


def standards_md(results: list[OptimizationResult], standards: dict | None) -> str:
    """The report's section on the ISO 8608 class C road and the Annex II test."""
    if not standards:
        return ""
    iso = standards["iso"]
    lines = ["", "## The optima on an ISO 8608 class C road and in the EU road-friendly test", "",
             f"Each best design (and the study's initial set-up for comparison) on "
             f"{iso['road']} at {iso['speed_kmh']:g} km/h, every design over the same record "
             f"({_lead_in_text(iso)}), each figure pooled ± the "
             f"95 % confidence half-width over "
             f"{iso['realizations']} independent realisations of the road (the same for every "
             f"design; r.m.s. figures pooled by their mean squares), "
             f"same vehicle and mode as its optimisation; road stress is mean(P^4)/W^4 of the "
             f"load on the road P = W - F_w, DLC its standard deviation over the static load, "
             f"lift-off the time a tyre is off the road (preloaded mode) or pulls on it (paper "
             f"mode's linear tyre), a_w the ISO 2631-1 weighted r.m.s. The Annex II verdict is "
             f"the simulated test of Directive 96/53/EC (`halftruck road-friendly`, "
             f"docs/model.md), always at full load under gravity.",
             "", "| mode | suspension | optimised on | design | road damage [10^13 N^4] | "
             "road stress f / r | DLC f / r | lift-off f / r [%] | a_w [m/s^2] | Annex II | "
             "body f [Hz] | D [%] | D removed [%] |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    exact_rows = []
    for row in iso["rows"]:
        x = row["indices"]
        rf = row.get("road_friendly") or {}
        if x is None:
            lines.append(f"| {row['mode']} | {row['suspension']} | {row['road']} | "
                         f"{row['design']} | failed: {row['error']} |||||||||")
            continue
        if row.get("exact"):
            exact_rows.append(row)
        verdict = verdict_label(rf)
        lines.append(
            f"| {row['mode']} | {row['suspension']} | {row['road']} | {row['design']} | "
            f"{_pm(x['road_damage'], 1e13, 4)} | {_pm(x['road_stress_f'], 1, 5)} / "
            f"{_pm(x['road_stress_r'], 1, 5)} | {_pm(x['dlc_f'], 1, 4)} / {_pm(x['dlc_r'], 1, 4)}"
            f" | {_pm(x['liftoff_f'], 0.01, 3)} / {_pm(x['liftoff_r'], 0.01, 3)} | "
            f"{_pm(x['ride_rms_w'], 1, 4)} | {verdict} | {_fmt(rf.get('frequency_hz'), 1, 3)} | "
            f"{_fmt(rf.get('damping_mean'), 0.01, 3)} | {_fmt(rf.get('damping_removed'), 0.01, 3)} |")
    lines += _exact_md(exact_rows)
    verdicts = [r.road_friendly for r in results if r.road_friendly]
    passed = sum(v.get("passed") is True for v in verdicts)
    unmeasured = sum(verdict_label(v) == NOT_MEASURED for v in verdicts)
    lines += ["", f"Annex II over all {len(verdicts)} optimised designs of the sweep: {passed} "
              f"pass, {unmeasured} not measured (a figure no test could measure). Per point (frequency [Hz] / mean damping D [%] / D with dampers removed "
              f"[%]):", "", "| mode | suspension | road | s [m] | Annex II | f [Hz] | D [%] | "
              "D removed [%] | why |", "|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        v = r.road_friendly
        if not v:
            continue
        why = verdict_why(v) or ("-" if v.get("passed") else v.get("error", ""))
        if v.get("measurement"):
            why += f" (from {v['measurement']})"
        lines.append(f"| {r.mode} | {r.suspension} | {r.road} | {r.s:g} | {verdict_label(v)} | "
                     f"{_fmt(v.get('frequency_hz'), 1, 3)} | {_fmt(v.get('damping_mean'), 0.01, 3)}"
                     f" | {_fmt(v.get('damping_removed'), 0.01, 3)} | {why} |")
    return "\n".join(lines) + "\n"


def _lead_in_text(iso: dict) -> str:
    """The judging table's lead-in and record in words, with the plan's notes."""
    plan = iso.get("record")
    if not plan:
        return "none"
    text = (f"{plan['lead_in_m']:g} m of lead-in, {plan['time_constants']:.2g} decay times of "
            f"the slowest judged design's slowest linearised mode ({plan['decay_time_s']:.3g} "
            f"s), then {plan['length_m']:g} m analysed")
    return text + "".join(f"; {note}" for note in plan.get("notes", []))


def _exact_md(rows: list[dict]) -> list[str]:
    """The linear designs' pooled DLC and road damage beside their exact stationary values."""
    from halftruck.model.realizations import against_exact
    from halftruck.model.record_plan import RecordPlan
    from halftruck.reports.stationary import exact_table

    if not rows:
        return []
    out = ["", "The linear designs against their exact stationary figures (transfer matrix, "
           "`halftruck spectral`):", ""]
    for row in rows:
        out += [f"{row['mode']} {row['suspension']}, {row['design']} ({row['road']}):", "",
                *exact_table(row["indices"], row["exact"], RecordPlan.from_dict(row["record"])),
                ""]
    excluded = sum(not c["inside"] for row in rows
                   for c in against_exact(row["indices"], row["exact"]).values())
    out.append(f"{excluded} of the intervals exclude their exact value." if excluded else
               "Every interval contains its exact value.")
    return out


def _comparison_md(comp: dict, results: list[OptimizationResult], mode: str) -> list[str]:
    """The mode's comparisons with the initial set-up and of nonlinear vs linear."""
    vs_initial = [c for c in comp["vs_initial"] if c["mode"] == mode]
    md = [f"## {mode.capitalize()} mode: best design vs the initial set-up (study Tables 7 and "
          f"11)", ""]
    s_max = max(r.s for r in results)
    soft = sorted({c["suspension"] for c in vs_initial if c["initial_static_deflection"]
                   and max(c["initial_static_deflection"].values()) > s_max})
    if soft:
        md += [f"The initial set-up of the {' and the '.join(soft)} suspension is softer than "
               f"the largest s of this sweep ({s_max:g} m) allows (its static deflection is in "
               f"the last column but one), so on a road where soft springs pay, it can beat "
               f"every feasible optimum.", ""]
    md += ["| suspension | road | best s [m] | road damage [10^13 N^4] | initial [10^13 N^4] | "
           "road damage less [%] | ride better [%] | initial static f/r [m] | "
           "study: less / better [%] |",
           "|---|---|---|---|---|---|---|---|---|"]
    for c in vs_initial:
        study = c["study"]
        sd = c["initial_static_deflection"] or {}
        md.append(f"| {c['suspension']} | {c['road']} | {c['s']:g} | "
                  f"{_fmt(c['road_damage'], 1e13)} | {_fmt(c['initial_road_damage'], 1e13)} | "
                  f"{_fmt(c['road_damage_less_pct'], 1, 4)} | {_fmt(c['ride_better_pct'], 1, 4)}"
                  f" | {_fmt(sd.get('front'), 1, 3)}/{_fmt(sd.get('rear'), 1, 3)}"
                  f" | {f'{study[0]} / {study[1]}' if study else '-'} |")
    md += ["", f"## {mode.capitalize()} mode: nonlinear vs linear optimum (study Table 8)", "",
           "| road | linear s [m] | nonlinear s [m] | road damage less [%] | ride better [%] | "
           "study: less / better [%] |", "|---|---|---|---|---|---|"]
    for c in comp["nonlinear_vs_linear"]:
        if c["mode"] != mode:
            continue
        study = c["study"]
        md.append(f"| {c['road']} | {c['linear_s']:g} | {c['nonlinear_s']:g} | "
                  f"{_fmt(c['road_damage_less_pct'], 1, 4)} | {_fmt(c['ride_better_pct'], 1, 4)}"
                  f" | {f'{study[0]} / {study[1]}' if study else '-'} |")
    md.append("")
    return md


def conclusions_md(comp: dict, results: list[OptimizationResult]) -> list[str]:
    """The study's conclusions in each mode of this run: which hold for the loaded truck."""
    modes = by_mode(results)
    if len(modes) < 2:
        return []
    rows = conclusions(comp)
    md = ["## Which of the study's conclusions hold for the loaded truck", "",
          f"The study's model has no gravity (paper mode: {MODE_TEXT['paper']}). A real truck "
          f"sits at its static equilibrium ({MODE_TEXT['preloaded']}); this run optimised every "
          f"point in both modes with the same bounds, vehicle, roads and GA. A conclusion holds "
          f"when the loaded truck shows the study's reduction by more than {SAME_PCT:g} % (the "
          f"GA's answers are checked to be within 1 % of an independent optimiser by `halftruck "
          f"verify`).", "",
          "| comparison (road damage) | study: less [%] | paper mode: less [%] | "
          "preloaded mode: less [%] | holds for the loaded truck? |", "|---|---|---|---|---|"]
    for row in rows:
        md.append(f"| {row['comparison']} | {_fmt(row['study_less_pct'], 1, 4)} | "
                  f"{_fmt(row['paper_less_pct'], 1, 4)} | {_fmt(row['preloaded_less_pct'], 1, 4)}"
                  f" | {row['holds_preloaded']} |")
    md.append("")
    md += _cubic_spring_notes(comp)
    return md


def _cubic_spring_notes(comp: dict) -> list[str]:
    """Why a cubic spring loses its advantage under load, with the preloaded optima's figures."""
    notes = []
    for c in comp["nonlinear_vs_linear"]:
        if c["mode"] != "preloaded":
            continue
        paper = next((x for x in comp["nonlinear_vs_linear"]
                      if x["mode"] == "paper" and x["road"] == c["road"]), None)
        p, d0 = c["nonlinear_params"], c["nonlinear_static_deflection"]
        if not p or not d0:
            continue
        parts = []
        for axle, k_lin, k_cub in (("front", "k1", "k2"), ("rear", "k3", "k4")):
            d = d0[axle]
            secant = p[k_lin] + p[k_cub] * d**2  # W / d0
            tangent = p[k_lin] + 3.0 * p[k_cub] * d**2
            parts.append(f"{axle} d0 = {d * 1e3:.1f} mm, tangent stiffness {tangent / 1e3:.4g} "
                         f"kN/m against the {secant / 1e3:.4g} kN/m of a linear spring with the "
                         f"same d0")
        text = (f"- **{c['road']} road.** The loaded truck's nonlinear optimum "
                f"(k2 = {p['k2']:.4g} N/m^3, k4 = {p['k4']:.4g} N/m^3) has "
                + "; ".join(parts) + ". With the same static deflection d0 a cubic spring's "
                "tangent stiffness is W/d0 + 2 k' d0^2, never softer than the linear W/d0, so "
                "about the loaded point the cubic term can only stiffen the suspension")
        if paper and (paper["road_damage_less_pct"] or 0.0) > SAME_PCT:
            text += (f"; the paper-mode advantage ({paper['road_damage_less_pct']:.3g} % less "
                     f"road damage) comes from motion about the unloaded point, where a cubic "
                     f"spring has no stiffness and a loaded truck never sits")
        notes.append(text + ".")
    return notes + ([""] if notes else [])


def _problem(r: OptimizationResult) -> SuspensionProblem:
    return SuspensionProblem.from_description(r.problem)


def _settings_sentence(results: list[OptimizationResult]) -> str:
    """How the GA was set, from the runs' own resolved settings."""
    s = results[0].settings
    default = GASettings()
    same = all(s.get(k) == getattr(default, k) for k in
               ("population", "generations", "elitism", "stall_generations", "tolerance"))
    per_susp = {}
    for r in results:
        per_susp.setdefault(r.suspension, (r.settings["crossover"], r.settings["mutation"]))
    mix = "; ".join(f"{su}: crossover {c:g}, mutation {m:.3g} per gene"
                    for su, (c, m) in sorted(per_susp.items()))
    text = (f"the GA is pygad with a population of {s['population']}, at most "
            f"{s['generations']} generations, elite count {s['elitism']}, stall after "
            f"{s['stall_generations']} generations within {s['tolerance']:g} ({mix}; "
            f"{s['operators']} operators, seed {s['seed']})")
    if same and all(r.settings["crossover"] == (0.8 if r.suspension == "linear" else 0.9)
                    for r in results):
        text += ", the study's Table 2 settings"
    if s.get("refine"):
        text += ("; 'refined' is a COBYLA polish of the GA's best (like MATLAB ga's HybridFcn, "
                 f"at most {s['refine_evaluations']} simulations), reported separately")
    return text


def _run_sentence(results: list[OptimizationResult]) -> str:
    durations = sorted({(r.road, r.problem["duration"]) for r in results})
    gravity = {bool(r.problem["base_params"].get("gravity")) for r in results}
    mode = ("preloaded mode (gravity)" if gravity == {True} else
            "paper mode (no gravity)" if gravity == {False} else "paper and preloaded mode")
    runs = ", ".join(f"{d:g} s {road}" for road, d in durations)
    return f"Each fitness evaluation is a run of `HalfTruck.fmu` through fmpy ({runs}, {mode})"


def _static_notes(results: list[OptimizationResult]) -> list[str]:
    nonlinear = [r for r in results if r.suspension == "nonlinear"]
    if not nonlinear:
        return []
    prob = _problem(nonlinear[0])
    w_f, w_r = prob.loads
    stiff_f, stiff_r = prob.min_static_deflection()
    study_f = cubic_spring_deflection(STUDY_TABLE5_S005["k1"], STUDY_TABLE5_S005["k2"], w_f)
    study_r = cubic_spring_deflection(STUDY_TABLE5_S005["k3"], STUDY_TABLE5_S005["k4"], w_r)
    upper = dict(zip(prob.names, prob.xu))
    k1_hi, k2_hi = upper["k1"], upper["k2"]
    text = (f"- **Static deflection.** The static constraint uses the axle loads W_f = m_s g "
            f"a2/l = {w_f / 1e3:.1f} kN and W_r = m_s g a1/l = {w_r / 1e3:.1f} kN. With this "
            f"sweep's bounds (k1 <= {k1_hi / 1e3:g} kN/m, k2 <= {k2_hi:.3g} N/m^3, and alike "
            f"rear) the stiffest nonlinear springs still deflect {stiff_f:.4f} m (front) and "
            f"{stiff_r:.4f} m (rear), so s below that is infeasible for the nonlinear "
            f"suspension: we say so instead of returning a design. The study's Table 5 design "
            f"for s = 0.05 m deflects {study_f:.4f} m / {study_r:.4f} m under the same loads.")
    return [text]


def _physics_notes(results: list[OptimizationResult], comp: dict) -> list[str]:
    """Explanations that depend on the designs found, computed from them (per mode)."""
    modes = by_mode(results)
    notes = []
    for mode, results_m in modes.items():
        label = f" ({mode} mode)" if len(modes) > 1 else ""
        notes += _tuning_note(results_m, comp, mode, label)
    bump = [r for r in results if r.road == "bump" and r.feasible]
    if bump:
        p = bump[0].problem["base_params"]
        notes.append(
            f"- **The bump's size.** Our hump (H = {p['bump_height']:g} m, L = "
            f"{p['bump_length']:g} m at {p['V'] * 3.6:.0f} km/h, docs/model.md) is our reading of "
            f"a profile the study shows only as a figure; road damage grows with the fourth "
            f"power of the tyre force, so its absolute PI is not comparable with Tables 9/10, "
            f"only the trends are.")
    return notes


def _tuning_note(results: list[OptimizationResult], comp: dict, mode: str,
                 label: str) -> list[str]:
    """Why the linear suspension wins on the sine road, where it does (one mode's results)."""
    notes = []
    lin = [r for r in results if r.suspension == "linear" and r.road == "sine" and r.feasible]
    verdict = {c["road"]: c["road_damage_less_pct"] for c in comp["nonlinear_vs_linear"]
               if c["mode"] == mode}
    if lin and verdict.get("sine") is not None and verdict["sine"] < 0:
        best_r = min(lin, key=lambda r: r.design.road_damage)
        prob = _problem(best_r)
        p, d = prob.base_params, best_r.design.params
        w_f = math.sqrt(d["k1"] / p["m_uf"])
        w_r = math.sqrt(d["k3"] / p["m_ur"])
        low = dict(zip(prob.names, prob.xl))
        at_low = all(abs(d[c] - low[c]) <= 1e-3 * max(low[c], 1.0) for c in ("c_sf", "c_sr"))
        nl = [r for r in results if r.suspension == "nonlinear" and r.road == "sine"]
        nl_problem = _problem(nl[0]) if nl else None
        k_hi = dict(zip(nl_problem.names, nl_problem.xu)) if nl_problem else {}
        notes.append(
            f"- **A tuned absorber on the sine road{label}.** A single-frequency input rewards "
            f"tuning, "
            f"not softness: the best linear design puts each wheel's frequency on its suspension "
            f"spring, sqrt(k_sf/m_uf) = {w_f:.1f} rad/s and sqrt(k_sr/m_ur) = {w_r:.1f} rad/s, "
            f"near the road's {p['omega']:.1f} rad/s"
            + (", with the dampers at their lower bound," if at_low else ",")
            + " so the wheel absorbs the input and the tyre force falls."
            + (f" The nonlinear suspension cannot tune that far (k1 <= {k_hi['k1'] / 1e3:g}, "
               f"k3 <= {k_hi['k3'] / 1e3:g} kN/m by its bounds, and the cubic term "
               + ("adds little stiffness at millimetre amplitudes about the unloaded point),"
                  if mode == "paper" else "only stiffens the loaded point),")
               if k_hi else " The nonlinear suspension does not reach it,")
            + f" which is why it loses on the sine road ({-verdict['sine']:.0f} % more road "
            f"damage than the linear optimum). The study reports the opposite there.")
    return notes


def _noise_note() -> str:
    table5 = dict(zip(STUDY_S, STUDY_PI[("nonlinear", "sine")]))
    return (f"- **Noisy optimiser.** The study's PI jumps up and down with s (e.g. Table 5: "
            f"{table5[0.09]:g} at s = 0.09, {table5[0.11]:g} at 0.11) although a larger s only "
            f"enlarges the feasible set, so the true optimum can only fall (weakly) as s grows. "
            f"Its GA runs were far from converged; ours are checked against an independent "
            f"global optimiser by `halftruck verify`.")


def report_text(results: list[OptimizationResult], comp: dict, verify: dict | None,
                tables_md: str) -> str:
    n_feas = sum(r.feasible for r in results)
    lines = [
        "# Road-damage optimisation: our results beside the study's", "",
        f"{len(results)} optimisations ({n_feas} feasible). {_run_sentence(results)}; "
        f"{_settings_sentence(results)}. Road damage (PI) is the time-mean of F_tf^4 + rho "
        f"F_tr^4 in 10^13 N^4, the study's unit.", "",
        *conclusions_md(comp, results),
        "## How to read the differences", "",
        *_static_notes(results),
        f"- **The study's designs break its own bounds.** Table 6 reports k_sf = "
        f"{STUDY_TABLE6_K_SF / 1e3:g} kN/m (its eq. 14: >= 100 kN/m) and Table 10 designs partly "
        f"outside too; we keep every design inside the bounds (see docs/paper-deviations.md).",
        _noise_note(),
        "- **Road and model readings.** Rear sine flat until t_d, wheelbase a1 + a2, the hump "
        "profile (the study's is only a figure), and the wheel-equation sign corrections change "
        "the absolute numbers (docs/paper-deviations.md).",
        *_physics_notes(results, comp),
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
    for mode, road in sorted({(r.mode, r.road) for r in results},
                             key=lambda k: (MODES.index(k[0]), k[1])):
        lines += [f"![{mode} mode, {road}](road_damage_vs_s_{mode}_{road_slug(road)}.png)", ""]
    lines.append(tables_md)
    return "\n".join(lines) + "\n"
