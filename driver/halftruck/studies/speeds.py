"""Speed and road studies: one design on one or more roads over a range of speeds.

For each road and speed the FMU runs over the same length of road (default
:data:`DEFAULT_LENGTH`, so that a slow run sees as much road as a fast one: its statistics are
as good), or for a fixed time when asked; on a random road it runs ``K`` independent
realisations (:mod:`halftruck.model.realizations`, the same seeds at every speed) and records each
index (road damage, the fourth-power road-stress factors, DLC, lift-off, ISO 2631-1 weighted
comfort) as a mean with its 95 % confidence interval. It draws them against speed, one line and
band per road; for a linear design on an ISO road the exact stationary curve
(:mod:`halftruck.model.spectral`) is drawn beside the simulated one. The report names a worst or best
speed only where the intervals separate.
"""

from __future__ import annotations

import time

from halftruck_phys.parameters import defaults

from halftruck.core.errors import UsageError
from halftruck.execution.executors import map_tasks, runs_job
from halftruck.model.realizations import DEFAULT_REALIZATIONS, realizations, summarize
from halftruck.model.road_spec import RoadSpec, check_covers
from halftruck.model.spectral import SpectralError, check_linear, spectral_figures
from halftruck.records.speeds import SpeedPoint, SpeedStudy
from halftruck.studies.simulate import MAX_DURATION

#: Road length each run covers by default [m]: several of the longest ISO 8608 waves (90 m).
DEFAULT_LENGTH = 500.0



def check_speed_plan(params: dict, roads: list[RoadSpec], speeds_kmh: list[float],
                     length: float | None, duration: float | None) -> float:
    """The run length [m] of every run (``length``, default :data:`DEFAULT_LENGTH`), after
    checking that ``--length`` and ``--duration`` are not both given, that the longest run is
    within the limit and that every road covers the farthest run."""
    if duration is not None and length is not None:
        raise UsageError("--length and --duration exclude each other: give one")
    length = length or DEFAULT_LENGTH
    longest = duration or length / (min(speeds_kmh) / 3.6)
    if longest > MAX_DURATION:
        raise UsageError(f"the longest run would be {longest:g} s; at most {MAX_DURATION:g} s")
    reach = duration * max(speeds_kmh) / 3.6 if duration else length
    for road in roads:
        check_covers(road, reach, "the longest run", params.get("road_dx", 0.05))
    return length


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
                       model=executor.model_id)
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
