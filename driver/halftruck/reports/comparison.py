"""What a suspension comparison's folder shows: ``comparison.json``, ``comparison.png`` and
``report.md``; every number from the record (:class:`~halftruck.records.comparison.Comparison`)."""

from __future__ import annotations

from pathlib import Path

from matplotlib.figure import Figure

from halftruck.model.realizations import against_exact, plus_minus
from halftruck.records.comparison import DIVINE_BAND, DIVINE_DLC_RATIO, LOADS
from halftruck.standards.road_friendly import verdict_label
from halftruck.storage.files import atomic_write, ensure_output_dir, save_figure, write_json

#: The report's columns, what the road sees first: name -> (heading, scale, format).
COLUMNS = {
    "road_stress_r": ("rear road stress mean(P^4)/W^4", 1.0, ".5g"),
    "road_stress_f": ("front road stress", 1.0, ".5g"),
    "road_damage": ("study's road damage [1e13 N^4]", 1e13, ".4g"),
    "dlc_r": ("rear DLC", 1.0, ".4g"),
    "dlc_f": ("front DLC", 1.0, ".4g"),
    "ride_rms_w": ("a_w [m/s^2]", 1.0, ".4g"),
    "travel_rms_r": ("rear travel r.m.s. [mm]", 1e-3, ".3g"),
    "travel_rms_f": ("front travel r.m.s. [mm]", 1e-3, ".3g"),
    "liftoff_r": ("rear lift-off", 1.0, ".2g"),
}
NAMES = {"linear": "linear steel", "nonlinear": "cubic steel", "air": "air"}


def comparison_figure(cmp) -> Figure:
    """Rear DLC against speed, one panel per road: every design laden (solid) and unladen
    (dashed), the 95 % intervals as bars."""
    fig = Figure(figsize=(4 * len(cmp.roads), 3.6), layout="constrained")
    axes = fig.subplots(1, len(cmp.roads), sharey=True, squeeze=False)[0]
    for ax, road in zip(axes, cmp.roads):
        for k, kind in enumerate(cmp.studies):
            for load, style in zip((name for name, _ in LOADS), ("-", "--")):
                pts = [cmp.point(kind, load, road, v) for v in cmp.speeds_kmh]
                pts = [p for p in pts if p.indices]
                v = [p.speed_kmh + (k - 1) * 0.8 for p in pts]
                mean = [p.mean("dlc_r") for p in pts]
                err = [[m - (p.indices["dlc_r"]["ci95"] or [m, m])[0] for m, p in zip(mean, pts)],
                       [(p.indices["dlc_r"]["ci95"] or [m, m])[1] - m for m, p in zip(mean, pts)]]
                ax.errorbar(v, mean, yerr=err, fmt="o" + style, ms=3, capsize=2,
                            color=f"C{k}", label=f"{NAMES.get(kind, kind)}, {load}")
        ax.set_title(road)
        ax.set_xlabel("speed [km/h]")
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel("rear dynamic load coefficient [-]")
    axes[0].legend(fontsize=7)
    return fig


def _cell(point, name: str) -> str:
    if not point.indices or name not in point.indices:
        return "failed" if point.error else "-"
    heading, scale, fmt = COLUMNS[name]
    return plus_minus(point.indices[name], fmt, scale)


def report(cmp) -> str:
    """``report.md`` of the comparison."""
    lines = ["# Steel against air suspension, laden and unladen", "",
             f"Each design judged on {', '.join(cmp.roads)} at "
             f"{', '.join(f'{v:g}' for v in cmp.speeds_kmh)} km/h, laden (load = 1) and unladen "
             f"(load = 0: the payload rule's body, `docs/model.md`), {cmp.realizations} fresh "
             f"realisations per point (means with 95 % intervals; the linear twin as control "
             f"variate where it helps), and by the Directive 96/53/EC Annex II test at both "
             f"loads. The unladen steel truck keeps its laden springs; the air springs are "
             f"re-levelled for the lighter axles. Took {cmp.wall_time_s:.0f} s.", "",
             "## The designs", ""]
    for kind, choice in cmp.designs.items():
        shown = ", ".join(f"{k} = {v:.5g}" for k, v in choice.params.items()
                          if k not in ("spring_f", "spring_r"))
        lines += [f"- **{NAMES.get(kind, kind)}** ({kind}): {choice.source}. {shown} (SI)."]
    lines += ["", "## What the road sees, the ride and the travel", "",
              "The fourth-power road-stress factor of the load on the road comes first (a road "
              "engineer's measure: 1 is a static load), then the study's road damage (its "
              "index: the mean fourth power of the dynamic tyre force), the dynamic load "
              "coefficient, the ISO 2631-1 weighted acceleration a_w, the r.m.s. suspension "
              "travel and the fraction of time the rear tyre is off the road.", "",
              "| road | km/h | load | suspension | "
              + " | ".join(h for h, _, _ in COLUMNS.values()) + " |",
              "|" + "---|" * (4 + len(COLUMNS))]
    excluded = []
    for road in cmp.roads:
        for v in cmp.speeds_kmh:
            for load, _ in LOADS:
                for kind in cmp.studies:
                    p = cmp.point(kind, load, road, v)
                    lines.append(f"| {road} | {v:g} | {load} | {NAMES.get(kind, kind)} | "
                                 + " | ".join(_cell(p, n) for n in COLUMNS) + " |")
                    lifted = max((p.indices or {}).get(f"liftoff_{a}", {}).get("mean", 0.0)
                                 for a in "fr") if p.indices else 0.0
                    why = (f"; a tyre left the road {lifted:.2%} of the time, and the exact "
                           f"figures are those of a linear tyre that pulls instead"
                           if lifted > 0 else "")
                    for name, x in against_exact(p.indices, p.exact).items():
                        if name in COLUMNS and not x["inside"]:
                            excluded.append(f"{kind} {load} {road} {v:g} km/h: {name}'s "
                                            f"interval excludes its exact value "
                                            f"{x['exact']:.5g} ({x['relative']:+.2%}){why}")
    linear_exact = any(p.exact for loads in cmp.studies.get("linear", {}).values()
                       for p in loads.points)
    if linear_exact:
        lines += ["", "The linear design is a linear system: its exact stationary figures "
                  "(`halftruck spectral`) are known at every point"
                  + (": each interval above contains its exact value."
                     if not excluded else "; where an interval excludes it:")]
        lines += [f"- {e}" for e in excluded]
    lines += ["", "![rear DLC against speed](comparison.png)", ""]
    lines += _annex(cmp) + _unladen(cmp) + _divine(cmp)
    return "\n".join(lines) + "\n"


