"""Typed result records that serialise to JSON."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from halftruck.records.serial import Record, jsonable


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

    def to_structured(self) -> np.ndarray:
        """The samples as a structured array with a ``time`` field first, then every output:
        the layout of ``fmpy.simulate_fmu`` results, so ``fmpy.util.write_csv`` and
        ``fmpy.util.plot_result`` take it."""
        names = list(self.series)
        out = np.empty(len(self.time), dtype=[("time", np.float64)]
                       + [(n, np.float64) for n in names])
        out["time"] = self.time
        for n in names:
            out[n] = self.series[n]
        return out


@dataclass
class CaseMetrics(Record):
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
    #: A pooled case's figures: whether each 95 % interval contains the exact value.
    inside_ci95: dict | None = None

