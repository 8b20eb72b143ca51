"""The EU road-friendly suspension test (Council Directive 96/53/EC, Annex II), in simulation.

Annex II ("Conditions for the equivalence between non-air suspension and air suspension for the
vehicle's driving axle(s)") recognises a suspension as road-friendly when, during free transient
low-frequency vertical oscillation of the sprung mass above the driving axle with the suspension
at its maximum load (2.1):

* the mean damping ratio D is more than 20 % of critical (2.3),
* the damping ratio with all hydraulic dampers removed is not more than 50 % of D (2.4),
* the frequency of the sprung mass above the driving axle is not higher than 2.0 Hz (2.5).

Its section 3 defines the damping ratio from the heights of successive peaks of the trace in
the same direction, ``D = ln(A1 / A2) / (2 pi)``, estimated from as many cycles as can be
observed (here: the least-squares decrement of ln A over all compression peaks above 1 % of the
first, so that a beat between two body modes is averaged out instead of deciding D from one
pair), and the frequency from the time of as many cycles as can be observed; its section 4 the
test: the loaded
vehicle is (a) driven at 5 km/h off an 80 mm step, the oscillation after the driving axle's
wheels have left the step being analysed, or (b) pulled down by its chassis until the driving
axle load is 1.5 times its maximum static value and suddenly released, or (c) lifted by its
chassis 80 mm above the driving axle and suddenly dropped; a vertical displacement transducer
between driving axle and chassis, directly above the axle, gives the trace, and the time between
the first and second compression peaks gives the frequency.

Here the FMU runs each of the three excitations in preloaded mode (gravity on, the parameter set's
sprung mass taken as the maximum load), with the dampers fitted and with them removed
(``c_sf = c_sr = 0``; tyre damping stays). The trace is the vertical displacement of the sprung
mass directly above the rear (driving) axle, ``y_s - a2 theta``, about its final static level:
the oscillation 2.1 speaks of. (A real test reads it from the axle-to-chassis transducer, where
the axle barely moves at the body frequency; in this model the tyre is soft, 101 kN/m, and the
wheel-hop mode at ~3 Hz would overlay that transducer's trace.) How each excitation is
realised:

* **step**: ``road = 5`` on a written profile, level, then the 80 mm edge as the path of a
  0.5 m tyre rolling off it (a point contact cannot follow a sheer edge), at 5 km/h;
* **pull-down**: the run starts from the static deviation under the extra 0.5 x axle load on
  the chassis above the rear axle (``y_s0 .. y_ur0``) and is released at t = 0;
* **drop**: likewise from the deviation with the rear suspension extended by 80 mm.

Each run is one ``doStep`` over the record: the FMU samples the trace every
:data:`SAMPLE_INTERVAL` in its kernel as it integrates (``decay_interval``, ``decay_start``,
``decay_level``) and its ``decay_*`` outputs give the frequency, D and the viscous ratio, found
as :mod:`halftruck_phys.decay` documents (zero-phase 5 Hz low-pass, compression peaks refined
by parabolas, least-squares decrement over all peaks above 1 % of the first).

The verdict takes the highest measured frequency, the mean D over the tests that measured it
(the Annex's "mean damping ratio") and likewise the mean D with the dampers removed.

Reading of the Directive for a suspension that does not oscillate: the Annex measures D and the
frequency from the free oscillation's peaks, so a test whose trace shows fewer than two
compression peaks (above 1 % of the first) measured neither, and a suspension that does not
oscillate cannot show D > 0.2 by the Annex's method: it is not recognised as road-friendly. Such
a test's figures are None ("not measured", with the test and its peaks), never 0 Hz or D = inf.
The verdict has three outcomes (:func:`outcome_of`): :data:`PASS` (every condition measured and
met), :data:`FAIL` (a measured condition violated), :data:`NOT_MEASURED` (nothing measured
fails, but a condition could not be measured); ``passed`` is True only for PASS. The frequency
is judged on the test as the Directive runs it (dampers fitted); the undamped frequency is
reported, not judged. The test is defined at maximum load (2.1): a verdict at another ``load``
says it is not the Annex's. :func:`rear_body_mode` gives the
same quantities from the model linearised about the static equilibrium (tangent stiffness
``k + 3 k' d^2``): the cheap form used as optimisation constraints.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from halftruck_phys.parameters import DAMPING_PASSIVE, PARAM_BY_NAME, defaults
from halftruck_phys.statics import rear_held_deviation, rear_lift_force, static_wheel_loads

from halftruck.core.errors import SimulationFailure
from halftruck.model.profiles import STEP_HEIGHT, profile_text, step_off_profile
from halftruck.model.realizations import map_runs_by_stop
from halftruck.records.profile import RoadProfile
from halftruck.records.serial import jsonable

#: Annex II limits.
FREQUENCY_LIMIT = 2.0  # Hz, 2.5
DAMPING_LIMIT = 0.20  # fraction of critical, 2.3 (strictly more than)
REMOVED_RATIO_LIMIT = 0.5  # 2.4
#: Annex II section 4 excitations.
METHODS = ("step", "pull-down", "drop")
CREEP_SPEED = 5.0 / 3.6  # m/s
PULL_DOWN_FACTOR = 1.5
DROP_LIFT = 0.080  # m
#: Trace sampling and length after the excitation [s].
SAMPLE_INTERVAL = 2e-3
RECORD_TIME = 12.0
#: Level road before the step's edge [m].
STEP_RUN_UP = 1.0


def _step_profile(wheelbase: float, made: dict) -> tuple[RoadProfile, float]:
    """The step profile for ``wheelbase`` [m], by value (it travels with the runs to any
    worker), and the distance [m] where its edge ends; each wheelbase's is made once per batch
    (``made`` remembers them)."""
    if wheelbase not in made:
        # The front wheel must still be on the profile when the rear one's record ends.
        x, z = step_off_profile(STEP_RUN_UP, run_out=wheelbase + CREEP_SPEED * RECORD_TIME + 1.0)
        profile = RoadProfile(profile_text(x, z, "Directive 96/53/EC Annex II 80 mm step "
                                           "(rolled-off edge)"),
                              name=f"annex2_step_{wheelbase:g}m")
        made[wheelbase] = (profile, float(x[np.argmax(z <= -STEP_HEIGHT + 1e-12)]))
    return made[wheelbase]


class NotApplicable(ValueError):
    """An excitation the design cannot be given as the model sets it up (the message says
    why); the Annex asks for one of the three methods, so the others decide."""


def _test_setup(params: dict, method: str, made: dict) -> tuple[dict, float, float, float]:
    """FMU parameters, analysis start [s] and end [s] and final static level of the body above
    the rear axle [m] of one excitation."""
    p = {**params, "gravity": True}
    if method == "step":
        wheelbase = p["a1"] + p["a2"]
        profile, edge_end = _step_profile(wheelbase, made)
        t_start = (edge_end + wheelbase) / CREEP_SPEED  # the driving axle has left the step
        p.update({"road": 5, "road_file": profile, "V": CREEP_SPEED, "road_dx": 0.005})
        return _traced(p, t_start, t_start + RECORD_TIME, -STEP_HEIGHT)
    flat = {"road": 1, "y_r": 0.0}
    if method == "pull-down":
        extra = (PULL_DOWN_FACTOR - 1.0) * static_wheel_loads(p)[1]
        dev = rear_held_deviation(p, -extra)
    elif method == "drop":
        lift = rear_lift_force(p, DROP_LIFT)
        dev = rear_held_deviation(p, lift)
    else:
        raise ValueError(f"method {method!r} unknown; allowed: {', '.join(METHODS)}")
    for name in ("y_s0", "theta0", "y_uf0", "y_ur0"):
        spec = PARAM_BY_NAME[name]
        if spec.check(dev[name]):
            # A rear suspension so stiff that extending it by 80 mm takes a force that would
            # lift the wheel more than a metre (the tyre modelled as pulling on the road).
            raise NotApplicable(f"{method}: its initial deviation would be {name} = "
                                f"{dev[name]:.4g} {spec.unit}, outside {spec.allowed()}")
    p.update(flat)
    p.update({k: dev[k] for k in ("y_s0", "theta0", "y_uf0", "y_ur0")})
    return _traced(p, 0.0, RECORD_TIME, 0.0)


def _traced(p: dict, t_start: float, t_end: float, level: float):
    """``p`` with the FMU's free-decay trace switched on (sampled every
    :data:`SAMPLE_INTERVAL`, analysed from ``t_start``, about ``level``), and the record's end
    moved up to a whole number of samples (so that a host tracing the outputs samples where the
    FMU does)."""
    t_end = math.ceil(t_end / SAMPLE_INTERVAL - 1e-9) * SAMPLE_INTERVAL
    p.update({"decay_interval": SAMPLE_INTERVAL, "decay_start": t_start, "decay_level": level})
    return p, t_start, t_end, level


#: A free decay gives a frequency and a decrement from at least this many compression peaks.
MIN_PEAKS = 2


@dataclass
class DecayTest:
    """One simulated Annex II excitation and what its trace shows (the FMU's ``decay_*``
    outputs, :mod:`halftruck_phys.decay`); the trace itself only when it was recorded.

    With fewer than :data:`MIN_PEAKS` compression peaks the trace shows no oscillation to
    measure: ``frequency_hz``, ``damping_annex`` and ``damping_ratio`` are then ``None`` (not
    measured), never 0 Hz or infinite damping.
    """

    method: str
    dampers: str  # "fitted" or "removed"
    frequency_hz: float | None  # (n - 1) / (t_n - t_1) [Hz]; None: not measured
    damping_annex: float | None  # decrement / (2 pi), the Annex's D; None: not measured
    damping_ratio: float | None  # the exact viscous ratio of the same decrement
    peaks: int  # compression peaks behind the figures
    time: np.ndarray | None = field(default=None, repr=False)
    trace: np.ndarray | None = field(default=None, repr=False)  # low-passed, about the level [m]
    peak_times: np.ndarray | None = None
    peak_heights: np.ndarray | None = None

    @property
    def measured(self) -> bool:
        """Whether the trace oscillated enough to give a frequency and a damping."""
        return self.peaks >= MIN_PEAKS

    @property
    def label(self) -> str:
        """``"step (dampers fitted)"``: which test this is."""
        return f"{self.method} (dampers {self.dampers})"

    def reason(self) -> str:
        """Why the test measured nothing ("" when it did)."""
        from halftruck_phys.decay import PEAK_FLOOR  # imports numba: not at --help

        if self.measured:
            return ""
        return (f"{self.label} saw {self.peaks} compression peak{'' if self.peaks == 1 else 's'}"
                f" above {100 * PEAK_FLOOR:g} % of the first (a frequency and a damping need "
                f"{MIN_PEAKS})")

    @classmethod
    def from_outputs(cls, method: str, dampers: str, indices: dict) -> "DecayTest":
        """The test of one run from the FMU's ``decay_*`` outputs (whose placeholders with
        fewer than two peaks, 0 Hz and D = inf, are read as not measured)."""
        peaks = int(indices["decay_peaks"])
        if peaks < MIN_PEAKS:
            return cls(method, dampers, None, None, None, peaks)
        return cls(method, dampers, indices["decay_frequency"], indices["decay_damping"],
                   indices["decay_damping_ratio"], peaks)

    def to_dict(self) -> dict:
        out = {"method": self.method, "dampers": self.dampers, "measured": self.measured,
               "frequency_hz": self.frequency_hz, "damping_annex": self.damping_annex,
               "damping_ratio": self.damping_ratio, "peaks": self.peaks}
        if not self.measured:
            out["reason"] = self.reason()
        if self.peak_times is not None:
            out.update({"peak_times_s": self.peak_times, "peak_depths_m": self.peak_heights})
        return jsonable(out)


def rear_body_mode(params: dict, dampers: bool = True) -> dict:
    """The linearised mode that dominates the oscillation of the body above the rear axle after
    the drop test.

    The model is linearised about its static equilibrium under gravity (tangent stiffness
    ``k + 3 k' d^2`` at the static deflections); the drop test's initial deviation is split into
    the eigenvectors of the 8-state system and, among the oscillating modes below
    ``halftruck_phys.decay.LOWPASS_HZ`` (those whose peaks the measured trace shows), the one
    with the largest share of the motion above the rear axle is returned with its damped frequency,
    natural frequency, damping ratio and that share (``dominance``: its amplitude, with its
    conjugate's, over the sum of all modes'). No such mode: ``oscillatory`` False with the
    placeholders 0 Hz and damping ratio 1, which :func:`linear_verdict` judges as not measured.
    """
    p = {**defaults(), **params, "gravity": True}
    if not dampers:
        p.update({"c_sf": 0.0, "c_sr": 0.0})
    from halftruck.model.reference import ReferenceModel  # scipy: only for the linearised test
    from halftruck_phys.decay import LOWPASS_HZ  # compiles kernels: not at --help

    from halftruck.model.spectral import state_matrix

    rm = ReferenceModel(p)
    lam, vec = np.linalg.eig(state_matrix(rm, rm.tangent_stiffness(rm.q_eq)))
    dev = rear_held_deviation(p, rear_lift_force(p, DROP_LIFT))
    q_dev = np.array([dev["y_s0"], dev["theta0"], dev["y_uf0"], dev["y_ur0"]])
    x0 = np.concatenate([q_dev, np.zeros(4), rm.rest_linear_gas(q_dev)])
    coef = np.linalg.solve(vec, x0)
    above_rear_axle = np.array([1.0, -rm.body["a2"], 0.0, 0.0])  # y_s - a2 theta
    share = np.abs(above_rear_axle @ vec[:4, :] * coef)
    # The trace's peaks show the oscillating modes the low-pass keeps: an overdamped mode only
    # shifts the trace, wheel hop is filtered out.
    seen = (np.abs(lam.imag) > 1e-9 * np.abs(lam)) & (np.abs(lam.imag) / (2 * math.pi)
                                                      < LOWPASS_HZ)
    if not seen.any():
        return {"frequency_hz": 0.0, "natural_frequency_hz": 0.0, "damping_ratio": 1.0,
                "oscillatory": False, "dominance": 0.0}
    best = int(np.flatnonzero(seen)[np.argmax(share[seen])])
    lb = lam[best]
    wn = abs(lb)
    return {"frequency_hz": abs(lb.imag) / (2 * math.pi), "natural_frequency_hz": wn / (2 * math.pi),
            "damping_ratio": -lb.real / wn, "oscillatory": True,
            # with its conjugate, over all modes' shares
            "dominance": float(2.0 * share[best] / share.sum())}


#: The verdict's three outcomes: every condition measured and met; a measured condition
#: violated; nothing measured fails, but a condition could not be measured.
PASS, FAIL, NOT_MEASURED = "PASS", "FAIL", "NOT MEASURED"


def outcome_of(checks: dict) -> str:
    """:data:`PASS`, :data:`FAIL` or :data:`NOT_MEASURED` from checks whose ``passed`` is
    True, False or None (not measured): a measured violation fails whatever else is unknown."""
    states = [c["passed"] for c in checks.values()]
    if any(p is not None and not p for p in states):
        return FAIL
    return NOT_MEASURED if any(p is None for p in states) else PASS


def verdict_label(verdict: dict | None) -> str:
    """The outcome of a verdict record (:meth:`RoadFriendlyResult.verdict`, :func:`linear_verdict`,
    or one written before verdicts had an ``outcome``: then from its checks, a null value
    being not measured); ``"-"`` without a verdict. The one place reports read it from."""
    if not verdict:
        return "-"
    if verdict.get("outcome"):
        return verdict["outcome"]
    checks = verdict.get("checks") or {}
    values = [c.get("value", c.get("value_hz")) if isinstance(c, dict) else c
              for c in checks.values()]
    if verdict.get("passed") and any(v is None or (isinstance(v, float) and not math.isfinite(v))
                                     for v in values):
        return NOT_MEASURED
    return PASS if verdict.get("passed") else FAIL


def verdict_why(verdict: dict | None) -> str:
    """``"fails frequency; not measured: damping"``: the conditions behind a verdict record's
    outcome (a simulated verdict's ``checks`` or :func:`linear_verdict`'s g-values); "" when it
    passes."""
    if not verdict:
        return ""
    checks = verdict.get("checks") or {}
    failed = [n for n, c in checks.items()
              if (c.get("passed") is False if isinstance(c, dict) else c > 0.0)]
    unknown = [n for n, c in checks.items() if isinstance(c, dict) and c.get("passed") is None]
    parts = ([f"fails {', '.join(failed)}"] if failed else []) + (
        [f"not measured: {', '.join(unknown)}"] if unknown else [])
    if not unknown and verdict.get("not_measured"):
        parts.append(f"not measured ({verdict['not_measured']})")
    return "; ".join(parts)


def _largest_measurable_damping() -> float:
    """The largest D whose second compression peak the Annex's test still sees: ``exp(-2 pi
    D)`` of the first at :data:`halftruck_phys.decay.PEAK_FLOOR`, ``D = ln(1 / floor) / 2 pi``
    (0.733 at 1 %; viscous ratio 0.591)."""
    from halftruck_phys.decay import PEAK_FLOOR  # imports numba: not at --help

    return math.log(1.0 / PEAK_FLOOR) / (2.0 * math.pi)


def _ratio_of_annex_damping(d: float) -> float:
    """The viscous ratio ``zeta = D / sqrt(1 + D^2)`` of an Annex D (the inverse of
    :func:`annex_damping`)."""
    return d / math.sqrt(1.0 + d * d)


def linear_verdict(params: dict) -> dict:
    """Annex II's verdict from the linearised model (:func:`rear_body_mode` with the dampers
    fitted and removed): frequency [Hz], D and D without dampers, the three conditions as
    ``g <= 0`` values (``checks``, the optimiser's ``--road-friendly`` constraints), the
    ``outcome`` (:func:`outcome_of`) and ``passed`` (outcome PASS). Costs two eigen-analyses,
    no simulation.

    The Annex measures D and the frequency from the free oscillation's peaks: a mode damped so
    much that its second compression peak falls under the test's 1 % floor
    (``D > ln(100) / 2 pi = 0.733``), or no oscillating mode at all, shows the test nothing to
    measure and so cannot show D > 0.2: such a design does not pass. ``rf_damping`` is
    therefore a band, ``0.2 < D <= 0.733``, continuous in the viscous ratio zeta up to critical
    damping (where a design with no oscillating mode stays), so that the GA, DE and COBYLA can
    follow it back into the band; ``rf_removed`` compares the two D's capped at 0.733, the
    largest a test can measure.
    """
    fitted = rear_body_mode(params, dampers=True)
    removed = rear_body_mode(params, dampers=False)
    d_max = _largest_measurable_damping()
    zeta_max = _ratio_of_annex_damping(d_max)

    def measurable(mode: dict) -> bool:
        return mode["oscillatory"] and annex_damping(mode["damping_ratio"]) <= d_max

    d_fitted = annex_damping(fitted["damping_ratio"])
    d_removed = annex_damping(removed["damping_ratio"])
    zeta_floor = _ratio_of_annex_damping(DAMPING_LIMIT)
    checks = {
        "rf_frequency": (fitted["frequency_hz"] - FREQUENCY_LIMIT) / FREQUENCY_LIMIT,
        # Too little damping below, too much to measure above, both in the viscous ratio
        # (finite, continuous up to zeta = 1), normalised by the band's lower end.
        "rf_damping": max(zeta_floor - fitted["damping_ratio"],
                          fitted["damping_ratio"] - zeta_max) / zeta_floor,
        # Normalised by the limit's value at the smallest allowed D, so it stays finite.
        "rf_removed": ((min(d_removed, d_max) - REMOVED_RATIO_LIMIT * min(d_fitted, d_max))
                       / (REMOVED_RATIO_LIMIT * DAMPING_LIMIT)),
    }
    seen, seen_removed = measurable(fitted), measurable(removed)
    states = {"frequency": bool(checks["rf_frequency"] <= 0.0) if seen else None,
              "damping": bool(checks["rf_damping"] <= 0.0) if seen else None,
              "dampers_removed": (bool(checks["rf_removed"] <= 0.0) if seen and seen_removed
                                  else None)}
    outcome = outcome_of({k: {"passed": v} for k, v in states.items()})
    why = [f"linearised, dampers {name}: "
           + ("no oscillating body mode" if not mode["oscillatory"] else
              f"D = {annex_damping(mode['damping_ratio']):.3g}, the second compression peak "
              f"under the {100 * math.exp(-2 * math.pi * d_max):.3g} % floor")
           for name, mode, ok in (("fitted", fitted, seen), ("removed", removed, seen_removed))
           if not ok]
    return {"method": "linearised", "outcome": outcome, "passed": outcome == PASS,
            "frequency_hz": fitted["frequency_hz"] if seen else None,
            "damping": d_fitted if seen else None,
            "damping_removed": d_removed if seen_removed else None,
            "frequency_removed_hz": removed["frequency_hz"] if seen_removed else None,
            "not_measured": "; ".join(why), "checks": checks}


def linear_checks(params: dict) -> dict:
    """Annex II's three conditions from :func:`linear_verdict`, as ``g <= 0`` values:
    frequency, damping (a band: enough to pass, not so much that the test sees no second
    peak) and removed-damper ratio (the optimiser's ``--road-friendly``)."""
    return linear_verdict(params)["checks"]


def annex_damping(zeta: float) -> float:
    """The Annex's ``D = ln(A1/A2) / (2 pi)`` of a viscous mode of damping ratio ``zeta``:
    ``zeta / sqrt(1 - zeta^2)`` (its decrement is ``2 pi zeta / sqrt(1 - zeta^2)``); a mode at
    or above critical damping has no second peak: inf, which no test measures (callers judge
    it as not measured, never as a pass)."""
    return zeta / math.sqrt(1.0 - zeta * zeta) if zeta < 1.0 else math.inf


#: Constraint names of :func:`linear_checks`.
LINEAR_CONSTRAINTS = ("rf_frequency", "rf_damping", "rf_removed")

#: The load fraction (parameter ``load``) the Annex defines its test at: maximum load (2.1).
ANNEX_LOAD = 1.0


def _measured_by(tests: list) -> str:
    """``"step 3, pull-down 2 peaks"``: the tests behind a figure and their peaks."""
    return ", ".join(f"{t.method} {t.peaks}" for t in tests) + " peaks"


def _check(value, limit, passed, tests: list, unit: str = "") -> dict:
    """One condition: its value and limit (None: not measured), whether it holds (None: not
    measured), the tests that measured it and those that could not, with why."""
    measured = [t for t in tests if t.measured]
    out = {f"value{unit}": value, f"limit{unit}": limit,
           "passed": None if value is None or limit is None else bool(passed),
           "measured_by": [t.label for t in measured],
           "peaks": {t.label: t.peaks for t in tests},
           "not_measured": [t.reason() for t in tests if not t.measured]}
    if out["passed"] is None:
        out["reason"] = ("; ".join(out["not_measured"]) if value is None
                         else "its limit (50 % of D) is not measured")
    return out


@dataclass
class RoadFriendlyResult:
    """The Annex II verdict for one suspension, with the simulated tests behind it.

    ``frequency_hz`` is the highest measured frequency with the dampers fitted, ``damping_mean``
    the mean D over the fitted tests that measured it, ``damping_removed`` likewise with the
    dampers removed, ``frequency_removed_hz`` the highest undamped frequency (reported, not
    judged: the Annex judges the test as run); None where no test measured it. ``outcome`` is
    :data:`PASS`, :data:`FAIL` or :data:`NOT_MEASURED`; ``passed`` is True only for PASS.
    """

    params: dict
    tests: list
    frequency_hz: float | None
    damping_mean: float | None
    damping_removed: float | None
    checks: dict
    passed: bool
    modal: dict
    model: str = ""
    note: str = ""
    outcome: str = ""
    frequency_removed_hz: float | None = None

    @property
    def load(self) -> float:
        """The load fraction the test ran at (parameter ``load``; 1: the Annex's)."""
        return float(self.params.get("load", ANNEX_LOAD))

    def load_note(self) -> str:
        """What the verdict is at a load other than the Annex's maximum load ("" at it)."""
        if self.load == ANNEX_LOAD:
            return ""
        return (f"at load = {self.load:g} (1 is laden), not the Annex's maximum load (its "
                f"section 2.1): not the Annex's verdict")

    def to_dict(self) -> dict:
        from halftruck.records.suspension import fitted_suspension

        return jsonable({
            "standard": "Council Directive 96/53/EC, Annex II (sections 2-4)",
            # The test is defined at maximum load under gravity: always the preloaded truck.
            "mode": "preloaded", "load": self.load, "annex_load": not self.load_note(),
            "load_note": self.load_note(), "outcome": self.outcome, "passed": self.passed,
            "frequency_hz": self.frequency_hz, "damping_mean": self.damping_mean,
            "damping_removed": self.damping_removed,
            "frequency_removed_hz": self.frequency_removed_hz, "measurement": self.measurement(),
            "checks": self.checks, "suspension": fitted_suspension(self.params),
            "tests": [t.to_dict() for t in self.tests], "linearised": self.modal,
            "params": self.params, "model": self.model, "note": self.note})

    def verdict(self) -> dict:
        """The verdict and its figures without the traces (for ``result.json`` and reports)."""
        d = self.to_dict()
        return {k: d[k] for k in ("standard", "load", "annex_load", "load_note", "outcome",
                                  "passed", "frequency_hz", "damping_mean", "damping_removed",
                                  "frequency_removed_hz", "measurement", "checks",
                                  "linearised", "note")}

    def measurement(self) -> str:
        """Which tests and how many peaks each figure rests on."""
        fitted = [t for t in self.tests if t.dampers == "fitted"]
        removed = [t for t in self.tests if t.dampers == "removed"]
        return (f"dampers fitted: {_measured_by(fitted)}; dampers removed: "
                f"{_measured_by(removed)} (a figure needs {MIN_PEAKS})")

    def summary(self) -> str:
        """One line: the outcome, the three figures with the tests behind them (or why they
        were not measured), the undamped frequency, and the load when it is not the Annex's."""
        def figure(name, value, text, check):
            if value is None:
                return f"{name} not measured"
            return f"{name} {text} ({check})"

        f, d, r = self.frequency_hz, self.damping_mean, self.damping_removed
        parts = [figure("frequency", f, f"{f:.3f} Hz" if f is not None else "",
                        f"<= {FREQUENCY_LIMIT:g}"),
                 figure("mean damping", d, f"{100 * d:.1f} %" if d is not None else "",
                        f"> {100 * DAMPING_LIMIT:g} %"),
                 figure("dampers removed", r, f"{100 * r:.1f} %" if r is not None else "",
                        f"<= {100 * REMOVED_RATIO_LIMIT:g} % of D"
                        + ("" if d is not None else ", D not measured"))]
        line = f"{self.outcome}: {', '.join(parts)}"
        if self.frequency_removed_hz is not None:
            line += f"; undamped {self.frequency_removed_hz:.3f} Hz (not judged)"
        line += f"; from {self.measurement()}"
        if self.load_note():
            line += f"; {self.load_note()}"
        return line


def road_friendly_tests(executor, designs: list[dict], traces: bool = False
                        ) -> list[RoadFriendlyResult]:
    """Run the Annex II test of each parameter dict (every FMU parameter, SI) as one batch.

    Six runs per design (three excitations, dampers fitted and removed), each one ``doStep``
    whose FMU records the free-decay trace every :data:`SAMPLE_INTERVAL` in its kernel and
    gives the frequency and damping as its ``decay_*`` outputs. ``traces``: sample the
    outputs every :data:`SAMPLE_INTERVAL` too, for a figure of the traces and their peaks
    (the figures still come from the FMU's outputs).

    Raises
    ------
    RoadFriendlyError
        When a run fails, with the FMU's reason.
    """
    # The test drives its own roads from rest: a design's random-road record plan (its lead-in
    # and linear twin) does not apply to it.
    fulls = [{**defaults(), **d, "lead_in": 0.0, "twin": False, "twin_lead_in": 0.0}
             for d in designs]
    setups = []
    made: dict = {}
    skipped: list[dict] = [{} for _ in fulls]
    for i, full in enumerate(fulls):
        for dampers in ("fitted", "removed"):
            base = dict(full)
            if dampers == "removed":
                # No dampers at all: a semi-active truck's law has nothing left to set.
                base.update({"c_sf": 0.0, "c_sr": 0.0, "damping": DAMPING_PASSIVE})
            for method in METHODS:
                try:
                    p, t0, t1, level = _test_setup(base, method, made)
                except NotApplicable as exc:
                    skipped[i].setdefault(method, str(exc))
                    continue
                setups.append((i, method, dampers, p, t0, t1, level))
    if traces:
        outcomes = executor.map_traces([(s[3], s[5]) for s in setups], SAMPLE_INTERVAL,
                                       ("y_s", "theta"))
    else:
        outcomes = map_runs_by_stop(executor, [(s[3], s[5]) for s in setups])
    tests: list[list[DecayTest]] = [[] for _ in fulls]
    for (i, method, dampers, p, t0, t1, level), (out, error) in zip(setups, outcomes):
        if out is None:
            raise RoadFriendlyError(f"Annex II {method} test (dampers {dampers}) failed: {error}")
        test = DecayTest.from_outputs(method, dampers, out["indices"] if traces else out)
        if traces:
            _attach_trace(test, out, p, t0, level)
        tests[i].append(test)
    return [_verdict(full, ts, skip) for full, ts, skip in zip(fulls, tests, skipped)]


def _attach_trace(test: DecayTest, trace: dict, p: dict, t0: float, level: float) -> None:
    """The low-passed trace from the analysis start and its compression peaks, for the
    figure: the FMU's own analysis (:func:`halftruck_phys.decay.decay_test`) of the sampled
    outputs."""
    from halftruck_phys.decay import decay_test

    t = trace["time"]
    above = trace["series"]["y_s"] - p["a2"] * trace["series"]["theta"] - level
    seen = decay_test(above, len(above), float(t[0]), SAMPLE_INTERVAL, t0, keep=True)
    test.time = t[len(t) - len(seen["filtered"]):]
    test.trace = np.array(seen["filtered"])
    test.peak_times = np.array(seen["peak_times"])
    test.peak_heights = np.array(seen["peak_depths"])


def road_friendly_test(executor, params: dict, traces: bool = False) -> RoadFriendlyResult:
    """:func:`road_friendly_tests` of one design."""
    return road_friendly_tests(executor, [params], traces)[0]


class RoadFriendlyError(SimulationFailure, RuntimeError):
    """A simulation of the Annex II test failed; the message has the FMU's reason."""


def _verdict(full: dict, tests: list, skipped: dict | None = None) -> RoadFriendlyResult:
    """The verdict from the tests that measured something: the highest measured frequency and
    the mean D over the tests that measured it (dampers fitted, and removed); a condition no
    test measured is not measured (:data:`NOT_MEASURED`), never 0 Hz or infinite damping."""
    fitted = [t for t in tests if t.dampers == "fitted"]
    removed = [t for t in tests if t.dampers == "removed"]
    seen = [t for t in fitted if t.measured]
    seen_removed = [t for t in removed if t.measured]
    freq = max(t.frequency_hz for t in seen) if seen else None
    d_mean = float(np.mean([t.damping_annex for t in seen])) if seen else None
    d_removed = (float(np.mean([t.damping_annex for t in seen_removed])) if seen_removed
                 else None)
    f_removed = max(t.frequency_hz for t in seen_removed) if seen_removed else None
    removed_limit = REMOVED_RATIO_LIMIT * d_mean if d_mean is not None else None
    checks = {
        "frequency": _check(freq, FREQUENCY_LIMIT, freq is not None and freq <= FREQUENCY_LIMIT,
                            fitted, "_hz"),
        "damping": _check(d_mean, DAMPING_LIMIT, d_mean is not None and d_mean > DAMPING_LIMIT,
                          fitted),
        "dampers_removed": _check(d_removed, removed_limit,
                                  None not in (d_removed, removed_limit)
                                  and d_removed <= removed_limit, removed),
    }
    still = [t.reason() for t in tests if not t.measured]
    notes = [f"not measured: {'; '.join(still)}. The Annex measures D and the frequency from "
             f"the free oscillation's peaks: a test without them shows no D > 0.2"] if still else []
    notes += [f"not applicable, {why}; the Annex asks for one of the three methods, and the "
              f"others decide" for why in (skipped or {}).values()]
    note = "; ".join(notes)
    modal = {"dampers_fitted": rear_body_mode(full, True),
             "dampers_removed": rear_body_mode(full, False)}
    outcome = outcome_of(checks)
    return RoadFriendlyResult(params=full, tests=tests, frequency_hz=freq, damping_mean=d_mean,
                              damping_removed=d_removed, checks=checks,
                              passed=outcome == PASS, modal=modal, note=note, outcome=outcome,
                              frequency_removed_hz=f_removed)
