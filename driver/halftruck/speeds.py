"""Speed and road studies: one design on one or more roads over a range of speeds.

For each road and speed the FMU runs over the same length of road (default
:data:`DEFAULT_LENGTH`, so that a slow run sees as much road as a fast one: its statistics are
as good), or for a fixed time when asked; on a random road it runs ``K`` independent
realisations (:mod:`halftruck.realizations`, the same seeds at every speed) and records each
index (road damage, the fourth-power road-stress factors, DLC, lift-off, ISO 2631-1 weighted
comfort) as a mean with its 95 % confidence interval. It draws them against speed, one line and
band per road; for a linear design on an ISO road the exact stationary curve
(:mod:`halftruck.spectral`) is drawn beside the simulated one. The report names a worst or best
speed only where the intervals separate.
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
from .modes import mode_of
from .realizations import (DEFAULT_REALIZATIONS, plus_minus, realizations, separated,
                           summarize)
from .records import jsonable
from .road_spec import RoadSpec
from .spectral import SpectralError, check_linear, spectral_figures

#: Quantities drawn against speed: index name -> (axis label, scale).
PLOTTED = {"road_damage": ("road damage [10^13 N^4]", 1e-13),
           "road_stress_r": ("rear road-stress factor mean(P^4)/W^4, P = W - F_w [-]", 1.0),
           "dlc_r": ("rear DLC [-]", 1.0),
           "ride_rms_w": ("ISO 2631-1 weighted r.m.s. a_w [m/s^2]", 1.0)}
#: Road length each run covers by default [m]: several of the longest ISO 8608 waves (90 m).
DEFAULT_LENGTH = 500.0
#: Columns of the table, after road and speed.
COLUMNS = ("road_damage", "road_stress_f", "road_stress_r", "dlc_f", "dlc_r", "liftoff_f",
           "liftoff_r", "ride_rms_w", "vdv_w", "mtvv", "crest_factor_w", "max_defl_f",
           "max_defl_r")


@dataclass
class SpeedPoint:
    """One road and speed of the study.

    Attributes
    ----------
    road : str
    speed_kmh : float
    indices : dict or None
        Index name -> ``{"mean", "ci95", "realizations"}`` over the realisations
        (:func:`halftruck.realizations.interval`; ``ci95`` None for a deterministic road).
    error : str
        Why the point has no indices (a realisation failed).
    exact : dict or None
        The exact stationary figures of a linear design on an ISO road (``spectral``).
    """

    road: str
    speed_kmh: float
    indices: dict | None
    error: str = ""
    exact: dict | None = None

    def mean(self, name: str) -> float:
        return self.indices[name]["mean"]

    def to_dict(self) -> dict:
        """A row of speeds.json: road, speed, every index's mean and interval, exact figures."""
        return {"road": self.road, "speed_kmh": self.speed_kmh, **(self.indices or {}),
                "error": self.error, "exact": self.exact}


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
    realizations : int
        Realisations per point on a random road.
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
    realizations: int = 1
    points: list = field(default_factory=list)
    wall_time_s: float = 0.0
    model: str = ""

    def to_dict(self) -> dict:
        return jsonable({"mode": mode_of(self.params),
                         "suspension": {k: self.params[k] for k in SUSPENSION_NAMES},
                         "roads": self.roads, "speeds_kmh": self.speeds_kmh,
                         "length_m": self.length_m, "duration_s": self.duration_s,
                         "realizations": self.realizations, "params": self.params,
                         "points": [p.to_dict() for p in self.points], "model": self.model,
                         "wall_time_s": self.wall_time_s})

    def stop_time(self, speed_kmh: float) -> float:
        """Simulated time of the runs at ``speed_kmh`` [s]."""
        return self.duration_s if self.duration_s else self.length_m / (speed_kmh / 3.6)

    def table_csv(self) -> str:
        """One row per point: each index's mean and 95 % interval bounds."""
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["road", "speed_kmh", "realizations",
                    *[f"{c}{part}" for c in COLUMNS for part in ("", "_ci95_lo", "_ci95_hi")],
                    "error"])
        for p in self.points:
            values = []
            for c in COLUMNS:
                x = (p.indices or {}).get(c)
                ci = (x or {}).get("ci95") or ("", "")
                values += ["" if x is None else f"{x['mean']:.8g}",
                           *(v if v == "" else f"{v:.8g}" for v in ci)]
            k = next(iter(p.indices.values()))["realizations"] if p.indices else ""
            w.writerow([p.road, f"{p.speed_kmh:g}", k, *values, p.error])
        return buf.getvalue()

    def table_markdown(self) -> str:
        lines = ["| road | speed [km/h] | road damage [10^13 N^4] | road stress r | DLC f | "
                 "DLC r | lift-off f / r [%] | a_w [m/s^2] | VDV [m/s^1.75] | MTVV [m/s^2] | "
                 "ISO 2631-1 method |",
                 "|---|---|---|---|---|---|---|---|---|---|---|"]
        for p in self.points:
            if p.indices is None:
                lines.append(f"| {p.road} | {p.speed_kmh:g} | failed: {p.error} |||||||||")
                continue
            x = p.indices
            method = evaluation_method(p.mean("crest_factor_w"), p.mean("ride_rms_w"),
                                       p.mean("mtvv"), p.mean("vdv_w"),
                                       self.stop_time(p.speed_kmh))["method"]
            pm = plus_minus
            lines.append(f"| {p.road} | {p.speed_kmh:g} | {pm(x['road_damage'], '.4g', 1e13)} | "
                         f"{pm(x['road_stress_r'], '.4f')} | {pm(x['dlc_f'], '.4f')} | "
                         f"{pm(x['dlc_r'], '.4f')} | {100 * p.mean('liftoff_f'):.3g} / "
                         f"{100 * p.mean('liftoff_r'):.3g} | {pm(x['ride_rms_w'], '.4g')} | "
                         f"{p.mean('vdv_w'):.4g} | {p.mean('mtvv'):.4g} | {method} |")
        return "\n".join(lines) + "\n"

    def figure(self) -> Figure:
        """Road damage, rear road-stress factor, rear DLC and a_w against speed, per road: the
        mean with its 95 % band, and the exact stationary curve where there is one."""
        fig = Figure(figsize=(10, 7), layout="constrained")
        axes = fig.subplots(2, 2, sharex=True).ravel()
        for ax, (name, (label, scale)) in zip(axes, PLOTTED.items()):
            for road in self.roads:
                pts = [p for p in self.points if p.road == road and p.indices is not None]
                v = [p.speed_kmh for p in pts]
                line, = ax.plot(v, [p.mean(name) * scale for p in pts], "o-", ms=3,
                                label=road)
                if pts and pts[0].indices[name]["ci95"] is not None:
                    ax.fill_between(v, [p.indices[name]["ci95"][0] * scale for p in pts],
                                    [p.indices[name]["ci95"][1] * scale for p in pts],
                                    color=line.get_color(), alpha=0.2, lw=0)
                exact = [(p.speed_kmh, p.exact[name]) for p in pts
                         if p.exact and name in p.exact]
                if exact:
                    ax.plot([e[0] for e in exact], [e[1] * scale for e in exact], "--",
                            color=line.get_color(), lw=1, label=f"{road} exact (linear)")
            ax.set_ylabel(label, fontsize=8)
            ax.grid(True, alpha=0.3)
        for ax in axes[2:]:
            ax.set_xlabel("speed [km/h]")
        axes[0].legend(fontsize=7)
        return fig