def _annex(cmp) -> list[str]:
    lines = ["## Directive 96/53/EC Annex II", "",
             "The test in simulation (`halftruck road-friendly`: an 80-mm step, a pull-down and "
             "a drop, dampers fitted and removed). The Annex defines it at maximum load; the "
             "unladen verdict is the same test on the empty truck (not the Annex's verdict). "
             "A figure no test could measure (fewer than two compression peaks) is "
             "\"not measured\", and a verdict with one is NOT MEASURED, never a pass.", "",
             "| suspension | load | verdict | frequency [Hz] | damping D | dampers removed | "
             "measured from |",
             "|---|---|---|---|---|---|---|"]
    for kind, loads in cmp.annex.items():
        for load, v in loads.items():
            lines.append(f"| {NAMES.get(kind, kind)} | {load} | {verdict_label(v)} | "
                         f"{_num(v['frequency_hz'])} | {_num(v['damping_mean'])} | "
                         f"{_num(v['damping_removed'])} | {v.get('measurement', '-')} |")
    return lines + [""]


def _num(value, fmt: str = ".3f") -> str:
    """A verdict's figure; JSON's null is one no test measured."""
    return "not measured" if value is None else format(value, fmt)


def _range(cmp, kind: str, load: str, name: str) -> tuple[float, float]:
    values = [cmp.point(kind, load, r, v).mean(name) for r in cmp.roads for v in cmp.speeds_kmh
              if cmp.point(kind, load, r, v).indices]
    return min(values), max(values)


def _unladen(cmp) -> list[str]:
    if "air" not in cmp.studies:
        return []
    lines = ["## Unladen: the steel truck against the air truck", ""]
    for axle, where in (("r", "rear"), ("f", "front")):
        lo_a, hi_a = _range(cmp, "air", "unladen", f"dlc_{axle}")
        parts = []
        for steel in (k for k in cmp.studies if k != "air"):
            lo, hi = _range(cmp, steel, "unladen", f"dlc_{axle}")
            parts.append(f"the {NAMES[steel]} truck's {where} DLC is {lo:.3g}-{hi:.3g}")
        lines.append(f"- Unladen, over every road and speed, {'; '.join(parts)}, against "
                     f"{lo_a:.3g}-{hi_a:.3g} for the air truck.")
    road, v = cmp.roads[len(cmp.roads) // 2], cmp.speeds_kmh[len(cmp.speeds_kmh) // 2]
    cells = [f"{NAMES[k]} {_cell(cmp.point(k, 'unladen', road, v), 'dlc_r')}"
             for k in cmp.studies]
    lines += [f"- At {road}, {v:g} km/h, unladen, the rear DLC is: {'; '.join(cells)}.", ""]
    return lines


def _divine(cmp) -> list[str]:
    if not cmp.divine:
        return []
    lines = ["## Against DIVINE's \"about half the dynamic load\"", "",
             f"OECD DIVINE (1998) measured the dynamic load under air suspensions at about "
             f"{DIVINE_DLC_RATIO:g} of that under steel. Here: the air design's DLC over each "
             f"steel design's at the same road, speed and load (medians over the "
             f"{len(cmp.roads) * len(cmp.speeds_kmh)} points, with their range); read as "
             f"agreeing when the median lies in {DIVINE_BAND[0]:g}-{DIVINE_BAND[1]:g}.", "",
             "| against | load | axle | median ratio | range | about half? |",
             "|---|---|---|---|---|---|"]
    agree = []
    for key, x in cmp.divine.items():
        steel, load, axle = key.split("/")
        lines.append(f"| {NAMES.get(steel, steel)} | {load} | {axle} | {x['median']:.3f} | "
                     f"{x['min']:.3f}-{x['max']:.3f} | {'yes' if x['about_half'] else 'no'} |")
        agree.append(x["about_half"])
    verdict = ("agrees with it in every case" if all(agree) else
               "agrees with it in none of the cases" if not any(agree) else
               f"agrees with it in {sum(agree)} of {len(agree)} cases")
    lines += ["", f"This model {verdict}. The steel designs here are optimised for the same "
              f"problem as the air one, where DIVINE compared the steel suspensions of its day.",
              ""]
    return lines


def write_comparison(out_dir: Path, cmp) -> None:
    """The comparison's files into ``out_dir`` (made if missing)."""
    ensure_output_dir(out_dir)
    write_json(out_dir / "comparison.json", cmp.to_dict())
    save_figure(comparison_figure(cmp), out_dir / "comparison.png")
    atomic_write(out_dir / "report.md", report(cmp))
