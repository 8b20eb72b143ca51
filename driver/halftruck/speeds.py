"""Speed and road studies: one design on one or more roads over a range of speeds.

For each road and speed the FMU runs once over the same length of road (default
:data:`DEFAULT_LENGTH`, so that a slow run sees as much road as a fast one: its statistics are
as good), or for a fixed time when asked; the study records every index
(road damage, the fourth-power road-stress factors, DLC, ISO 2631-1 weighted comfort) and draws
them against speed, one line per road.
"""

from __future__ import annotations

import csv
import io
import time
from dataclasses import dataclass, field

from matplotlib.figure import Figure

from halftruck_phys.comfort import evaluation_method
from halftruck_phys.parameters import SUSPENSION_NAMES, defaults

from .executors import map_tasks, runs_job
from .records import jsonable
from .road_spec import RoadSpec

#: Quantities drawn against speed: index name -> (axis label, scale).
PLOTTED = {"road_damage": ("road damage [10^13 N^4]", 1e-13),
           "road_stress_r": ("rear road-stress factor mean((W+F)^4)/W^4 [-]", 1.0),
           "dlc_r": ("rear DLC [-]", 1.0),
           "ride_rms_w": ("ISO 2631-1 weighted r.m.s. a_w [m/s^2]", 1.0)}
#: Road length each run covers by default [m]: several of the longest ISO 8608 waves (90 m).
DEFAULT_LENGTH = 500.0
#: Columns of the table, after road and speed.
COLUMNS = ("road_damage", "road_stress_f", "road_stress_r", "dlc_f", "dlc_r", "ride_rms_w",
           "vdv_w", "mtvv", "crest_factor_w", "max_defl_f", "max_defl_r")


@dataclass
class SpeedPoint:
    """One run of the study."""

    road: str
    speed_kmh: float
    indices: dict | None
    error: str = ""


@dataclass
class SpeedStudy:
    """A design on several roads and speeds.

    Attributes
    ----------
    params : dict
        Every FMU parameter of the design except road and speed [SI].
    roads : list of str
        Road specifications, in order.
    speeds_kmh : list of float
    length_m : float or None
        Road length of every run [m]; None when ``duration_s`` fixes the time instead.
    duration_s : float or None
        Simulated time of every run [s] when fixed.
    points : list of SpeedPoint
        Road-major, speeds in order.
    wall_time_s : float
    model : str
        SHA-256 of the FMU.
    """

    params: dict
    roads: list
    speeds_kmh: list
    length_m: float | None
    duration_s: float | None
    points: list = field(default_factory=list)
    wall_time_s: float = 0.0
    model: str = ""

    def to_dict(self) -> dict:
        return jsonable({"suspension": {k: self.params[k] for k in SUSPENSION_NAMES},
                         "roads": self.roads, "speeds_kmh": self.speeds_kmh,
                         "length_m": self.length_m, "duration_s": self.duration_s,
                         "params": self.params,
                         "points": [vars(p) for p in self.points], "model": self.model,
                         "wall_time_s": self.wall_time_s})

    def stop_time(self, speed_kmh: float) -> float:
        """Simulated time of the runs at ``speed_kmh`` [s]."""
        return self.duration_s if self.duration_s else self.length_m / (speed_kmh / 3.6)

    def table_csv(self) -> str:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["road", "speed_kmh", *COLUMNS, "error"])
        for p in self.points:
            values = [("" if p.indices is None else f"{p.indices[c]:.8g}") for c in COLUMNS]
            w.writerow([p.road, f"{p.speed_kmh:g}", *values, p.error])
        return buf.getvalue()

    def table_markdown(self) -> str:
        lines = ["| road | speed [km/h] | road damage [10^13 N^4] | road stress f / r | "
                 "DLC f / r | a_w [m/s^2] | VDV [m/s^1.75] | MTVV [m/s^2] | ISO 2631-1 method |",
                 "|---|---|---|---|---|---|---|---|---|"]
        for p in self.points:
            if p.indices is None:
                lines.append(f"| {p.road} | {p.speed_kmh:g} | failed: {p.error} |||||||")
                continue
            x = p.indices
            method = evaluation_method(x["crest_factor_w"], x["ride_rms_w"], x["mtvv"],
                                       x["vdv_w"], self.stop_time(p.speed_kmh))["method"]
            lines.append(f"| {p.road} | {p.speed_kmh:g} | {x['road_damage'] / 1e13:.4g} | "
                         f"{x['road_stress_f']:.4f} / {x['road_stress_r']:.4f} | "
                         f"{x['dlc_f']:.4f} / {x['dlc_r']:.4f} | {x['ride_rms_w']:.4g} | "
                         f"{x['vdv_w']:.4g} | {x['mtvv']:.4g} | {method} |")
        return "\n".join(lines) + "\n"

    def figure(self) -> Figure:
        """Road damage, rear road-stress factor, rear DLC and a_w against speed, per road."""
        fig = Figure(figsize=(10, 7), layout="constrained")
        axes = fig.subplots(2, 2, sharex=True).ravel()
        for ax, (name, (label, scale)) in zip(axes, PLOTTED.items()):
            for road in self.roads:
                pts = [p for p in self.points if p.road == road and p.indices is not None]
                ax.plot([p.speed_kmh for p in pts], [p.indices[name] * scale for p in pts],
                        "o-", ms=3, label=road)
            ax.set_ylabel(label, fontsize=8)
            ax.grid(True, alpha=0.3)
        for ax in axes[2:]:
            ax.set_xlabel("speed [km/h]")
        axes[0].legend(fontsize=8)
        return fig


