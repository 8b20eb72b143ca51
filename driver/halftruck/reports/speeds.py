"""What a speed study's folder shows: ``speeds.json``, ``speeds.csv``, ``speeds.png`` and
``report.md``; every number from the study's record
(:class:`~halftruck.records.speeds.SpeedStudy`)."""

from __future__ import annotations

import math

from pathlib import Path

from matplotlib.figure import Figure

from halftruck_phys.comfort import evaluation_method

from halftruck.core.modes import mode_of
from halftruck.model.realizations import (against_exact, estimator_sentence, plus_minus,
                                          separated)
from halftruck.model.record_plan import RecordPlan
from halftruck.reports.stationary import excluded_lines
from halftruck.records.suspension import suspension_text
from halftruck.storage.files import atomic_write, ensure_output_dir, save_figure, write_json
from halftruck.storage.tables import csv_text

#: Quantities drawn against speed: index name -> (axis label, scale).
PLOTTED = {"road_damage": ("road damage [10^13 N^4]", 1e-13),
           "road_stress_r": ("rear road-stress factor mean(P^4)/W^4, P = W - F_w [-]", 1.0),
           "dlc_r": ("rear DLC [-]", 1.0),
           "ride_rms_w": ("ISO 2631-1 weighted r.m.s. a_w [m/s^2]", 1.0)}
#: Columns of the table, after road and speed.
COLUMNS = ("road_damage", "road_stress_f", "road_stress_r", "dlc_f", "dlc_r", "liftoff_f",
           "liftoff_r", "ride_rms_w", "vdv_w", "mtvv", "crest_factor_w", "max_defl_f",
           "max_defl_r")


def speeds_csv(study) -> str:
    """One row per point: each index's mean and 95 % interval bounds."""
    rows = []
    for p in study.points:
        values = []
        for c in COLUMNS:
            x = (p.indices or {}).get(c)
            ci = (x or {}).get("ci95") or ("", "")
            values += ["" if x is None else f"{x['mean']:.8g}",
                       *(v if v == "" else f"{v:.8g}" for v in ci)]
        k = next(iter(p.indices.values()))["realizations"] if p.indices else ""
        rows.append([p.road, f"{p.speed_kmh:g}", k, *values, p.error])
    return csv_text(["road", "speed_kmh", "realizations",
                     *[f"{c}{part}" for c in COLUMNS for part in ("", "_ci95_lo", "_ci95_hi")],
                     "error"], rows)