def run_speed_study(executor, params: dict, roads: list[RoadSpec], speeds_kmh: list[float], *,
                    length: float = DEFAULT_LENGTH, duration: float | None = None,
                    realizations_per_point: int = DEFAULT_REALIZATIONS, log=None) -> SpeedStudy:
    """Simulate ``params`` on every road at every speed (one job per speed: every road and
    realisation).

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
    realizations_per_point : int
        Realisations of each point on a random road (the same seeds at every speed).
    log : callable, optional
        Receives one progress line per speed.
    """
    log = log or (lambda msg: None)
    base = {**defaults(), **params}
    study = SpeedStudy(params=base, roads=[r.text for r in roads], speeds_kmh=list(speeds_kmh),
                       length_m=None if duration else float(length), duration_s=duration,
                       realizations=realizations_per_point,
                       model=getattr(executor, "model_id", ""))
    t0 = time.monotonic()
    # One job per speed (its roads and realisations, one run length), the longest runs first,
    # so that the workers stay busy to the end whatever the number of roads.
    groups = [[realizations({**base, **road.params, "V": v / 3.6}, realizations_per_point)
               for road in roads] for v in speeds_kmh]
    items = [([run for group in per_speed for run in group], study.stop_time(v))
             for per_speed, v in zip(groups, speeds_kmh)]
    finished = [0]

    def done(index, outcomes):
        finished[0] += 1
        elapsed = time.monotonic() - t0
        log(f"[{finished[0]}/{len(speeds_kmh)}] {speeds_kmh[index]:g} km/h: "
            f"{len(items[index][0])} runs on {len(roads)} roads ({elapsed:.1f} s, ETA "
            f"{elapsed / finished[0] * (len(speeds_kmh) - finished[0]):.0f} s)")

    outcomes = map_tasks(executor, runs_job, items, on_done=done,
                         cost=lambda item: item[1] * len(item[0]))
    points = {}
    for i, v in enumerate(speeds_kmh):
        start = 0
        for j, road in enumerate(roads):
            n = len(groups[i][j])
            summary, error = summarize(outcomes[i][start:start + n])
            start += n
            points[(j, i)] = SpeedPoint(road.text, float(v), summary, error,
                                        _exact({**base, **road.params, "V": v / 3.6}))
    study.points = [points[(j, i)] for j in range(len(roads)) for i in range(len(speeds_kmh))]
    study.wall_time_s = time.monotonic() - t0
    return study


