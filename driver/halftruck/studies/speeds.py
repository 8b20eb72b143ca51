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
from halftruck.model.realizations import (DEFAULT_REALIZATIONS, is_random, realizations,
                                          summarize)
from halftruck.model.record_plan import RecordPlanError, plan_record
from halftruck.model.road_spec import RoadSpec, check_covers
from halftruck.model.spectral import exact_figures
from halftruck.records.speeds import SpeedPoint, SpeedStudy
from halftruck.studies.simulate import MAX_DURATION

#: Road length of every run on a deterministic road (a profile, the sine or the bump) [m];
#: on a random road the record is planned per point (:mod:`halftruck.model.record_plan`).
DEFAULT_LENGTH = 500.0


def speed_plans(params: dict, roads: list[RoadSpec], speeds_kmh: list[float], *,
                length: float | None = None, duration: float | None = None,
                lead_in: float | None = None,
                realizations_per_point: int = DEFAULT_REALIZATIONS, twin: bool = True) -> dict:
    """``(road index, speed index) -> (lead-in [m], record [s], RecordPlan or None)`` of every
    point, checked against the run limits and the roads' lengths before anything runs.

    On a random road the lead-in and record are planned for the design at that speed (a given
    ``lead_in``, ``length`` or ``duration`` wins); elsewhere the lead-in is ``lead_in`` or 0
    and the record ``length`` (default :data:`DEFAULT_LENGTH`) or ``duration``. ``twin``: the
    linear twin's stationary start and control variate (False: plain means from rest).
    """
    if duration is not None and length is not None:
        raise UsageError("--length and --duration exclude each other: give one")
    base = {**defaults(), **params}
    plans = {}
    for j, road in enumerate(roads):
        for i, v in enumerate(speeds_kmh):
            p = {**base, **road.params, "V": v / 3.6}
            if is_random(p):
                try:
                    plan = plan_record(p, realizations_per_point, lead_in=lead_in,
                                       length=length, duration=duration, twin=twin)
                except RecordPlanError as exc:
                    raise UsageError(str(exc)) from None
                point = (plan.lead_in_m, plan.length_m / p["V"], plan)
            else:
                point = (float(lead_in or 0.0), duration or (length or DEFAULT_LENGTH) / p["V"],
                         None)
            total = point[0] / p["V"] + point[1]
            if total > MAX_DURATION:
                raise UsageError(f"the run at {v:g} km/h on {road.text} would be {total:g} s; "
                                 f"at most {MAX_DURATION:g} s")
            check_covers(road, total * p["V"], f"the run at {v:g} km/h", p["road_dx"])
            plans[(j, i)] = point
    return plans


def speeds_workload(params: dict, roads: list[RoadSpec], speeds_kmh: list[float], plans: dict,
                    realizations_per_point: int):
    """The :class:`~halftruck.core.workload.Workload` of a speed study of ``plans``
    (:func:`speed_plans`): ``K`` runs per point on a random road, one elsewhere."""
    from halftruck.core.workload import Workload

    base = {**defaults(), **params}
    runs, seconds = 0, 0.0
    for (j, i), (lead, record, _) in plans.items():
        p = {**base, **roads[j].params, "V": speeds_kmh[i] / 3.6}
        k = realizations_per_point if is_random(p) else 1
        runs += k
        seconds += k * (lead / p["V"] + record)
    return Workload(runs, seconds)


def run_speed_study(executor, params: dict, roads: list[RoadSpec], speeds_kmh: list[float], *,
                    length: float | None = None, duration: float | None = None,
                    lead_in: float | None = None,
                    realizations_per_point: int = DEFAULT_REALIZATIONS, log=None,
                    plans: dict | None = None) -> SpeedStudy:
    """Simulate ``params`` on every road at every speed (one job per speed and road: its
    realisations), each point over its lead-in and record (:func:`speed_plans`).

    Parameters
    ----------
    executor : Executor
    params : dict
        FMU parameters of the design (road and speed are set per run).
    roads : list of RoadSpec
    speeds_kmh : list of float
    length, duration : float, optional
        The analysed record of every run [m] or [s] (default: planned on a random road,
        :data:`DEFAULT_LENGTH` elsewhere).
    lead_in : float, optional
        Road before the record [m] (default: planned on a random road, 0 elsewhere).
    realizations_per_point : int
        Realisations of each point on a random road (the same seeds at every speed).
    log : callable, optional
        Receives one progress line per job.
    plans : dict, optional
        :func:`speed_plans` of these arguments, when the caller has it.
    """
    log = log or (lambda msg: None)
    base = {**defaults(), **params}
    plans = plans or speed_plans(base, roads, speeds_kmh, length=length, duration=duration,
                                 lead_in=lead_in, realizations_per_point=realizations_per_point)
    study = SpeedStudy(params=base, roads=[r.text for r in roads], speeds_kmh=list(speeds_kmh),
                       length_m=None if duration else length, duration_s=duration,
                       realizations=realizations_per_point,
                       model=executor.model_id)
    t0 = time.monotonic()
    # One job per speed and road (its realisations share one stop time), the longest first
    # (map_tasks orders by cost), so that the workers stay busy to the end.
    keys = [(j, i) for i in range(len(speeds_kmh)) for j in range(len(roads))]
    items = []
    for j, i in keys:
        lead, record, plan = plans[(j, i)]
        p = {**base, **roads[j].params, "V": speeds_kmh[i] / 3.6,
             **(plan.run_params() if plan is not None else {"lead_in": lead})}
        items.append((realizations(p, realizations_per_point), lead / p["V"] + record))
    finished = [0]

    def done(index, outcomes):
        finished[0] += 1
        elapsed = time.monotonic() - t0
        j, i = keys[index]
        log(f"[{finished[0]}/{len(items)}] {roads[j].text} at {speeds_kmh[i]:g} km/h: "
            f"{len(items[index][0])} runs of {items[index][1]:.4g} s ({elapsed:.1f} s, ETA "
            f"{elapsed / finished[0] * (len(items) - finished[0]):.0f} s)")

    outcomes = map_tasks(executor, runs_job, items, on_done=done,
                         cost=lambda item: item[1] * len(item[0]))
    points = {}
    for index, (j, i) in enumerate(keys):
        lead, record, plan = plans[(j, i)]
        summary, error = summarize(outcomes[index], items[index][0][0])
        v = speeds_kmh[i]
        points[(j, i)] = SpeedPoint(roads[j].text, float(v), summary, error,
                                    exact_figures({**base, **roads[j].params, "V": v / 3.6}),
                                    lead_in_m=lead, record_s=record,
                                    plan=plan.to_dict() if plan is not None else None)
    study.points = [points[(j, i)] for j in range(len(roads)) for i in range(len(speeds_kmh))]
    study.wall_time_s = time.monotonic() - t0
    return study
