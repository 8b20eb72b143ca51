"""Whether a default sweep's answers changed only as the GA's random stream allows: every
point's final road damage within +0.1 % of an earlier sweep's (or better), the same points
feasible, and the Annex II verdicts the same.

Usage: ``python benchmarks/compare_sweeps.py OLD/sweep.json NEW/sweep.json [--tolerance 1e-3]``.
Prints each point's relative change of road damage (new / old - 1; negative is better), the
worst one, and exits 1 when a point is worse than the tolerance, changed feasibility or verdict.
"""

from __future__ import annotations

import argparse
import json
import sys


def compare(old: dict, new: dict, tolerance: float = 1e-3) -> tuple[list, list]:
    """(rows, problems): one row per point ``(key, old RD, new RD, change)``; problems name
    what breaks the rule."""
    index = {(p["mode"], p["suspension"], p["road"], p["s"]): p for p in old["points"]}
    rows, problems = [], []
    for p in new["points"]:
        key = (p["mode"], p["suspension"], p["road"], p["s"])
        q = index.pop(key, None)
        if q is None:
            problems.append(f"{key}: not in the old sweep")
            continue
        a, b = q.get("road_damage"), p.get("road_damage")
        if (a is None) != (b is None) or q.get("feasible") != p.get("feasible"):
            problems.append(f"{key}: feasibility {q.get('feasible')} -> {p.get('feasible')}")
            continue
        verdict = lambda r: (r.get("road_friendly") or {}).get("passed")  # noqa: E731
        if verdict(q) != verdict(p):
            problems.append(f"{key}: Annex II verdict {verdict(q)} -> {verdict(p)}")
        if a is None:
            continue
        change = b / a - 1.0
        rows.append((key, a, b, change))
        if change > tolerance:
            problems.append(f"{key}: road damage {a:.6g} -> {b:.6g} ({100 * change:+.4f} %)")
    problems += [f"{key}: not in the new sweep" for key in index]
    return rows, problems


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("old")
    parser.add_argument("new")
    parser.add_argument("--tolerance", type=float, default=1e-3,
                        help="largest allowed relative increase of a point's road damage")
    args = parser.parse_args()
    with open(args.old) as fh:
        old = json.load(fh)
    with open(args.new) as fh:
        new = json.load(fh)
    rows, problems = compare(old, new, args.tolerance)
    for key, a, b, change in sorted(rows, key=lambda r: r[3]):
        print(f"{'/'.join(map(str, key)):40s} {a:14.6g} -> {b:14.6g}  {100 * change:+.4f} %")
    if rows:
        worst = max(rows, key=lambda r: r[3])
        best = min(rows, key=lambda r: r[3])
        print(f"{len(rows)} feasible points compared: worst {100 * worst[3]:+.4f} % "
              f"({'/'.join(map(str, worst[0]))}), best {100 * best[3]:+.4f} %; "
              f"{sum(r[3] < 0 for r in rows)} better, {sum(r[3] == 0 for r in rows)} equal")
    for line in problems:
        print("PROBLEM:", line)
    print("within the rule" if not problems else f"{len(problems)} problem(s)")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
