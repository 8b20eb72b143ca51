"""The record of a suspension comparison (``comparison.json``): steel and air, laden and unladen."""

from __future__ import annotations

import statistics
from dataclasses import dataclass, field

from halftruck.records.serial import Record, jsonable

#: The load cases compared: name -> the ``load`` parameter (halftruck_phys.loading).
LOADS = (("laden", 1.0), ("unladen", 0.0))
#: OECD DIVINE (1998): the dynamic load under an air suspension about half that under steel.
DIVINE_DLC_RATIO = 0.5
#: How far from DIVINE's half a median ratio may be and still be read as agreeing with it
#: ("about half": 0.4 to 0.6).
DIVINE_BAND = (0.4, 0.6)


@dataclass
class DesignChoice:
    """One suspension of the comparison: its parameters and where they came from."""

    kind: str
    params: dict
    source: str

    def to_dict(self) -> dict:
        return jsonable({"kind": self.kind, "params": self.params, "source": self.source})


@dataclass
class Comparison(Record):
    """Every design on every road and speed at both loads, and its Annex II verdicts.

    Attributes
    ----------
    base : dict
        The truck's parameters besides the designs' [SI].
    designs : dict
        kind -> :class:`DesignChoice`.
    studies : dict
        kind -> load name -> :class:`~halftruck.records.speeds.SpeedStudy`.
    annex : dict
        kind -> load name -> the Annex II verdict (``RoadFriendlyResult.verdict()``).
    """

    base: dict
    designs: dict
    studies: dict
    annex: dict
    roads: list
    speeds_kmh: list
    realizations: int
    model: str = ""
    wall_time_s: float = 0.0
    divine: dict = field(default_factory=dict)

    def __post_init__(self):
        if not self.divine:
            self.divine = self.divine_summary()

    def point(self, kind: str, load: str, road: str, speed: float):
        """The :class:`~halftruck.records.speeds.SpeedPoint` of one design, load, road, speed."""
        study = self.studies[kind][load]
        for p in study.points:
            if p.road == road and p.speed_kmh == speed:
                return p
        raise KeyError((kind, load, road, speed))

    def dlc_ratios(self, steel: str, load: str, axle: str) -> list[float]:
        """The air design's DLC over the ``steel`` design's at every road and speed (the
        pooled means; points where either failed left out)."""
        out = []
        for road in self.roads:
            for v in self.speeds_kmh:
                a, s = self.point("air", load, road, v), self.point(steel, load, road, v)
                if a.indices and s.indices:
                    out.append(a.mean(f"dlc_{axle}") / s.mean(f"dlc_{axle}"))
        return out

    def divine_summary(self) -> dict:
        """Per steel design, load and axle: the median, least and largest air/steel DLC ratio,
        and whether the median lies in :data:`DIVINE_BAND`."""
        if "air" not in self.studies:
            return {}
        out = {}
        for steel in (k for k in self.studies if k != "air"):
            for load, _ in LOADS:
                for axle in ("f", "r"):
                    r = self.dlc_ratios(steel, load, axle)
                    if not r:
                        continue
                    med = statistics.median(r)
                    out[f"{steel}/{load}/{axle}"] = {
                        "median": med, "min": min(r), "max": max(r), "points": len(r),
                        "about_half": bool(DIVINE_BAND[0] <= med <= DIVINE_BAND[1])}
        return out

    def to_dict(self) -> dict:
        return jsonable({
            "base": self.base, "designs": {k: c.to_dict() for k, c in self.designs.items()},
            "studies": {k: {load: s.to_dict() for load, s in loads.items()}
                        for k, loads in self.studies.items()},
            "annex": self.annex, "roads": self.roads, "speeds_kmh": self.speeds_kmh,
            "realizations": self.realizations, "model": self.model,
            "wall_time_s": self.wall_time_s, "divine": self.divine,
            "divine_reference": {"ratio": DIVINE_DLC_RATIO, "band": list(DIVINE_BAND),
                                 "source": "OECD (1998) DIVINE: Dynamic Interaction between "
                                           "Vehicles and Infrastructure Experiment, final "
                                           "report: dynamic load under air suspension about "
                                           "half that under steel"}})