def _exact(params: dict) -> dict | None:
    """The exact stationary figures of a linear design on an ISO road, else None."""
    try:
        check_linear(params)
    except SpectralError:
        return None
    return dict(spectral_figures(params).figures)


def _ranking(pts: list[SpeedPoint], name: str, worst: bool, what: str, label: str,
             fmt: str) -> str:
    """``what`` at the speed with the highest (``worst``) or lowest mean of ``name``, or that no
    speed stands out where its interval overlaps another's (``label`` and ``fmt`` show the
    figure)."""
    pick = (max if worst else min)(pts, key=lambda p: p.mean(name))
    rivals = [p for p in pts if p is not pick and not separated(p.indices[name],
                                                                  pick.indices[name])]
    x = pick.indices[name]
    figure = f"{label} {format(x['mean'], fmt)}"
    if x["ci95"]:
        figure += (f", 95 % interval {format(x['ci95'][0], fmt)} to "
                   f"{format(x['ci95'][1], fmt)}")
    if not rivals:
        return f"{what} at {pick.speed_kmh:g} km/h ({figure})"
    return (f"{what}: no speed stands out; the {'highest' if worst else 'lowest'} mean, at "
            f"{pick.speed_kmh:g} km/h ({figure}), is not significantly "
            f"{'higher' if worst else 'lower'} than at "
            f"{', '.join(f'{p.speed_kmh:g}' for p in rivals)} km/h (the 95 % intervals "
            f"overlap)")


def report(study: SpeedStudy) -> str:
    """``report.md`` of a speed study; every number from the study."""
    k = study.realizations
    random_roads = any(p.indices and next(iter(p.indices.values()))["ci95"] is not None
                       for p in study.points)
    lines = ["# Speed and road study", "",
             f"Design: {', '.join(f'{k} = {study.params[k]:g}' for k in SUSPENSION_NAMES)} (SI); "
             f"{mode_of(study.params)} mode. Roads: "
             f"{', '.join(study.roads)}; speeds {', '.join(f'{v:g}' for v in study.speeds_kmh)} "
             f"km/h; each run "
             + (f"{study.duration_s:g} s long" if study.duration_s else
                f"over {study.length_m:g} m of road") +
             (f"; {k} independent realisations of each random road (seeds "
              f"{int(study.params['road_seed'])}-{int(study.params['road_seed']) + k - 1}, the "
              f"same at every speed), figures as mean ± the 95 % confidence half-width"
              if random_roads else "") +
             f"; {sum(p.indices is not None for p in study.points)} points in "
             f"{study.wall_time_s:.1f} s.", ""]
    for road in study.roads:
        pts = [p for p in study.points if p.road == road and p.indices is not None]
        if not pts:
            continue
        lines.append(f"- {road}: " + _ranking(pts, "road_stress_r", True,
                                              "the rear wheel loads the road most",
                                              "road-stress factor", ".4f")
                     + "; " + _ranking(pts, "ride_rms_w", False, "weighted comfort is best",
                                       "a_w [m/s^2]", ".4g") + ".")
    failed = [p for p in study.points if p.indices is None]
    if failed:
        lines += ["", f"{len(failed)} points failed: "
                  + "; ".join(f"{p.road} at {p.speed_kmh:g} km/h: {p.error}" for p in failed)]
    if any(p.exact for p in study.points):
        lines += ["", "The design is linear: the dashed lines are its exact stationary figures "
                  "on each ISO road (`halftruck spectral`), which the simulated means approach "
                  "as the road gets longer."]
    lines += ["", "![speeds](speeds.png)", "", study.table_markdown()]
    return "\n".join(lines)
