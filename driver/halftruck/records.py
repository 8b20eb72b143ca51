"""Typed result records that serialise to JSON."""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np


def jsonable(value):
    if isinstance(value, dict):
        return {k: jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, (np.floating, float)):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


def write_json(path: Path, data) -> None:
    """Write ``data`` as indented JSON atomically (temp file, then rename)."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(jsonable(data), indent=2) + "\n")
    tmp.replace(path)


@dataclass
class SimulationRun:
    """Time series and end-of-run indices of one simulation.

    Attributes
    ----------
    params : dict
        Every parameter used [SI].
    time : numpy.ndarray
        Sample times [s].
    series : dict[str, numpy.ndarray]
        Output name -> samples at ``time`` (units as in the FMU's variable table).
    indices : dict[str, float]
        Indices over the whole run: road_damage [N^4], ride_rms [m/s^2], vdv [m/s^1.75],
        crest_factor [-], max_defl_f, max_defl_r [m].
    source : str
        Who computed it ("fmu" or "reference").
    """

    params: dict
    time: np.ndarray
    series: dict
    indices: dict
    source: str = "fmu"

    def to_dict(self, with_series: bool = False) -> dict:
        d = {"source": self.source, "params": self.params, "indices": self.indices}
        if with_series:
            d["time"] = self.time
            d["series"] = self.series
        return jsonable(d)


@dataclass
class CaseMetrics:
    """FMU-vs-reference agreement of one validation case."""

    name: str
    passed: bool
    max_abs_error: float
    nrmse: float
    peak: float
    index_rel_diff: dict = field(default_factory=dict)
    tolerances: dict = field(default_factory=dict)
    failures: list = field(default_factory=list)
    description: str = ""

    def to_dict(self) -> dict:
        return jsonable(asdict(self))
