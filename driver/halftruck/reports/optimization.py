"""What ``halftruck optimize`` says when it ends: one line from the run's record."""

from __future__ import annotations

from pathlib import Path

from halftruck.model.realizations import against_exact
from halftruck.reports.stationary import excluded_lines
from halftruck.standards.road_friendly import FAIL, NOT_MEASURED, PASS, verdict_label


def summary_line(result, where: Path) -> str:
    """The one line ``halftruck optimize`` prints: the design's road damage (and on fresh
    realisations), its Annex II verdict, where the record is."""
    if result.design is None:
        return f"{result.message} -> {where}"
    rf = result.road_friendly or {}
    label = verdict_label(rf) if "passed" in rf and rf.get("passed") is not None else None
    verdict = {PASS: "passes", FAIL: "fails", NOT_MEASURED: "is not measured by"}.get(
        label, "has no verdict in")
    fresh = result.fresh_realizations or {}
    on_fresh = ""
    if fresh.get("road_damage", {}).get("ci95"):
        x = fresh["road_damage"]
        on_fresh = (f"; on {x['realizations']} fresh realisations {x['mean']:.6g} N^4 "
                    f"(95 % interval {x['ci95'][0]:.6g} to {x['ci95'][1]:.6g})")
    comparison = against_exact(fresh if "error" not in fresh else {}, result.exact)
    if "road_damage" in comparison:
        c = comparison["road_damage"]
        on_fresh += (f", exact stationary {c['exact']:.6g} N^4 ({100 * c['relative']:+.1f} %"
                     f"{'' if c['inside'] else ', outside the interval'})")
    plan = (result.problem.get("record") or {}).get("plan")
    line = (f"{result.message}; road damage {result.design.road_damage:.6g} N^4 "
            f"({result.chosen}){on_fresh}; {verdict} the Annex II road-friendly test"
            + (f" ({rf['measurement']})" if label and rf.get("measurement") else "")
            + f" -> {where}")
    if plan:
        from halftruck.model.record_plan import RecordPlan

        record = RecordPlan.from_dict(plan)
        line += f"\nrecord: {record.summary()}"
        shown = {n: c for n, c in comparison.items() if n in ("road_damage", "dlc_f", "dlc_r")}
        line += "".join(f"\nwarning: {w}" for w in excluded_lines(shown, fresh, record))
        if record.warning():
            line += f"\nwarning: {record.warning()}"
    return line