def run_speed_study(executor, params: dict, roads: list[RoadSpec], speeds_kmh: list[float], *,
                    length: float = DEFAULT_LENGTH, duration: float | None = None,
                    log=None) -> SpeedStudy:
    """Simulate ``params`` on every road at every speed (one batch per speed: every road).

    Parameters
    ----------
    executor : Executor
    params : dict
        FMU parameters of the design (road and speed are set per run).
    roads : list of RoadSpec
    speeds_kmh : list of float
    length : float
        Road length of every run [m] (the time is ``length / V``).
    duration : float, optional
        Simulated time of every run [s] instead of a common length.
    log : callable, optional
        Receives one progress line per speed.
    """
    log = log or (lambda msg: None)
    base = {**defaults(), **params}
    study = SpeedStudy(params=base, roads=[r.text for r in roads], speeds_kmh=list(speeds_kmh),
                       length_m=None if duration else float(length), duration_s=duration,
                       model=getattr(executor, "model_id", ""))
    t0 = time.monotonic()
    # One job per speed (its roads, one run length), the longest runs first, so that the
    # workers stay busy to the end whatever the number of roads.
    items = [([{**base, **road.params, "V": v / 3.6} for road in roads], study.stop_time(v))
             for v in speeds_kmh]
    finished = [0]

    def done(index, outcomes):
        finished[0] += 1
        elapsed = time.monotonic() - t0
        log(f"[{finished[0]}/{len(speeds_kmh)}] {speeds_kmh[index]:g} km/h: "
            f"{len(roads)} roads ({elapsed:.1f} s, ETA "
            f"{elapsed / finished[0] * (len(speeds_kmh) - finished[0]):.0f} s)")

    outcomes = map_tasks(executor, runs_job, items, on_done=done, cost=lambda item: item[1])
    study.points = [SpeedPoint(road.text, float(v), *outcomes[i][j])
                    for j, road in enumerate(roads) for i, v in enumerate(speeds_kmh)]
    study.wall_time_s = time.monotonic() - t0
    return study


def report(study: SpeedStudy) -> str:
    """``report.md`` of a speed study; every number from the study."""
    lines = ["# Speed and road study", "",
             f"Design: {', '.join(f'{k} = {study.params[k]:g}' for k in SUSPENSION_NAMES)} (SI); "
             f"{'preloaded' if study.params['gravity'] else 'paper'} mode. Roads: "
             f"{', '.join(study.roads)}; speeds {', '.join(f'{v:g}' for v in study.speeds_kmh)} "
             f"km/h; each run "
             + (f"{study.duration_s:g} s long" if study.duration_s else
                f"over {study.length_m:g} m of road") +
             f"; {len(study.points)} runs in {study.wall_time_s:.1f} s.", ""]
    for road in study.roads:
        pts = [p for p in study.points if p.road == road and p.indices is not None]
        if not pts:
            continue
        worst = max(pts, key=lambda p: p.indices["road_stress_r"])
        best_ride = min(pts, key=lambda p: p.indices["ride_rms_w"])
        lines.append(f"- {road}: the rear wheel loads the road most at {worst.speed_kmh:g} km/h "
                     f"(road-stress factor {worst.indices['road_stress_r']:.4f}, DLC "
                     f"{worst.indices['dlc_r']:.4f}); weighted comfort is best at "
                     f"{best_ride.speed_kmh:g} km/h (a_w {best_ride.indices['ride_rms_w']:.4g} "
                     f"m/s^2).")
    lines += ["", "![speeds](speeds.png)", "", study.table_markdown()]
    return "\n".join(lines)
