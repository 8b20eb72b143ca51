"""How records become JSON: NumPy scalars and arrays as Python ones, non-finite floats as null."""

from __future__ import annotations

import math
import sys

from halftruck.records.profile import RoadProfile


def jsonable(value):
    """``value`` with NumPy scalars and arrays as Python ones, and non-finite floats as None."""
    if isinstance(value, dict):
        return {k: jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, float):  # NumPy's float64 too
        return float(value) if math.isfinite(value) else None
    if isinstance(value, RoadProfile):  # by name, as the path it replaces (records/profile.py)
        return value.name
    # No NumPy value can exist before NumPy is imported, and this module does not import it
    # (the CLI's --help and argument errors never load it).
    np = sys.modules.get("numpy")
    if np is None or isinstance(value, (str, int, bool)) or value is None:
        return value
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, np.floating):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value