def speeds_table_markdown(study) -> str:
    lines = ["| road | speed [km/h] | lead-in + record [m] | road damage [10^13 N^4] | "
             "road stress r | DLC f | DLC r | lift-off f / r [%] | a_w [m/s^2] | "
             "VDV [m/s^1.75] | MTVV [m/s^2] | ISO 2631-1 method |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for p in study.points:
        record = f"{p.lead_in_m:g} + {p.record_s * p.speed_kmh / 3.6:.4g}"
        if p.indices is None:
            lines.append(f"| {p.road} | {p.speed_kmh:g} | {record} | failed: {p.error} "
                         f"|||||||||")
            continue
        x = p.indices
        method = evaluation_method(p.mean("crest_factor_w"), p.mean("ride_rms_w"),
                                   p.mean("mtvv"), p.mean("vdv_w"),
                                   p.record_s)["method"]
        pm = plus_minus
        lines.append(f"| {p.road} | {p.speed_kmh:g} | {record} | "
                     f"{pm(x['road_damage'], '.4g', 1e13)} | "
                     f"{pm(x['road_stress_r'], '.4f')} | {pm(x['dlc_f'], '.4f')} | "
                     f"{pm(x['dlc_r'], '.4f')} | {100 * p.mean('liftoff_f'):.3g} / "
                     f"{100 * p.mean('liftoff_r'):.3g} | {pm(x['ride_rms_w'], '.4g')} | "
                     f"{p.mean('vdv_w'):.4g} | {p.mean('mtvv'):.4g} | {method} |")
    return "\n".join(lines) + "\n"


def exact_table_markdown(study) -> list[str]:
    """Markdown: at each point of a linear design on an ISO road, the pooled DLC and road
    damage beside their exact stationary values, and a line per interval that excludes one."""
    rows, flagged = [], []
    for p in study.points:
        comparison = against_exact(p.indices, p.exact) if p.indices else {}
        if not comparison:
            continue
        cells = []
        for name, fmt, scale in (("dlc_f", ".4f", 1.0), ("dlc_r", ".4f", 1.0),
                                 ("road_damage", ".4g", 1e13)):
            c = comparison[name]
            cells.append(f"{plus_minus(p.indices[name], fmt, scale)} / "
                         f"{format(c['exact'] / scale, fmt)} ({100 * c['relative']:+.1f} %"
                         f"{'' if c['inside'] else ', **outside**'})")
        rows.append(f"| {p.road} | {p.speed_kmh:g} | " + " | ".join(cells) + " |")
        plan = RecordPlan.from_dict(p.plan) if p.plan else None
        flagged += excluded_lines(comparison, p.indices, plan,
                                  where=f"{p.road} at {p.speed_kmh:g} km/h, ")
    if not rows:
        return []
    lines = ["", "## Simulated against exact (linear design)", "",
             "Each pooled figure (± its 95 % half-width) / its exact stationary value from the "
             "transfer matrix (`halftruck spectral`) and their difference.", "",
             "| road | speed [km/h] | DLC f | DLC r | road damage [10^13 N^4] |",
             "|---|---|---|---|---|", *rows]
    if flagged:
        lines += ["", *[f"- **{line}**" for line in flagged]]
    else:
        lines += ["", f"Every interval contains its exact value ({len(rows)} points)."]
    return lines


def plan_warnings(study) -> list[str]:
    """One line per point whose given lead-in leaves its figures biased by more than their
    statistical error (:meth:`~halftruck.model.record_plan.RecordPlan.warning`)."""
    out = []
    for p in study.points:
        warning = RecordPlan.from_dict(p.plan).warning() if p.plan else ""
        if warning:
            out.append(f"{p.road} at {p.speed_kmh:g} km/h: {warning}")
    return out


def speeds_figure(study) -> Figure:
    """Road damage, rear road-stress factor, rear DLC and a_w against speed, per road: the
    mean with its 95 % band, and the exact stationary curve where there is one."""
    fig = Figure(figsize=(10, 7), layout="constrained")
    axes = fig.subplots(2, 2, sharex=True).ravel()
    for ax, (name, (label, scale)) in zip(axes, PLOTTED.items()):
        for road in study.roads:
            pts = [p for p in study.points if p.road == road and p.indices is not None]
            v = [p.speed_kmh for p in pts]
            line, = ax.plot(v, [p.mean(name) * scale for p in pts], "o-", ms=3,
                            label=road)
            if pts and pts[0].indices[name]["ci95"] is not None:
                ax.fill_between(v, [p.indices[name]["ci95"][0] * scale for p in pts],
                                [p.indices[name]["ci95"][1] * scale for p in pts],
                                color=line.get_color(), alpha=0.2, lw=0)
            exact = [(p.speed_kmh, p.exact[name]) for p in pts
                     if p.exact and name in p.exact]
            if exact:
                ax.plot([e[0] for e in exact], [e[1] * scale for e in exact], "--",
                        color=line.get_color(), lw=1, label=f"{road} exact (linear)")
        ax.set_ylabel(label, fontsize=8)
        ax.grid(True, alpha=0.3)
    for ax in axes[2:]:
        ax.set_xlabel("speed [km/h]")
    axes[0].legend(fontsize=7)
    return fig


def _ranking(pts: list, name: str, worst: bool, what: str, label: str,
             fmt: str) -> str:
    """``what`` at the speed with the highest (``worst``) or lowest mean of ``name``, or that no
    speed stands out where its interval overlaps another's (``label`` and ``fmt`` show the
    figure)."""
    pick = (max if worst else min)(pts, key=lambda p: p.mean(name))
    rivals = [p for p in pts if p is not pick and not separated(p.indices[name],
                                                                  pick.indices[name])]
    x = pick.indices[name]
    figure = f"{label} {format(x['mean'], fmt)}"
    if x["ci95"]:
        figure += (f", 95 % interval {format(x['ci95'][0], fmt)} to "
                   f"{format(x['ci95'][1], fmt)}")
    if not rivals:
        return f"{what} at {pick.speed_kmh:g} km/h ({figure})"
    return (f"{what}: no speed stands out; the {'highest' if worst else 'lowest'} mean, at "
            f"{pick.speed_kmh:g} km/h ({figure}), is not significantly "
            f"{'higher' if worst else 'lower'} than at "
            f"{', '.join(f'{p.speed_kmh:g}' for p in rivals)} km/h (the 95 % intervals "
            f"overlap)")


def report(study) -> str:
    """``report.md`` of a speed study; every number from the study."""
    k = study.realizations
    random_roads = any(p.indices and next(iter(p.indices.values()))["ci95"] is not None
                       for p in study.points)
    planned = [p for p in study.points if p.plan]
    lines = ["# Speed and road study", "",
             f"Design: {suspension_text(study.params)} (SI); "
             f"{mode_of(study.params)} mode. Roads: "
             f"{', '.join(study.roads)}; speeds {', '.join(f'{v:g}' for v in study.speeds_kmh)} "
             f"km/h; each run "
             + (f"analysed over {study.duration_s:g} s" if study.duration_s else
                f"analysed over {study.length_m:g} m of road" if study.length_m else
                "over the lead-in and record of its point (table)") +
             (f"; {k} independent realisations of each random road (seeds "
              f"{int(study.params['road_seed'])}-{int(study.params['road_seed']) + k - 1}, the "
              f"same at every speed), figures pooled (r.m.s. figures from their mean squares) "
              f"± the 95 % confidence half-width" if random_roads else "") +
             f"; {sum(p.indices is not None for p in study.points)} points in "
             f"{study.wall_time_s:.1f} s.", ""]
    def decay(point) -> float:  # JSON has no inf: None is a mode that does not decay
        value = point.plan.get("decay_time_s")
        return math.inf if value is None else float(value)

    undecaying = [p for p in planned if not math.isfinite(decay(p))]
    if undecaying:
        lines += [f"On the random roads every run drives the lead-in given, "
                  f"{undecaying[0].plan['lead_in_m']:g} m, before its analysed record: the design "
                  f"has a mode that does not decay (no damping), so no decay time plans the "
                  f"lead-in and the figures need not be stationary ones (`docs/model.md`).", ""]
    elif planned:
        slowest = max(planned, key=decay)
        lines += [f"On the random roads every run drives a lead-in before its analysed record: "
                  f"{slowest.plan['time_constants']:.2g} times the slowest decay time of the "
                  f"design's linearised modes ({slowest.plan['decay_time_s']:.3g} s, "
                  f"{slowest.plan['mode_hz']:.3g} Hz at {100 * slowest.plan['damping_ratio']:.2g} "
                  f"% damping) at {slowest.speed_kmh:g} km/h"
                  + (f", of which the linear twin drives the first "
                     f"{slowest.plan['twin_lead_in_m']:g} m alone and hands its state over (a "
                     f"stationary start)" if slowest.plan.get("twin_lead_in_m") else "")
                  + ("; the design is its own linear twin, so its figures are exact and the "
                     "record only checks that no tyre leaves the road" if slowest.plan.get("linear")
                     else ", and the record is long enough for the pooled DLC's planned "
                     "standard error "
                     + ", ".join(f"{100 * p.plan['relative_error']:.2g} %" for p in planned
                                 if p.plan.get("relative_error") is not None))
                  + " (`docs/model.md`).", ""]
        sentence = estimator_sentence(next((p.indices for p in planned if p.indices), None))
        if sentence:
            lines += [sentence, ""]
    for road in study.roads:
        pts = [p for p in study.points if p.road == road and p.indices is not None]
        if not pts:
            continue
        lines.append(f"- {road}: " + _ranking(pts, "road_stress_r", True,
                                              "the rear wheel loads the road most",
                                              "road-stress factor", ".4f")
                     + "; " + _ranking(pts, "ride_rms_w", False, "weighted comfort is best",
                                       "a_w [m/s^2]", ".4g") + ".")
    failed = [p for p in study.points if p.indices is None]
    if failed:
        lines += ["", f"{len(failed)} points failed: "
                  + "; ".join(f"{p.road} at {p.speed_kmh:g} km/h: {p.error}" for p in failed)]
    for line in plan_warnings(study):
        lines += ["", f"**Warning: {line}.**"]
    if any(p.exact for p in study.points):
        lines += ["", "The design is linear: the dashed lines are its exact stationary figures "
                  "on each ISO road (`halftruck spectral`)."]
    lines += ["", "![speeds](speeds.png)", "", speeds_table_markdown(study),
              *exact_table_markdown(study)]
    return "\n".join(lines)


def write_speeds(out_dir: Path, study) -> None:
    """The study's files into ``out_dir`` (made if missing)."""
    ensure_output_dir(out_dir)
    atomic_write(out_dir / "speeds.csv", speeds_csv(study))
    save_figure(speeds_figure(study), out_dir / "speeds.png")
    atomic_write(out_dir / "report.md", report(study))
    write_json(out_dir / "speeds.json", study.to_dict())
