"""How much random road a run drives: the lead-in before its analysed record, and that record's
length, so that its figures estimate the stationary response.

**The lead-in.** A run starts at rest (or at the static equilibrium) and its response to a
random road builds up as its slowest mode settles: the start's influence on the response decays
as ``exp(-t / T)``, ``T = 1 / min(zeta omega)`` the slowest decay time of the design linearised
about the mode's equilibrium (:func:`slowest_decay`; the ISO 2631-1 Wk filter's own modes and
MTVV's 1-s running mean count too). The study's Table 3 truck has a 0.47-Hz body mode at 1.9 %
damping: ``T`` = 18 s. The FMU's ``lead_in`` makes every index count only after
:data:`LEAD_IN_TIME_CONSTANTS` such decay times of driving, when the start's share of a
variance is below ``exp(-2 x 4)`` = 3.4e-4, far below any figure's statistical error.

**The record.** A variance estimated from a record of length ``L`` of a Gaussian process has
the relative standard deviation ``1 / sqrt(B_e L)``, ``B_e`` the signal's equivalent bandwidth
in cycle/m (:mod:`halftruck.model.spectral`); pooled over ``K`` realisations
(:mod:`halftruck.model.realizations`) it is ``1 / sqrt(K B_e L)``, and a standard deviation's
(the DLC's) half that. The record is made long enough that the pooled DLC's relative standard
error is at most the target :data:`POOLED_ERROR` (2.5 %: a 95 % interval of about +-5 %), taking
``B_e`` as the narrowest of the wheel loads' and tyre forces' (the DLC's and the road damage's
signals) of the linearised design on its ISO 8608 road; at least :data:`MIN_LENGTH` (several of
the longest ISO waves, 90 m). The study's own random road (eqs. 8-9) has no spectral figures
here: its record is :data:`RANDOM_ROAD_LENGTH`.

An optimiser judges its designs on a few common realisations and needs their ranking, not their
absolute figures (common random numbers make differences far less noisy than either figure):
its target is :data:`OPTIMIZE_POOLED_ERROR`, over the slowest and narrowest design its bounds
allow (:func:`plan_over`).

**The stationary start and the control variate** (:mod:`halftruck_phys.twin`). The linear twin
drives the planned lead-in alone, exactly and at a fraction of the full model's cost
(``twin_lead_in``), and hands its state over; the full model then drives only what its
nonlinearity needs to settle: the mismatch between the two models' states decays as the
slowest mode does. How large it is at the hand-over depends on the design; the plan assumes
the worst, :data:`MISMATCH_SHARE` = 1 of a figure's variance (as much as a start from rest:
measured 1.2 for Table 4's cubic springs with 5 kN s/m dampers, whose stiffening detunes a
0.35 %-damped body mode, tests/test_control_variates.py), so the full model drives
:data:`TWIN_LEAD_IN_TIME_CONSTANTS` decay times, which leave a bias below ``exp(-5)`` of a
variance at the record's start, falling from there (:meth:`RecordPlan.start_bias`). A linear
design that keeps its tyres on the road (a pull fraction below :data:`PULL_NEGLIGIBLE`) *is*
its twin: it drives only :data:`SETTLE_TIME` for MTVV's running mean and a record of
:data:`OWN_TWIN_RECORD` (its figures are exact; the record gives the maxima and checks that
no tyre leaves the road), and an optimiser then needs only :data:`OWN_TWIN_REALIZATIONS` of it
per design. On an ISO 8608 road the
figures are control-variate estimates (:mod:`halftruck.model.realizations`) whose variance is
the residuals': the record is planned for :data:`ASSUMED_REDUCTION` times less variance than a
plain mean (measured 3.3-4.7x for the strongly nonlinear Table 4 design with 5 kN s/m dampers,
far more for mildly nonlinear ones), and the reports give the interval the residuals actually
had.

A user's ``--lead-in`` and ``--length`` / ``--duration`` override these (a given lead-in is the
full model's own, with no stationary start); :meth:`RecordPlan.warning`
says in one line where the choice leaves the estimate biased by more than its statistical error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from halftruck_phys.comfort import MTVV_TAU
from halftruck_phys.parameters import PARAM_BY_NAME, ROAD_ISO, defaults

from halftruck.records.serial import Record

#: Decay times of driving before the analysed record: the start's share of a variance-type
#: figure is then at most exp(-8) = 3.4e-4.
LEAD_IN_TIME_CONSTANTS = 4.0
#: The lead-in is rounded up to a whole number of these [m] (runs of similar designs share
#: their stop time, so they batch together).
LEAD_IN_STEP = 50.0
#: Target relative standard error of a pooled DLC (a standard deviation) over K realisations.
POOLED_ERROR = 0.025
#: The same for the designs an optimiser ranks on its few common realisations.
OPTIMIZE_POOLED_ERROR = 0.1
#: Shortest analysed record [m]: several of the longest ISO 8608 waves (90 m).
MIN_LENGTH = 500.0
#: Longest analysed record the planner chooses [m]; a longer one can be asked for.
MAX_LENGTH = 100_000.0
#: The record of the study's random road (no spectral figures to plan it from) [m].
RANDOM_ROAD_LENGTH = 2000.0
#: Slowest decay time [s] a record is planned for over several designs: a design slower than
#: this (a paper-mode cubic spring with almost no linear stiffness, linearised about zero) is
#: left out of the plan, which says so in its notes; its figures may then not be stationary.
MAX_PLANNED_DECAY = 60.0
#: Decay times the full model drives after the twin's hand-over (a nonlinear design).
TWIN_LEAD_IN_TIME_CONSTANTS = 2.5
#: Largest share of a figure's variance the two models' mismatch holds at the hand-over.
MISMATCH_SHARE = 1.0
#: What the full model drives after the hand-over at least [s]: three of MTVV's running-mean
#: time constants (the Wk filter's states are handed over, MTVV's mean square is not; the
#: wheels' fast motion the twin's virtual steps misfollow is gone in a tenth of a second).
SETTLE_TIME = 3.0 * MTVV_TAU
#: Pull fraction of a linear tyre (spectral, Q(1 / DLC)) below which no lift-off is expected
#: over any planned record.
PULL_NEGLIGIBLE = 1e-7
#: Variance reduction the record plan assumes of a control-variate estimate of a design that
#: is not its own twin: below the least measured (3.3, the strongly nonlinear Table 4 springs
#: with 5 kN s/m dampers on ISO C; 35-130 for the mildly nonlinear default), so that such a
#: design's intervals still reach the plain plan's precision.
ASSUMED_REDUCTION = 3.0
#: The record of a design that is its own twin [s] (the study's sine-road record).
OWN_TWIN_RECORD = 10.0
#: Realisations an optimiser runs each design on when every design is its own twin.
OWN_TWIN_REALIZATIONS = 1
#: The signals whose bandwidths set the record: the DLC's wheel loads, road damage's forces.
BANDWIDTH_SIGNALS = ("F_wf", "F_wr", "F_tf", "F_tr")


class RecordPlanError(ValueError):
    """A lead-in or length the planner cannot use; the message names the flag."""


@dataclass
class RecordPlan(Record):
    """The lead-in and analysed record of a run (or of every run of a study).

    Attributes
    ----------
    lead_in_m : float
        Road driven before the analysed record [m] (the FMU's ``lead_in``).
    length_m : float
        Analysed record [m].
    speed : float
        Forward speed [m/s].
    decay_time_s : float
        Slowest decay time of the linearised design(s) [s] (inf: a mode that does not decay).
    mode_hz : float
        Damped frequency of that mode [Hz] (0: an overdamped mode).
    damping_ratio : float
        Its damping ratio.
    realizations : int
        Realisations the record was planned for.
    bandwidth_per_m : float or None
        Narrowest equivalent bandwidth of :data:`BANDWIDTH_SIGNALS` [cycle/m] (None: no
        spectral figures for this road).
    target : float
        Target relative standard error of the pooled DLC.
    lead_in_given, length_given : bool
        Whether the user chose them.
    """

    lead_in_m: float
    length_m: float
    speed: float
    decay_time_s: float
    mode_hz: float
    damping_ratio: float
    realizations: int
    bandwidth_per_m: float | None
    target: float
    lead_in_given: bool = False
    length_given: bool = False
    notes: list = field(default_factory=list)
    #: Of ``lead_in_m``, what the linear twin drives alone before the hand-over [m] (0: no
    #: stationary start).
    twin_lead_in_m: float = 0.0
    #: Whether the runs carry the linear twin as control variate (an ISO 8608 road).
    control_variate: bool = False
    #: Whether every design planned for is its own twin on this road (linear, no lift-off).
    linear: bool = False
    #: Variance reduction of the estimates the record was planned for (1: plain means).
    reduction: float = 1.0

    @property
    def full_lead_in_m(self) -> float:
        """What the full model drives before the record [m]."""
        return self.lead_in_m - self.twin_lead_in_m

    def run_params(self) -> dict:
        """The FMU parameters that carry out this plan (before the record's stop time)."""
        out = {"lead_in": self.lead_in_m}
        if self.twin_lead_in_m > 0.0:
            out["twin_lead_in"] = self.twin_lead_in_m
        if self.control_variate:
            out["twin"] = True
        return out

    @property
    def lead_in_s(self) -> float:
        """The lead-in's time [s]."""
        return self.lead_in_m / self.speed

    @property
    def duration(self) -> float:
        """Simulated time of a run [s]: the lead-in and the record."""
        return (self.lead_in_m + self.length_m) / self.speed

    @property
    def time_constants(self) -> float:
        """The lead-in in decay times."""
        return self.lead_in_s / self.decay_time_s if self.decay_time_s > 0 else math.inf

    def start_bias(self) -> float:
        """Largest relative shortfall of a variance over the record that the start can leave:
        ``s T / (2 t) (exp(-2 t_l / T) - exp(-2 (t_l + t) / T))`` for a difference from the
        stationary state that decays as the slowest mode (all of it in that mode: a bound),
        ``t_l`` the full model's own lead-in and ``s`` the share of the variance it holds at
        its start: 1 from rest, :data:`MISMATCH_SHARE` after the twin's hand-over, 0 for a
        design that is its own twin."""
        tau, t = self.decay_time_s, self.length_m / self.speed
        t_l = self.full_lead_in_m / self.speed
        if not math.isfinite(tau):
            return 1.0
        share = 1.0 if self.twin_lead_in_m == 0.0 else 0.0 if self.linear else MISMATCH_SHARE
        return share * tau / (2.0 * t) * (math.exp(-2.0 * t_l / tau)
                                          - math.exp(-2.0 * (t_l + t) / tau))

    def relative_error(self) -> float | None:
        """Relative standard error of the pooled DLC over the planned realisations (None
        without a bandwidth)."""
        if self.bandwidth_per_m is None:
            return None
        return 0.5 / math.sqrt(self.realizations * self.bandwidth_per_m * self.length_m
                               * self.reduction)

    def warning(self) -> str:
        """One line when the record leaves a DLC biased by more than its statistical error
        (a user's short lead-in; a mode that does not decay), else empty."""
        bias = 0.5 * self.start_bias()  # of a standard deviation
        error = self.relative_error()
        limit = 1.96 * error if error is not None else 0.01
        if bias <= limit:
            return ""
        need = planned_lead_in(self.decay_time_s, self.speed)
        return (f"the lead-in of {self.lead_in_m:g} m is {self.time_constants:.2g} decay times "
                f"of the slowest mode ({self.decay_time_s:.3g} s): the start can leave the DLC "
                f"up to {100 * bias:.2g} % low, more than its statistical error "
                f"({100 * limit:.2g} %); use --lead-in {need:g} or more")

    def cause(self) -> str:
        """The likely cause of an interval that excludes the exact value, in words."""
        if self.warning():
            return f"the lead-in ({self.lead_in_m:g} m, {self.time_constants:.2g} decay times)"
        return (f"the record ({self.length_m:g} m x {self.realizations} realisations; or a "
                f"nonlinearity the linear figures leave out, e.g. tyre lift-off)")

    def summary(self) -> str:
        """The plan in one line."""
        err = self.relative_error()
        text = (f"lead-in {self.lead_in_m:g} m ({self.time_constants:.2g} x the slowest decay "
                f"time {self.decay_time_s:.3g} s{', given' if self.lead_in_given else ''}"
                + (f"; the linear twin drives the first {self.twin_lead_in_m:g} m, the full "
                   f"model {self.full_lead_in_m:g} m" if self.twin_lead_in_m else "")
                + f"), record {self.length_m:g} m{' (given)' if self.length_given else ''}")
        if self.control_variate:
            text += (", figures exact (the design is its own linear twin)" if self.linear
                     else f", control-variate figures (planned for {self.reduction:g}x less "
                          f"variance)")
        if err is not None:
            text += (f", pooled DLC standard error {100 * err:.2g} % over {self.realizations} "
                     f"realisation{'s' if self.realizations != 1 else ''}")
        return text

    def to_dict(self) -> dict:
        out = super().to_dict()
        out.update({"duration_s": self.duration, "lead_in_s": self.lead_in_s,
                    "time_constants": self.time_constants,
                    "relative_error": self.relative_error(), "start_bias": self.start_bias()})
        return out

    @classmethod
    def from_dict(cls, data: dict) -> "RecordPlan":
        names = cls.__dataclass_fields__
        found = {k: v for k, v in data.items() if k in names}
        if found.get("decay_time_s") is None:  # JSON has no inf: a mode that does not decay
            found["decay_time_s"] = math.inf
        if found.get("reduction") is None:
            found["reduction"] = math.inf
        return cls(**found)


def planned_lead_in(decay_time: float, speed: float) -> float:
    """The lead-in [m] of a slowest decay time [s] at ``speed`` [m/s]:
    :data:`LEAD_IN_TIME_CONSTANTS` of them, rounded up to :data:`LEAD_IN_STEP` (inf for a
    mode that does not decay)."""
    if not math.isfinite(decay_time):
        return math.inf
    return math.ceil(LEAD_IN_TIME_CONSTANTS * decay_time * speed / LEAD_IN_STEP) * LEAD_IN_STEP


def slowest_decay(params: dict) -> tuple[float, float, float]:
    """``(T [s], frequency [Hz], damping ratio)`` of the slowest-decaying mode of ``params``
    linearised about the mode's equilibrium (the Wk filter's and MTVV's memory included).

    ``T = 1 / min(-Re(lambda))`` over the eigenvalues of the 8-state linearised motion.
    """
    from halftruck.model.reference import wk_state_space
    from halftruck.model.spectral import linearised_model, state_matrix

    lam = np.linalg.eigvals(state_matrix(linearised_model(params)))
    slow = lam[np.argmin(-lam.real)]
    rate = -float(slow.real)
    tau = 1.0 / rate if rate > 0 else math.inf
    filter_rate = float(np.min(-np.linalg.eigvals(wk_state_space()[0]).real))
    tau_filter = max(1.0 / filter_rate, MTVV_TAU)
    wn = abs(slow)
    if tau_filter > tau:
        return tau_filter, 0.0, 1.0
    return tau, abs(float(slow.imag)) / (2 * math.pi), rate / wn if wn > 0 else 1.0


def narrowest_bandwidth(params: dict) -> float | None:
    """The narrowest equivalent bandwidth of :data:`BANDWIDTH_SIGNALS` [cycle/m] of the
    linearised design on its ISO 8608 road (None on another road)."""
    p = {**defaults(), **params}
    if p["road"] != ROAD_ISO:
        return None
    from halftruck.model.spectral import linearised_figures

    found = linearised_figures(p, points_per_decade=400).bandwidth
    return min(found[name] for name in BANDWIDTH_SIGNALS)


def check_length(value: float | None, flag: str) -> float | None:
    """``value`` when it is a finite length or time > 0 (or None)."""
    if value is None:
        return None
    if isinstance(value, bool) or not (isinstance(value, (int, float)) and math.isfinite(value)
                                       and value > 0):
        raise RecordPlanError(f"{flag} {value!r} must be a finite number > 0")
    return float(value)


def check_lead_in(value: float | None) -> float | None:
    """``value`` when it is an allowed ``lead_in`` [m] (or None)."""
    if value is None:
        return None
    spec = PARAM_BY_NAME["lead_in"]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or spec.check(value):
        raise RecordPlanError(f"--lead-in {value!r} must be a road length in {spec.allowed()}")
    return float(value)


def plan_over(designs: list[dict], realizations: int, *, lead_in: float | None = None,
              length: float | None = None, duration: float | None = None,
              target: float = POOLED_ERROR, twin: bool = True) -> RecordPlan:
    """One record for every design of ``designs`` (parameter dicts on one random road and
    speed): the lead-in of the slowest, the length of the narrowest.

    Parameters
    ----------
    designs : list of dict
        Parameters over the defaults; the road and ``V`` of the first.
    realizations : int
        Realisations each design runs on (the pooled error's ``K``).
    lead_in : float, optional
        The lead-in [m] instead of the planned one.
    length, duration : float, optional
        The analysed record [m] or its time [s] instead of the planned one (not both).
    target : float
        Target relative standard error of the pooled DLC.
    twin : bool
        Plan the stationary start and, on an ISO 8608 road, the control variate (see the
        module); False: runs from rest with plain means.
    """
    lead_in = check_lead_in(lead_in)
    length = check_length(length, "--length")
    duration = check_length(duration, "--duration")
    if length is not None and duration is not None:
        raise RecordPlanError("--length and --duration exclude each other: give one")
    if not designs:
        raise RecordPlanError("no design to plan a record for")
    first = {**defaults(), **designs[0]}
    speed = float(first["V"])
    notes = []
    decays = [slowest_decay(d) for d in designs]
    if len(designs) > 1:
        kept = [i for i, found in enumerate(decays) if found[0] <= MAX_PLANNED_DECAY]
        if len(kept) < len(designs):
            notes.append(f"{len(designs) - len(kept)} of the {len(designs)} designs planned "
                         f"over decay slower than {MAX_PLANNED_DECAY:g} s when linearised and "
                         f"are left out: their figures may not be stationary")
        if not kept:
            raise RecordPlanError(f"every design decays slower than {MAX_PLANNED_DECAY:g} s "
                                  f"when linearised: give --lead-in")
        designs = [designs[i] for i in kept]
        decays = [decays[i] for i in kept]
    tau, mode_hz, zeta = max(decays, key=lambda found: found[0])
    bandwidths = [narrowest_bandwidth(d) for d in designs]  # None off an ISO 8608 road
    bandwidth = None if None in bandwidths else min(bandwidths)
    control_variate = bandwidth is not None and twin
    linear = control_variate and all(_own_twin(d) for d in designs)
    reduction = (math.inf if linear else ASSUMED_REDUCTION) if control_variate else 1.0
    given_length = length is not None or duration is not None
    if duration is not None:
        length = duration * speed
    if length is None:
        if bandwidth is None:
            length = RANDOM_ROAD_LENGTH
        elif linear:
            length = math.ceil(OWN_TWIN_RECORD * speed / 10.0) * 10.0
        else:
            need = 1.0 / (4.0 * target**2 * realizations * bandwidth * reduction)
            length = min(max(MIN_LENGTH, math.ceil(need / 100.0) * 100.0), MAX_LENGTH)
    given_lead_in = lead_in is not None
    twin_lead_in = 0.0
    if lead_in is None:
        if not math.isfinite(tau):
            raise RecordPlanError("a mode of the design does not decay (no stiffness or no "
                                  "damping on it): no lead-in makes its response stationary; "
                                  "give --lead-in")
        lead_in = planned_lead_in(tau, speed)
        if twin:
            # The twin drives the planned lead-in; the full model what its nonlinearity needs.
            own = SETTLE_TIME if linear else max(SETTLE_TIME, TWIN_LEAD_IN_TIME_CONSTANTS * tau)
            twin_lead_in = lead_in
            lead_in = twin_lead_in + math.ceil(own * speed / LEAD_IN_STEP) * LEAD_IN_STEP
    return RecordPlan(lead_in_m=float(lead_in), length_m=float(length), speed=speed,
                      decay_time_s=tau, mode_hz=mode_hz, damping_ratio=zeta,
                      realizations=int(realizations), bandwidth_per_m=bandwidth, target=target,
                      lead_in_given=given_lead_in, length_given=given_length, notes=notes,
                      twin_lead_in_m=float(twin_lead_in), control_variate=control_variate,
                      linear=linear, reduction=reduction)


def _own_twin(params: dict) -> bool:
    """Whether ``params`` is its own linear twin on its ISO road: linear springs, passive
    dampers and a linear tyre that would pull on the road for less than
    :data:`PULL_NEGLIGIBLE` of the time (paper mode's tyre is linear anyway)."""
    from halftruck.model.realizations import is_linear, twin_expectations

    p = {**defaults(), **params}
    if not is_linear(p):
        return False
    if not p["gravity"]:
        return True
    # The same (cached) exact figures its estimates will stand on.
    found = twin_expectations(p)
    return found is not None and max(found["pull_fraction_f"],
                                     found["pull_fraction_r"]) < PULL_NEGLIGIBLE


def plan_record(params: dict, realizations: int, **kw) -> RecordPlan:
    """:func:`plan_over` of one design."""
    return plan_over([params], realizations, **kw)
