"""One simulation of the FMU (``halftruck simulate``): the run's limits, its realisations on a
random road, and its record. Writing its files is :mod:`halftruck.reports.simulation`."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from halftruck_phys.parameters import PARAM_BY_NAME, ROAD_DURATION, ROAD_NAMES, defaults

from halftruck.core.errors import UsageError
from halftruck.core.modes import mode_of
from halftruck.fmu.runner import FmuRunner
from halftruck.model.realizations import against_exact, is_random, realizations, summarize
from halftruck.model.record_plan import RecordPlan, RecordPlanError, plan_record
from halftruck.model.road_spec import check_covers
from halftruck.records.simulation import SimulationRun
from halftruck.reports.comfort import comfort_sentence

#: Longest simulated time one run accepts [s] (a day), and most values (samples times the
#: time and every output) one recorded run holds: 160 MB as float64, about 0.4 GB as CSV.
MAX_DURATION = 86400.0
MAX_VALUES = 20_000_000


def check_duration(duration: float, what: str) -> None:
    """Refuse a run longer than :data:`MAX_DURATION` (``what`` names it in the message)."""
    if duration > MAX_DURATION:
        raise UsageError(f"{what} {duration:g} s must be at most {MAX_DURATION:g} s")


@dataclass
class SimulationResult:
    """One simulation: the first realisation's series, every realisation's indices.

    Attributes
    ----------
    run : SimulationRun
        The first (or only) realisation, with its series.
    road : str
        The road's name or specification.
    duration : float
        Simulated time [s], the lead-in included.
    realizations : int
        Realisations simulated (1 on a deterministic road).
    summary : dict or None
        Index -> pooled ``{"mean", "ci95", "realizations", "pooled"}`` over the realisations
        (None for one).
    comfort : str
        The ISO 2631-1 sentence of the first realisation.
    plan : RecordPlan or None
        The lead-in and record on a random road.
    exact : dict or None
        The exact stationary figures of a linear design on an ISO road.
    """

    run: SimulationRun
    road: str
    duration: float
    realizations: int = 1
    summary: dict | None = None
    comfort: str = ""
    plan: RecordPlan | None = None
    exact: dict | None = None

    @property
    def estimates(self) -> dict:
        """The pooled figures (one realisation: its indices, without intervals)."""
        if self.summary is not None:
            return self.summary
        return {name: {"mean": v, "ci95": None, "realizations": 1}
                for name, v in self.run.indices.items()}

    @property
    def comparison(self) -> dict:
        """:func:`~halftruck.model.realizations.against_exact` of the pooled figures."""
        return against_exact(self.estimates, self.exact)

    def to_dict(self) -> dict:
        """``indices.json``."""
        record = {"duration": self.duration, "mode": mode_of(self.run.params),
                  **self.run.to_dict(), "iso_2631_1": self.comfort}
        if self.summary is not None:
            record.update({"indices": self.summary, "first_realization": self.run.indices})
        if self.plan is not None:
            record["record"] = self.plan.to_dict()
        if self.exact is not None:
            record.update({"exact_stationary": self.exact, "against_exact": self.comparison})
        return record


def plan_simulation(params: dict, spec, duration: float | None, interval: float, *,
                    lead_in: float | None = None, length: float | None = None,
                    realizations_count: int = 1, twin: bool = True) -> tuple:
    """``(params, road name, duration, plan)`` of a run on road ``spec`` (a RoadSpec, or None
    for the parameters' own road), checked against the run limits before anything runs;
    ``twin``: the linear twin's stationary start and control variate on a random road.

    ``duration`` [s] or ``length`` [m] is the analysed record after the lead-in ``lead_in``
    [m] (a ``lead_in`` among ``params`` counts as given). On a random road the lead-in and the
    record default to :func:`~halftruck.model.record_plan.plan_record`'s for
    ``realizations_count`` realisations (``plan``, else None); elsewhere the lead-in defaults
    to 0 and the record to the road's duration (:data:`ROAD_DURATION`). The returned
    ``duration`` is the whole run's, lead-in included."""
    params = dict(params)
    if spec is not None:
        params.update(spec.params)
        road, default_duration = spec.text, spec.duration
    else:
        road = ROAD_NAMES[params.get("road", PARAM_BY_NAME["road"].default)]
        default_duration = ROAD_DURATION[road]
    if duration is not None and length is not None:
        raise UsageError("--length and --duration exclude each other: give one")
    if lead_in is None and "lead_in" in params:
        lead_in = params["lead_in"]
    full = {**defaults(), **params}
    plan = None
    try:
        if is_random(full):
            plan = plan_record(full, realizations_count, lead_in=lead_in, length=length,
                               duration=duration, twin=twin)
            lead_in, duration = plan.lead_in_m, plan.duration
        else:
            lead_in = float(lead_in or 0.0)
            record = length / full["V"] if length is not None else duration or default_duration
            duration = lead_in / full["V"] + record
    except RecordPlanError as exc:
        raise UsageError(str(exc)) from None
    params["lead_in"] = lead_in
    if plan is not None:
        params.update(plan.run_params())
    check_duration(duration, "the run (lead-in and record)")
    if interval > duration:
        raise UsageError(f"--interval {interval:g} s exceeds --duration {duration:g} s")
    from halftruck_phys.model import OUTPUTS

    columns = len(OUTPUTS) + 1
    if duration / interval * columns > MAX_VALUES:
        raise UsageError(f"--interval {interval:g} s over --duration {duration:g} s records "
                         f"{duration / interval:.3g} samples of {columns} values; at most "
                         f"{MAX_VALUES:.0e} values are held: raise --interval to at least "
                         f"{duration * columns / MAX_VALUES:.3g} s")
    if spec is not None:
        speed = params.get("V", PARAM_BY_NAME["V"].default)
        check_covers(spec, speed * duration, f"{duration:g} s at {speed * 3.6:g} km/h",
                     params.get("road_dx", PARAM_BY_NAME["road_dx"].default))
    return params, road, duration, plan


def simulate(fmu: Path, params: dict, road: str, duration: float, interval: float,
             k: int, plan: RecordPlan | None = None) -> SimulationResult:
    """Run ``params`` for ``duration`` [s], sampled every ``interval`` [s]; on a random road
    ``k`` realisations (the series of the first, the indices of all, pooled), with the exact
    stationary figures beside them for a linear design on an ISO road."""
    from halftruck.model.spectral import exact_figures

    full = {**defaults(), **params}
    k = k if is_random(full) else 1
    with FmuRunner(fmu) as runner:
        run = runner.run(params, duration, output_interval=interval)
        others = [(runner.run(p, duration, outputs=()).indices, "")
                  for p in realizations(full, k)[1:]]
    summary = summarize([(run.indices, ""), *others], full)[0] if k > 1 else None
    record = duration - float(full["lead_in"]) / float(full["V"])
    return SimulationResult(run=run, road=road, duration=duration, realizations=k,
                            summary=summary, comfort=comfort_sentence(run.indices, record),
                            plan=plan, exact=exact_figures(full))
