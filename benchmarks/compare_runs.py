"""Compare two runs' JSON records number by number: ``sweep.json`` of two sweeps, or the
``metrics.json`` of two validations.

Usage: ``python benchmarks/compare_runs.py OLD.json NEW.json [--ignore KEY ...]``. Keys that name
the build or the clock (``model``, ``wall_time_s``, ``sim_seconds`` and anything given with
``--ignore``) are left out. Prints every difference with its path and the largest relative
difference of numbers; exit status 1 when the records differ.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

IGNORED = {"model", "wall_time_s", "sim_seconds", "refine_seconds"}


def diff(a, b, path, ignored, out):
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            if k in ignored:
                continue
            if k not in a or k not in b:
                out.append((f"{path}/{k}", "only in " + ("new" if k in b else "old"), math.inf))
                continue
            diff(a[k], b[k], f"{path}/{k}", ignored, out)
    elif isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            out.append((path, f"length {len(a)} vs {len(b)}", math.inf))
        for i, (x, y) in enumerate(zip(a, b)):
            diff(x, y, f"{path}[{i}]", ignored, out)
    elif (isinstance(a, (int, float)) and isinstance(b, (int, float))
          and not isinstance(a, bool) and not isinstance(b, bool)):
        if a != b:
            rel = abs(a - b) / max(abs(a), abs(b))
            out.append((path, f"{a!r} vs {b!r}", rel))
    elif a != b:
        out.append((path, f"{a!r} vs {b!r}", math.inf))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("--ignore", action="append", default=[])
    args = ap.parse_args(argv)
    with open(args.old) as f:
        old = json.load(f)
    with open(args.new) as f:
        new = json.load(f)
    out = []
    diff(old, new, "", IGNORED | set(args.ignore), out)
    for path, what, rel in out[:50]:
        print(f"{path}: {what}")
    numbers = sum(1 for _ in _leaves(old))
    print(f"{numbers} values compared, {len(out)} differ"
          + (f", largest relative difference {max(r for *_, r in out):.3g}" if out else ""))
    return 1 if out else 0


def _leaves(x):
    if isinstance(x, dict):
        for k, v in x.items():
            if k not in IGNORED:
                yield from _leaves(v)
    elif isinstance(x, list):
        for v in x:
            yield from _leaves(v)
    else:
        yield x


if __name__ == "__main__":
    sys.exit(main())
