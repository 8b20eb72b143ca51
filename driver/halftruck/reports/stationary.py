"""Random-road estimates beside their exact stationary values, in words: the one place every
report (simulate, speeds, the sweep's ISO table, optimize, sensitivity) takes them from."""

from __future__ import annotations

from halftruck.model.realizations import against_exact, excluded

#: The figures set beside their exact values, in order: name -> (format, what).
SHOWN = {"dlc_f": (".4f", "DLC front"), "dlc_r": (".4f", "DLC rear"),
         "road_damage": (".4g", "road damage [N^4]"),
         "road_stress_f": (".5f", "road stress front"),
         "road_stress_r": (".5f", "road stress rear"),
         "ride_rms_w": (".4g", "ride_rms_w [m/s^2]"),
         "travel_rms_f": (".4g", "travel r.m.s. front [m]"),
         "travel_rms_r": (".4g", "travel r.m.s. rear [m]")}


def interval_text(x: dict, fmt: str) -> str:
    """``estimate [lo, hi]`` of a pooled figure (the estimate alone without an interval)."""
    text = format(x["mean"], fmt)
    if x.get("ci95"):
        lo, hi = x["ci95"]
        text += f" [{format(lo, fmt)}, {format(hi, fmt)}]"
    return text


def excluded_lines(comparison: dict, summary: dict, plan=None, where: str = "") -> list[str]:
    """One line per figure whose interval excludes its exact value, with the likely cause."""
    lines = []
    for name in excluded(comparison):
        c = comparison[name]
        fmt = SHOWN.get(name, (".4g", name))[0]
        cause = plan.cause() if plan is not None else "the record's length or lead-in"
        lines.append(f"{where}{name}: the interval {interval_text(summary[name], fmt)} excludes "
                     f"the exact stationary value {format(c['exact'], fmt)} "
                     f"({100 * c['relative']:+.2g} %); likely cause: {cause}")
    return lines


def exact_table(summary: dict, exact: dict | None, plan=None) -> list[str]:
    """Markdown: each shown figure's pooled estimate and 95 % interval beside its exact value,
    then a line per interval that excludes it (nothing without exact values)."""
    comparison = against_exact(summary, exact)
    if not comparison:
        return []
    lines = ["| figure | estimate [95 % interval] | exact stationary | difference | "
             "interval contains it |", "|---|---|---|---|---|"]
    for name, (fmt, what) in SHOWN.items():
        if name not in comparison:
            continue
        c = comparison[name]
        lines.append(f"| {what} | {interval_text(summary[name], fmt)} | "
                     f"{format(c['exact'], fmt)} | {100 * c['relative']:+.2f} % | "
                     f"{'yes' if c['inside'] else '**no**'} |")
    flagged = excluded_lines(comparison, summary, plan)
    return lines + [""] + [f"**{line}**" for line in flagged] if flagged else lines
