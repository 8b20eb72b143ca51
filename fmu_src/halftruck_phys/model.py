"""The half-truck simulation as a plain object: parameters in, outputs and indices out.

:class:`HalfTruckModel` owns everything a run needs (parameters, road realisation, state,
running indices). It knows nothing of FMI: the FMU's slave only forwards to it.
"""

from __future__ import annotations

import bisect
import math
from collections import OrderedDict

from . import _jit
from . import decay as D
from . import kernel as K
from . import twin as T
from .control import clip_coefficient
from .parameters import (DAMPING_CONTROLLED, DAMPING_EXTERNAL, DAMPING_PASSIVE, PARAM_BY_NAME,
                         ROAD_EXTERNAL, ROAD_PROFILE, SAMPLED_ROADS, ParameterError,
                         coerce_parameter, defaults, validate)
from .profile_file import load_profile
from .roads import (MAX_ROAD_SAMPLES, grown_samples, input_breakpoints,  # noqa: F401
                    road_param_vector, road_table, sampled_road)
from .air_spring import flow_problems, travel_end_reason
from .loading import with_load
from .statics import air_springs, static_suspension_deflections, static_wheel_loads

#: Outputs: name -> (unit, description). Order is the FMU's declaration order.
OUTPUTS: dict[str, tuple[str, str]] = {
    "y_s": ("m", "sprung-mass CG bounce (deviation from the start/equilibrium), up positive"),
    "theta": ("rad", "sprung-mass pitch, front up positive"),
    "y_uf": ("m", "front unsprung-mass displacement"),
    "y_ur": ("m", "rear unsprung-mass displacement"),
    "y_rf": ("m", "road displacement under the front tyre"),
    "y_rr": ("m", "road displacement under the rear tyre"),
    "a_s": ("m/s2", "sprung-mass CG vertical acceleration"),
    "F_tf": ("N", "front dynamic tyre force k_tf*(y_uf - y_rf), positive when the tyre extends "
                  "(preloaded mode: W_f while the wheel is off the road)"),
    "F_tr": ("N", "rear dynamic tyre force k_tr*(y_ur - y_rr) (preloaded mode: W_r while off "
                  "the road)"),
    "defl_f": ("m", "front suspension deflection y_sf - y_uf (dynamic part), extension positive"),
    "defl_r": ("m", "rear suspension deflection y_sr - y_ur (dynamic part), extension positive"),
    "road_damage": ("N4", "time mean over [t_a, t] of F_tf^4 + rho*F_tr^4 (study eq. 13)"),
    "ride_rms": ("m/s2", "RMS of a_s over [t_a, t] (study eq. 10/12, unweighted)"),
    "vdv": ("m/s1.75", "vibration dose value (integral of a_s^4 dt)^(1/4) over [t_a, t]"),
    "crest_factor": ("1", "max |a_s| / ride_rms over [t_a, t] (0 before the first step)"),
    "max_defl_f": ("m", "max |defl_f| over [t_a, t] (sampled at the internal steps)"),
    "max_defl_r": ("m", "max |defl_r| over [t_a, t] (sampled at the internal steps)"),
    "a_w": ("m/s2", "a_s weighted by ISO 2631-1 Wk (band-limited, filter states from t = 0)"),
    "F_wf": ("N", "front dynamic wheel load: tyre spring and damper force (static load excluded),"
                  " positive when the tyre extends (preloaded mode: at most W_f)"),
    "F_wr": ("N", "rear dynamic wheel load: tyre spring and damper force (static load excluded),"
                  " positive when the tyre extends (preloaded mode: at most W_r)"),
    "P_f": ("N", "load of the front wheel on the road W_f - F_wf (preloaded mode: >= 0, 0 while "
                 "airborne; paper mode: negative where the linear tyre pulls)"),
    "P_r": ("N", "load of the rear wheel on the road W_r - F_wr (as P_f)"),
    "ride_rms_w": ("m/s2", "ISO 2631-1 weighted r.m.s. of a_w over [t_a, t]"),
    "vdv_w": ("m/s1.75", "ISO 2631-1 vibration dose value (integral of a_w^4 dt)^(1/4)"),
    "mtvv": ("m/s2", "ISO 2631-1 maximum transient vibration value: max running r.m.s. of a_w, "
                     "exponential, tau = 1 s"),
    "crest_factor_w": ("1", "max |a_w| / ride_rms_w over [t_a, t] (0 before the first step)"),
    "dlc_f": ("1", "front dynamic load coefficient: std of F_wf over [t_a, t] / static wheel load"),
    "dlc_r": ("1", "rear dynamic load coefficient: std of F_wr over [t_a, t] / static wheel load"),
    "road_stress_f": ("1", "fourth-power law: mean(P_f^4) / W_f^4 over [t_a, t], P_f = W_f - F_wf"),
    "road_stress_r": ("1", "fourth-power law: mean(P_r^4) / W_r^4 over [t_a, t], P_r = W_r - F_wr"),
    "liftoff_f": ("1", "fraction of [t_a, t] the front tyre is off the road (preloaded mode; paper "
                       "mode: the fraction its linear tyre pulls on the road, P_f < 0)"),
    "liftoff_r": ("1", "fraction of [t_a, t] the rear tyre is off the road (as liftoff_f)"),
    "travel_rms_f": ("m", "r.m.s. of defl_f over [t_a, t] (the front suspension travel)"),
    "travel_rms_r": ("m", "r.m.s. of defl_r over [t_a, t] (the rear suspension travel)"),
    "damper_force_rms_f": ("N", "r.m.s. over [t_a, t] of the front damper's force (what an "
                                "actuator in its place would have to give)"),
    "damper_force_rms_r": ("N", "r.m.s. over [t_a, t] of the rear damper's force"),
    "decay_frequency": ("Hz", "Directive 96/53/EC Annex II: frequency of the free decay of the "
                              "body above the rear axle, (n - 1) / (t_n - t_1) over its n "
                              "compression peaks since decay_start (0 with fewer than two; 0 "
                              "without a trace, decay_interval = 0)"),
    "decay_damping": ("1", "Annex II damping ratio D = ln(A1/A2) / (2 pi), the decrement fitted "
                           "by least squares to all compression peaks (inf with fewer than two: "
                           "no oscillation; 0 without a trace)"),
    "decay_damping_ratio": ("1", "viscous damping ratio of the same decrement, "
                                 "delta / sqrt(4 pi^2 + delta^2) (1 with fewer than two peaks; "
                                 "0 without a trace)"),
    "decay_peaks": ("1", "number of compression peaks behind the decay_* figures"),
    "v_rf": ("m/s", "vertical velocity of the road under the front tyre"),
    "v_rr": ("m/s", "vertical velocity of the road under the rear tyre"),
    "v_sf": ("m/s", "vertical velocity of the body above the front axle, y_s' + a1 theta' (the "
                    "sky-hook velocity)"),
    "v_sr": ("m/s", "vertical velocity of the body above the rear axle, y_s' - a2 theta'"),
    "v_uf": ("m/s", "front unsprung-mass vertical velocity (the ground-hook velocity)"),
    "v_ur": ("m/s", "rear unsprung-mass vertical velocity"),
    "c_f": ("N.s/m", "front damper coefficient in use: c_sf (passive), the clipped input "
                     "c_sf_in (external) or the control law's behind the valve's lag "
                     "damper_lag (controlled)"),
    "c_r": ("N.s/m", "rear damper coefficient in use (as c_f)"),
    # Air springs (spring_f / spring_r = 1; 0 for a steel spring)
    "p_air_f": ("Pa", "front air spring: bellows gauge pressure (0: steel spring)"),
    "p_air_r": ("Pa", "rear air spring: bellows gauge pressure (0: steel spring)"),
    "p_reservoir_f": ("Pa", "front air spring: reservoir gauge pressure (the bellows' without "
                            "a reservoir; 0: steel spring)"),
    "p_reservoir_r": ("Pa", "rear air spring: reservoir gauge pressure (as p_reservoir_f)"),
    "k_static_f": ("N/m", "front spring's tangent stiffness at the static equilibrium, "
                          "quasi-static (air: bellows and reservoir as one volume, n p0 A^2 / "
                          "(V0 + Vr) + (p0 - p_atm) A'; steel: k1 + 3 k2 d0^2)"),
    "k_static_r": ("N/m", "rear spring's quasi-static tangent stiffness (as k_static_f)"),
    "k_dynamic_f": ("N/m", "front spring's tangent stiffness at the static equilibrium at high "
                           "frequency (air: the pipe shut, n p0 A^2 / V0 + (p0 - p_atm) A'; "
                           "steel: as k_static_f)"),
    "k_dynamic_r": ("N/m", "rear spring's high-frequency tangent stiffness (as k_dynamic_f)"),
    "m_s_loaded": ("kg", "sprung mass at the load case (load, payload)"),
    # The linear twin (twin = true): its figures over the same window, sampled every twin step
    "twin_road_damage": ("N4", "the linear twin's road_damage over [t_a, t] (0 without twin)"),
    "twin_ride_rms": ("m/s2", "the linear twin's ride_rms over [t_a, t]"),
    "twin_ride_rms_w": ("m/s2", "the linear twin's ride_rms_w over [t_a, t]"),
    "twin_dlc_f": ("1", "the linear twin's dlc_f over [t_a, t]"),
    "twin_dlc_r": ("1", "the linear twin's dlc_r over [t_a, t]"),
    "twin_road_stress_f": ("1", "the linear twin's road_stress_f over [t_a, t] (its linear "
                                "tyre may pull)"),
    "twin_road_stress_r": ("1", "the linear twin's road_stress_r over [t_a, t]"),
    "twin_travel_rms_f": ("m", "the linear twin's travel_rms_f over [t_a, t]"),
    "twin_travel_rms_r": ("m", "the linear twin's travel_rms_r over [t_a, t]"),
}

#: Inputs: name -> (unit, description, start). Order is the FMU's declaration order. The
#: first four are the road under each wheel (``road = 6``), continuous: a host may set their
#: time derivatives (order 1), and within a communication step the model then uses the value
#: extrapolated linearly from where it was set, else the held value. The last two are the
#: damper coefficients (``damping = 1``), held over a step (discrete: a controller's sample).
INPUTS: dict[str, tuple[str, str, float]] = {
    "y_rf_in": ("m", "road elevation under the front tyre (road = 6)", 0.0),
    "v_rf_in": ("m/s", "vertical velocity of the road under the front tyre (road = 6)", 0.0),
    "y_rr_in": ("m", "road elevation under the rear tyre (road = 6): the front track a "
                     "wheelbase later", 0.0),
    "v_rr_in": ("m/s", "vertical velocity of the road under the rear tyre (road = 6)", 0.0),
    "c_sf_in": ("N.s/m", "front damper coefficient (damping = 1), clipped to [c_min, c_max]",
                PARAM_BY_NAME["c_sf"].default),
    "c_sr_in": ("N.s/m", "rear damper coefficient (damping = 1), clipped to [c_min, c_max]",
                PARAM_BY_NAME["c_sr"].default),
}
#: The continuous inputs, whose derivatives a host may set: the road's four columns.
ROAD_INPUTS = ("y_rf_in", "v_rf_in", "y_rr_in", "v_rr_in")
_ROAD_INPUT_COLUMN = {name: j for j, name in enumerate(ROAD_INPUTS)}

#: The running indices. Each is taken over the analysed window ``[t_a, t]``, ``t_a = start +
#: lead_in / V`` (the start itself with the default ``lead_in = 0``): written ``[t_a, t]`` in
#: :data:`OUTPUTS`.
INDEX_NAMES = ("road_damage", "ride_rms", "vdv", "crest_factor", "max_defl_f", "max_defl_r",
               "ride_rms_w", "vdv_w", "mtvv", "crest_factor_w", "dlc_f", "dlc_r",
               "road_stress_f", "road_stress_r", "liftoff_f", "liftoff_r", "travel_rms_f",
               "travel_rms_r", "damper_force_rms_f", "damper_force_rms_r")

_INDEX_SET = frozenset(INDEX_NAMES)

#: The Annex II free-decay outputs (:mod:`halftruck_phys.decay`): figures of the recorded trace
#: so far, worth reading only in a run with ``decay_interval > 0``.
DECAY_NAMES = ("decay_frequency", "decay_damping", "decay_damping_ratio", "decay_peaks")
_DECAY_SET = frozenset(DECAY_NAMES)
TWIN_NAMES = T.TWIN_NAMES
_TWIN_SET = frozenset(TWIN_NAMES)
_NO_DECAY = dict.fromkeys(DECAY_NAMES, 0.0)
#: Figures of the design at its load case, fixed for the run (set at initialisation).
DESIGN_NAMES = ("k_static_f", "k_static_r", "k_dynamic_f", "k_dynamic_r", "m_s_loaded")
_DESIGN_SET = frozenset(DESIGN_NAMES)
_SIGNAL_SET = frozenset(K.SIGNAL_NAMES)


#: Most samples of a free-decay trace (80 MB): a week at the Annex's 2-ms interval.
MAX_DECAY_SAMPLES = 10_000_000

#: Most solver steps integrated in one piece (9 plan floats each: about 9 MB); a longer
#: communication step is cut into pieces of this many steps (see HalfTruckModel.advance).
MAX_PLAN_STEPS = 1 << 17

#: Relative slack when deciding whether a communication step is a whole number of solver steps.
_GRID_SLACK = 1e-9

#: Road-table floats the per-process step-plan cache may hold (64 MB): a design study runs
#: thousands of runs on one road, speed and step grid, and its table is the same for all.
PLAN_CACHE_FLOATS = 8_000_000
#: Plans kept (the full model's and the linear twin's road tables); only plans of at least
#: PLAN_CACHE_MIN floats are kept (a host stepping 1 ms at a
#: time makes a new small plan per step, cheaper to build than to look after).
PLAN_CACHE_ENTRIES = 32
PLAN_CACHE_MIN = 4096
#: The samples of a road that has none (sine, bump): one object, so that plans on it are found.
_NO_SAMPLES = _jit.zeros(4)
_plans: OrderedDict = OrderedDict()  # key -> (samples, [(seg, road)], floats)
_plan_floats = [0]


def clear_plan_cache() -> None:
    """Forget every cached step plan (tests; memory)."""
    _plans.clear()
    _plan_floats[0] = 0


def _cached_plan(key, samples, build):
    """The step plan of ``key`` on the road ``samples``, built by ``build()`` when absent.

    A plan is a pure function of the key (road kind and parameters, start, end, solver step)
    and of the road's samples; an entry is used only with the very samples object it was built
    on (each cache of sampled roads returns the same object for the same road), so a hit gives
    the same arrays a fresh build would.
    """
    hit = _plans.get(key)
    if hit is not None and hit[0] is samples:
        _plans.move_to_end(key)
        return hit[1]
    plan = build()
    floats = sum(len(seg) + len(road) for seg, road in plan)
    if PLAN_CACHE_MIN <= floats <= PLAN_CACHE_FLOATS:
        old = _plans.pop(key, None)
        if old is not None:
            _plan_floats[0] -= old[2]
        while _plans and (_plan_floats[0] + floats > PLAN_CACHE_FLOATS
                          or len(_plans) >= PLAN_CACHE_ENTRIES):
            _plan_floats[0] -= _plans.popitem(last=False)[1][2]
        _plans[key] = (samples, plan, floats)
        _plan_floats[0] += floats
    return plan


def _design_defaults() -> dict[str, float]:
    """:data:`DESIGN_NAMES` before a run is initialised (zeros)."""
    return dict.fromkeys(DESIGN_NAMES, 0.0)


def _load_measures(s, o: int, elapsed: float) -> tuple[float, float]:
    """DLC and fourth-power road-stress factor from the three wheel-load integrals at ``o``."""
    mean = s[o] / elapsed
    dlc = math.sqrt(max(s[o + 1] / elapsed - mean * mean, 0.0))
    return dlc, s[o + 2] / elapsed


class ModelError(Exception):
    """Invalid parameters or a failed integration; the message names the cause."""


class DivergenceError(ModelError):
    """The state became non-finite: these parameters make the model diverge. The one failure
    that is the design's own (a study counts the design infeasible); every other failure is
    the set-up's or the host's."""

    #: The FMU's ``error_code`` for it: the slave sets it, a host reads it (one home for both).
    error_code = 4


class TravelEndError(DivergenceError):
    """An air spring left its travel (:func:`halftruck_phys.air_spring.travel_end_reason`):
    the model has no bump or rebound stop. Like a divergence it is the design's own failure
    on its road (a study counts the design infeasible), so it shares its error code."""


def set_parameter(params: dict, name: str, value, initialized: bool) -> None:
    """``params[name] = value`` checked against its range; :class:`ModelError` naming it.

    Every parameter is fixed: once a run is initialised it uses the old value, so taking a new
    one would report a value the results do not come from."""
    if initialized:
        raise ModelError(f"{name} is a fixed parameter: set it before the end of "
                         f"initialization (or after a reset), not during the run")
    try:
        params[name] = coerce_parameter(name, value)
    except ParameterError as exc:
        raise ModelError(str(exc)) from None


class HalfTruckModel:
    """One half-truck run.

    Typical use::

        m = HalfTruckModel()
        m.set("road", 2)
        m.initialize(start_time=0.0, stop_time=5.0)
        m.advance(5.0)
        m.outputs()["road_damage"]

    Parameters are set with :meth:`set` (checked against their ranges at once), then
    :meth:`initialize` checks cross-parameter conditions, solves the static equilibrium
    (preloaded mode) and puts every state at zero.
    """

    def __init__(self):
        self.params: dict = defaults()
        self._checked = True  # every value in params passed its range check (set, defaults)
        self.time = 0.0
        self.start_time = 0.0
        self.stop_time: float | None = None
        self.state = _jit.zeros(K.N_STATE)
        self.peaks = _jit.zeros(K.N_PEAKS)
        self.static_deflection = (0.0, 0.0)
        self.body = self.params
        self.air = (None, None)
        self._air_vec = None
        self._damper_vec = None
        self._design = _design_defaults()
        self._pvec = _jit.zeros(K.N_PARAMS)
        self._rp = _jit.zeros(8)
        self._samples = _NO_SAMPLES
        self._work = K.work_arrays()
        self._signal_values = _jit.zeros(len(K.SIGNAL_NAMES))
        self._kind = 1
        self._rec = K.recorder()
        self._trace = _NO_SAMPLES
        #: The inputs' values (:data:`INPUTS`) and the external road's table columns: value,
        #: time derivative and the time it was set, per road input (see :meth:`set_input`).
        self.inputs = {name: spec[2] for name, spec in INPUTS.items()}
        self._held = _jit.zeros(3 * len(ROAD_INPUTS))
        #: Start of the analysed window [s] (see :data:`INDEX_NAMES`) and whether the run has
        #: reached it (the indices' integrals and peaks restarted there).
        self.analysis_start = 0.0
        self.analysing = True
        #: The linear twin (:mod:`halftruck_phys.twin`), None when the run has none.
        self._twin = None
        #: Warnings for the host's log (the FMU's slave logs and empties it): what a read
        #: returned that is no result (see :meth:`indices`).
        self.warnings: list[str] = []
        self._warned_window = False
        # outputs(), signals(), indices() and the road input at the current state, until the
        # state changes
        self._forget()
        self.initialized = False

    # -- parameters ---------------------------------------------------------------------------
    def set(self, name: str, value) -> None:
        """Set parameter ``name``; raise :class:`ModelError` naming it when out of range."""
        set_parameter(self.params, name, value, self.initialized)

    def update(self, values: dict) -> None:
        """Set several parameters (see :meth:`set`)."""
        for name, value in values.items():
            self.set(name, value)

    # -- inputs -------------------------------------------------------------------------------
    def set_input(self, name: str, value: float) -> None:
        """Set input ``name`` (:data:`INPUTS`) at the current time [its unit].

        Allowed at any time before the run ends. A road input's time derivative goes back to
        0 (the held value) until :meth:`set_input_derivative` gives a new one: a derivative
        belongs to the value it was set with.

        Raises
        ------
        ModelError
            For an unknown input or a value that is not a finite number.
        """
        value = self._finite_input(name, value, "")
        self.inputs[name] = value
        column = _ROAD_INPUT_COLUMN.get(name)
        if column is not None:
            self._held[3 * column] = value
            self._held[3 * column + 1] = 0.0
            self._held[3 * column + 2] = self.time
        elif self.initialized:
            self._apply_damper_inputs()
        self._forget()

    def set_input_derivative(self, name: str, value: float) -> None:
        """Set the first time derivative [unit/s] of road input ``name``: within the next
        communication steps the model uses ``u + du (t - t_u)``, ``t_u`` the time the value
        was set at (FMI 2.0 ``fmi2SetRealInputDerivatives``, order 1)."""
        column = _ROAD_INPUT_COLUMN.get(name)
        if column is None:
            raise ModelError(f"{name} takes no derivative: only the road inputs "
                             f"{', '.join(ROAD_INPUTS)} are continuous")
        value = self._finite_input(name, value, " derivative")
        # Re-based at the current time, so that value and derivative describe one line.
        t_u = self._held[3 * column + 2]
        self._held[3 * column] += self._held[3 * column + 1] * (self.time - t_u)
        self._held[3 * column + 1] = value
        self._held[3 * column + 2] = self.time
        self._forget()

    @staticmethod
    def _finite_input(name: str, value, what: str) -> float:
        if name not in INPUTS:
            raise ModelError(f"unknown input {name!r}; inputs: {', '.join(INPUTS)}")
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ModelError(f"input {name}{what} = {value!r} is not a number")
        value = float(value)
        if not math.isfinite(value):
            raise ModelError(f"input {name}{what} = {value!r} is not a finite number "
                             f"[{INPUTS[name][0]}]")
        return value

    def _apply_damper_inputs(self) -> None:
        """External damping: the clipped input coefficients into the kernel's vector."""
        if int(self.params["damping"]) == DAMPING_EXTERNAL:
            p = self.params
            self._pvec[K.P_CSF] = clip_coefficient(self.inputs["c_sf_in"], p["c_min"], p["c_max"])
            self._pvec[K.P_CSR] = clip_coefficient(self.inputs["c_sr_in"], p["c_min"], p["c_max"])

    # -- run ----------------------------------------------------------------------------------
    def initialize(self, start_time: float = 0.0, stop_time: float | None = None) -> None:
        """Check parameters, prepare kernel data and reset the state to zero at ``start_time``."""
        problems = validate(self.params, ranges=not self._checked)
        if problems:
            raise ModelError("; ".join(problems))
        self._checked = True
        p = self.params
        #: The parameters the equations read: the load case's body (halftruck_phys.loading).
        self.body = body = with_load(p)
        self.wheel_loads = static_wheel_loads(body)
        controlled = int(p["damping"]) == DAMPING_CONTROLLED
        # A semi-active damper saturates; a passive one is the study's linear damper.
        force_max = (math.inf if int(p["damping"]) == DAMPING_PASSIVE
                     else float(p["F_damper_max"]))
        self.air = air_springs(body) if p["gravity"] else (None, None)
        problems = [msg for spring, axle in zip(self.air, "fr") if spring is not None
                    for msg in flow_problems(spring, axle, float(p["solver_step"]))]
        if problems:
            raise ModelError("; ".join(problems))
        if p["gravity"]:
            c_f, c_r = static_suspension_deflections(body)
            # Compression shortens y_s* - y_u*: the signed static deflection is negative.
            self.static_deflection = (c_f, c_r)
            self._pvec = K.param_vector(body, -c_f, -c_r, self.wheel_loads, unilateral=True,
                                        controlled=controlled, air=self.air,
                                        force_max=force_max)
        else:
            self.static_deflection = (0.0, 0.0)
            self._pvec = K.param_vector(body, wheel_loads=self.wheel_loads,
                                        controlled=controlled, force_max=force_max)
        self._design = self._design_figures()
        #: What the kernel reads the air springs from (None: a steel truck, see integrate).
        self._air_vec = self._pvec if any(a is not None for a in self.air) else None
        #: What the kernel reads the semi-active dampers from (None: passive, see integrate).
        self._damper_vec = None if int(p["damping"]) == DAMPING_PASSIVE else self._pvec
        self._apply_damper_inputs()
        self._rp = road_param_vector(p)
        self._kind = int(p["road"])
        self.start_time = float(start_time)
        self.stop_time = None if stop_time is None else float(stop_time)
        self._samples = _NO_SAMPLES
        self._profile = None
        if self._kind == ROAD_PROFILE:
            try:
                self._profile = load_profile(p["road_file"])
            except ValueError as exc:
                raise ModelError(str(exc)) from None
        if self._kind in SAMPLED_ROADS:
            horizon = self.stop_time if self.stop_time is not None else self.start_time + 10.0
            self._ensure_road(horizon)
        self.time = self.start_time
        for j in range(len(ROAD_INPUTS)):  # inputs set before the start count from it
            self._held[3 * j + 2] = self.start_time
        if self._kind == ROAD_EXTERNAL:
            self._samples = self._held
        self.analysis_start = self.start_time + float(p["lead_in"]) / float(p["V"])
        self.analysing = not p["lead_in"] > 0.0
        if (not self.analysing and self.stop_time is not None
                and self.analysis_start >= self.stop_time
                - _GRID_SLACK * float(p["solver_step"])):
            raise ModelError(
                f"lead_in = {p['lead_in']:g} m at V = {p['V']:.4g} m/s starts the analysed "
                f"window at t = {self.analysis_start:.6g} s, at or after the stop time "
                f"{self.stop_time:.6g} s: no index would ever count; need lead_in < "
                f"{(self.stop_time - self.start_time) * float(p['V']):.6g} m (V times the "
                f"run's length) or a later stop time")
        self.warnings = []
        self._warned_window = False
        self.state = _jit.zeros(K.N_STATE)
        for i, name in enumerate(("y_s0", "theta0", "y_uf0", "y_ur0")):
            self.state[i] = float(p[name])
        self._rest_air()
        self._rest_valves()
        self.peaks = _jit.zeros(K.N_PEAKS)
        self._start_trace()
        self._twin = None
        if p["twin"] or p["twin_lead_in"] > 0.0:
            self._twin = _Twin(self)
        self._forget()
        start = self.signals()  # kept: a host reading the outputs at the start pays nothing
        self.peaks[K.PK_AS] = abs(start["a_s"])
        self.peaks[K.PK_DEFLF] = abs(start["defl_f"])
        self.peaks[K.PK_DEFLR] = abs(start["defl_r"])
        self.initialized = True

    def _rest_air(self) -> None:
        """The air springs' moved air of a body held at rest at the initial deviations: the
        bellows and the reservoir at one pressure (zero at the equilibrium)."""
        deflections = (K.deflection_front(self.state, self._pvec),
                       K.deflection_rear(self.state, self._pvec))
        for spring, d, j in zip(self.air, deflections, (K.S_GAS_F, K.S_GAS_R)):
            self.state[j] = spring.shared_pressure_state(-d) if spring is not None else 0.0

    def _rest_valves(self) -> None:
        """The lagged damper coefficients at the start: what the law commands there (a valve
        that has followed the law up to the start)."""
        c_f, c_r = K.commanded_coefficients(self.state, self._pvec)
        self.state[K.S_COEF_F] = c_f
        self.state[K.S_COEF_R] = c_r

    def _design_figures(self) -> dict[str, float]:
        """:data:`DESIGN_NAMES` of this run's design at its load case."""
        out = {"m_s_loaded": float(self.body["m_s"])}
        for spring, axle, k_lin, k_cub, d in zip(self.air, "fr", ("k1", "k3"), ("k2", "k4"),
                                                 self.static_deflection):
            if spring is not None:
                out[f"k_static_{axle}"] = spring.stiffness_low()
                out[f"k_dynamic_{axle}"] = spring.stiffness_high()
            else:
                k = float(self.body[k_lin]) + 3.0 * float(self.body[k_cub]) * d * d
                out[f"k_static_{axle}"] = out[f"k_dynamic_{axle}"] = k
        return out

    def _begin_analysis(self) -> None:
        """Restart every index at the current time, the start of the analysed window: the
        integrals from zero, the peaks from the values now, the lift-off times from zero. The
        motion, the Wk filter and the running mean square behind MTVV go on as driving left
        them: the truck arrives at the analysed stretch in its driven state, not at rest."""
        s = self.state
        for i in K.QUADRATURES:
            s[i] = 0.0
        self._indices = self._outputs = None
        now = self.signals()
        self.peaks[K.PK_AS] = abs(now["a_s"])
        self.peaks[K.PK_DEFLF] = abs(now["defl_f"])
        self.peaks[K.PK_DEFLR] = abs(now["defl_r"])
        self.peaks[K.PK_AW] = abs(now["a_w"])
        self.peaks[K.PK_EW] = s[K.S_EW]
        self.peaks[K.PK_LIFT_F] = 0.0
        self.peaks[K.PK_LIFT_R] = 0.0
        self.analysis_start = self.time
        self.analysing = True

    def _forget(self) -> None:
        self._outputs = self._signals = self._indices = self._road_now = self._decay = None

    def _start_trace(self) -> None:
        """A fresh recorder and trace, its first sample the state at the start time."""
        p = self.params
        interval = float(p["decay_interval"])
        self._rec = K.recorder(interval, float(p["decay_level"]), self.start_time)
        self._trace = _NO_SAMPLES
        if interval > 0.0:
            horizon = self.stop_time if self.stop_time is not None else self.start_time + 10.0
            self._ensure_trace(horizon)
            self._trace[0] = K.decay_sample(self.state, self._pvec, float(p["decay_level"]))
            self._rec[K.RC_COUNT] = 1.0
            self._rec[K.RC_NEXT] = self.start_time + interval

    def _ensure_trace(self, t_end: float) -> None:
        """Room in the trace for every sample up to ``t_end`` [s]."""
        interval = self._rec[K.RC_INTERVAL]
        if interval == 0.0:
            return
        needed = math.floor((t_end - self.start_time) / interval + _GRID_SLACK) + 2
        if needed > MAX_DECAY_SAMPLES:
            raise ModelError(f"the free-decay trace to t = {t_end:g} s needs {needed} samples "
                             f"(decay_interval = {interval:g} s); at most {MAX_DECAY_SAMPLES} "
                             f"are held: shorten the run or raise decay_interval")
        if len(self._trace) < needed:
            count = int(self._rec[K.RC_COUNT])
            # Grow geometrically: an open-ended run (no stop time) reallocates rarely.
            grown = _jit.zeros(min(max(needed, 2 * len(self._trace)), MAX_DECAY_SAMPLES))
            grown[:count] = self._trace[:count]
            self._trace = grown

    def _road_at(self, t):
        return road_table(self._kind, self._rp, self._samples, t)

    def _ensure_road(self, t_end: float) -> None:
        try:
            self._samples = grown_samples(self.params, self._samples, t_end, self._profile)
        except ValueError as exc:
            raise ModelError(str(exc)) from None

    def step_boundaries(self, t_end: float):
        """Internal step boundaries from the current time to ``t_end`` [s].

        The union of a fixed grid ``start_time + k*solver_step``, the road's input breakpoints
        and the two ends. When communication points lie on the grid (1 ms stepping, or one
        10-s step, with the default 1 ms solver step) the boundaries, and so the results, are
        the same however the run is cut into communication steps.
        """
        h = self.params["solver_step"]
        t0 = self.time
        k_first = math.floor((t0 - self.start_time) / h + _GRID_SLACK) + 1
        k_last = math.ceil((t_end - self.start_time) / h - _GRID_SLACK) - 1
        inner = sorted(b for b in input_breakpoints(self._kind, self._rp)
                       if t0 + _GRID_SLACK * h < b < t_end - _GRID_SLACK * h)
        out = _jit.empty(max(k_last - k_first + 1, 0) + 2 + len(inner))
        n = K.fill_step_grid(t0, t_end, self.start_time, h, k_first, k_last,
                             _jit.array(inner or [0.0]), len(inner), _GRID_SLACK * h, out)
        return out[:n]

    def advance(self, t_end: float) -> None:
        """Integrate from the current time to ``t_end`` [s] (see :meth:`step_boundaries`).

        Raises
        ------
        DivergenceError
            When the state becomes non-finite; the model stays at the last finite state.
        ModelError
            For a step backwards or a road that cannot be made.
        """
        if not self.initialized:
            raise ModelError("advance() before initialize()")
        dt = t_end - self.time
        if dt < 0.0 or not math.isfinite(dt):
            raise ModelError(f"cannot step from t = {self.time!r} to t = {t_end!r}")
        if dt == 0.0:
            return
        twin = self._twin
        if twin is not None and self.time < twin.handover:
            # The stationary start: the twin alone drives to the hand-over, then the full
            # model takes its state over (before it, the outputs show the twin's state).
            reach = min(t_end, twin.handover)
            self._ensure_road(reach)
            twin.advance_to(reach)
            self._forget()
            T.full_state_from(twin.z, self.state)
            self._rest_valves()
            self.time = reach
            if reach == t_end:
                return
        if not self.analysing:
            slack = _GRID_SLACK * self.params["solver_step"]
            if t_end > self.analysis_start - slack:
                # The window's start is a step boundary however the host cuts its steps (a
                # communication point within the slack of it is taken as it).
                start = self.analysis_start if t_end - self.analysis_start > slack else t_end
                self._advance_pieces(start)
                self._begin_analysis()
        self._advance_pieces(t_end)
        if twin is not None and twin.running:
            twin.advance_to(t_end)

    def _advance_pieces(self, t_end: float) -> None:
        """:meth:`advance` to ``t_end`` without regard to the analysed window."""
        if t_end <= self.time:
            return
        h = self.params["solver_step"]
        # A long step is integrated in pieces that end on grid points: the step boundaries are
        # the same as in one piece (so are the results), and memory stays bounded however
        # long the host's communication step.
        while (t_end - self.time) / h > MAX_PLAN_STEPS:
            k = math.floor((self.time - self.start_time) / h + _GRID_SLACK) + MAX_PLAN_STEPS
            self._advance_to(self.start_time + k * h)
        self._advance_to(t_end)

    def _advance_to(self, t_end: float) -> None:
        """One piece of :meth:`advance`, at most :data:`MAX_PLAN_STEPS` solver steps."""
        if self._kind in SAMPLED_ROADS:
            self._ensure_road(t_end)
        self._ensure_trace(t_end)
        self._forget()
        if (9.0 * (t_end - self.time) / self.params["solver_step"] < PLAN_CACHE_MIN
                or self._kind == ROAD_EXTERNAL):
            # A short step: its plan is cheaper to build than to keep. An external road's
            # plan holds this step's inputs: never one to keep.
            plan = self._plan(t_end)
        else:
            key = (self._kind, tuple(_jit.tolist(self._rp)), self.time, float(t_end),
                   self.start_time, self.params["solver_step"])
            plan = _cached_plan(key, self._samples, lambda: self._plan(t_end))
        for seg, road in plan:
            done = K.integrate(self.state, seg, self._pvec, road, self.peaks, self._work,
                               self._trace, self._rec, self._air_vec, self._damper_vec)
            if done < len(seg) - 1:
                self.time = float(seg[done])
                reason = self._travel_end(float(seg[done + 1]) - self.time)
                if reason:
                    raise TravelEndError(reason)
                # Not an air spring's end of travel: the passive truck's motion is bounded
                # (springs and tyres store energy, dampers only take it), so what grows without
                # bound is the explicit integration's error: a mode too fast for the step.
                raise DivergenceError(
                    f"non-finite state in the step from t = {self.time:.6g} s; the parameters "
                    f"make the model diverge (try a smaller solver_step)")
        # The last row of the last segment's table is the road at t_end (a right limit, as
        # road_table(t_end) gives it).
        self._road_now = plan[-1][1][-4:]
        self.time = t_end

    def _travel_end(self, h: float) -> str:
        """Why the step of ``h`` [s] from the current (last finite) state failed if an air
        spring left its travel in it (empty otherwise). The kernel's work arrays still hold the
        step's stage derivatives (FSAL slope, two midpoints, end): the first stage that is not
        finite is where the run stopped, and a NaN air rate in it names the axle
        (:func:`halftruck_phys.kernel.air_spring`)."""
        if self._air_vec is None:
            return ""
        k1, k2, k3, k4, _ = self._work
        s = self.state
        # The stage states: s, s + h/2 k1, s + h/2 k2, s + h k3 at t, t + h/2, t + h/2, t + h.
        for k, prev, frac in ((k1, None, 0.0), (k2, k1, 0.5), (k3, k2, 0.5), (k4, k3, 1.0)):
            if all(math.isfinite(k[j]) for j in range(8)):
                continue
            stage = _jit.array(_jit.tolist(s))
            if prev is not None:
                for j in range(K.N_STATE):
                    stage[j] = s[j] + frac * h * prev[j]
            deflections = (K.deflection_front(stage, self._pvec),
                           K.deflection_rear(stage, self._pvec))
            reasons = [travel_end_reason(spring, axle, self.time + frac * h, d, stage[j])
                       for spring, axle, d, j in zip(self.air, "fr", deflections,
                                                     (K.S_GAS_F, K.S_GAS_R))
                       if spring is not None and math.isnan(k[j])]
            return "; ".join(reasons)
        return ""

    def _plan(self, t_end: float) -> list:
        """The steps from now to ``t_end``: one ``(boundaries, road table)`` per segment.

        Segments run between input breakpoints, each seeing the input's left limit at its end
        and its right limit at its start.
        """
        pts = self.step_boundaries(t_end)
        cuts = [0]
        for b in input_breakpoints(self._kind, self._rp):
            i = bisect.bisect_left(pts, b)
            if 0 < i < len(pts) - 1 and pts[i] == b:
                cuts.append(i)
        cuts.append(len(pts) - 1)
        plan = []
        for a, b in zip(cuts[:-1], cuts[1:]):
            seg = pts[a:b + 1]
            plan.append((seg, road_table(self._kind, self._rp, self._samples, K.stage_times(seg),
                                         left_limit_last=b < len(pts) - 1, ascending=True)))
        return plan

    # -- results ------------------------------------------------------------------------------
    def outputs(self) -> dict[str, float]:
        """Every output of :data:`OUTPUTS` at the current time (computed once per state)."""
        if self._outputs is None:
            table = {**self.signals(), **self.indices(), **self.decay(), **self.twin(),
                     **self._design}
            self._outputs = {name: table[name] for name in OUTPUTS}
        return self._outputs

    def output(self, name: str) -> float:
        """Output ``name`` at the current time; a signal costs no index, an index no road or
        kernel call."""
        if name in _INDEX_SET:
            return self.indices()[name]
        if name in _DECAY_SET:
            return self.decay()[name]
        if name in _TWIN_SET:
            return self.twin()[name]
        if name in _DESIGN_SET:
            return self._design[name]
        return self.signals()[name]

    def output_values(self, names: tuple) -> list[float]:
        """The outputs ``names`` at the current time, in order: one call for a host's whole
        read, computing only the groups (signals, indices, decay figures) it names."""
        table = {}
        if not _SIGNAL_SET.isdisjoint(names):
            table.update(self.signals())
        if not _INDEX_SET.isdisjoint(names):
            table.update(self.indices())
        if not _DECAY_SET.isdisjoint(names):
            table.update(self.decay())
        if not _TWIN_SET.isdisjoint(names):
            table.update(self.twin())
        if not _DESIGN_SET.isdisjoint(names):
            table.update(self._design)
        return [table[n] for n in names]

    def signals(self) -> dict[str, float]:
        """The outputs that are not running indices, at the current time."""
        if self._signals is None:
            road = self._road_now if self._road_now is not None else self._road_at(self.time)
            K.fill_signals(self.state, self._pvec, road, self._work[0], self._signal_values)
            self._signals = dict(zip(K.SIGNAL_NAMES, _jit.tolist(self._signal_values)))
        return self._signals

    def indices(self) -> dict[str, float]:
        """The running indices (:data:`INDEX_NAMES`) at the current time."""
        if self._indices is None:
            self._indices = self._compute_indices()
        return self._indices

    def twin(self) -> dict[str, float]:
        """The linear twin's :data:`TWIN_NAMES` over the analysed window so far (zeros, and
        unit stress factors, without a twin)."""
        if self._twin is not None and self._before_window():
            return dict.fromkeys(TWIN_NAMES, math.nan)
        return T.figures(self._twin.quad if self._twin is not None else (0.0,),
                         float(self.params["rho"]))

    def decay(self) -> dict[str, float]:
        """The :data:`DECAY_NAMES` of the trace recorded so far (zeros without a trace)."""
        if self._decay is None:
            interval = self._rec[K.RC_INTERVAL]
            if interval == 0.0:
                self._decay = _NO_DECAY
            else:
                found = D.decay_test(self._trace, int(self._rec[K.RC_COUNT]), self.start_time,
                                     interval, float(self.params["decay_start"]))
                self._decay = {f"decay_{k}": v for k, v in found.items()}
        return self._decay

    def trace(self) -> list[float]:
        """The free-decay trace recorded so far [m] (empty without one)."""
        return _jit.tolist(self._trace[:int(self._rec[K.RC_COUNT])])

    def _before_window(self) -> bool:
        """Whether the run has not reached its analysed window: the indices have no value yet
        (NaN, not the zeros of an empty window that would pose as results), and the first
        read says so once in :attr:`warnings` (a host may read every output at every step,
        so this is no error)."""
        if self.analysing:
            return False
        if not self._warned_window:
            self._warned_window = True
            self.warnings.append(
                f"the indices read at t = {self.time:.6g} s are NaN: the analysed window starts "
                f"at t = {self.analysis_start:.6g} s (lead_in / V after the start), and no "
                f"index has a value before it")
        return True

    def _compute_indices(self) -> dict[str, float]:
        if self._before_window():
            return dict.fromkeys(INDEX_NAMES, math.nan)
        s = self.state
        p = self.params
        elapsed = self.time - self.analysis_start if self.analysing else 0.0
        if elapsed > 0.0:
            rho = p["rho"]
            road_damage = (s[8] + rho * s[9]) / elapsed
            ride_rms = math.sqrt(max(s[10], 0.0) / elapsed)
            vdv = max(s[11], 0.0) ** 0.25
            crest = self.peaks[K.PK_AS] / ride_rms if ride_rms > 0.0 else 0.0
            ride_w = math.sqrt(max(s[K.S_QW2], 0.0) / elapsed)
            vdv_w = max(s[K.S_QW4], 0.0) ** 0.25
            crest_w = self.peaks[K.PK_AW] / ride_w if ride_w > 0.0 else 0.0
            dlc_f, stress_f = _load_measures(s, K.S_LOAD_F, elapsed)
            dlc_r, stress_r = _load_measures(s, K.S_LOAD_R, elapsed)
            lift_f = self.peaks[K.PK_LIFT_F] / elapsed
            lift_r = self.peaks[K.PK_LIFT_R] / elapsed
            travel_f = math.sqrt(max(s[K.S_TRAVEL_F], 0.0) / elapsed)
            travel_r = math.sqrt(max(s[K.S_TRAVEL_R], 0.0) / elapsed)
            force_f = math.sqrt(max(s[K.S_FORCE_F], 0.0) / elapsed)
            force_r = math.sqrt(max(s[K.S_FORCE_R], 0.0) / elapsed)
        else:
            road_damage = ride_rms = vdv = crest = ride_w = vdv_w = crest_w = 0.0
            dlc_f = dlc_r = lift_f = lift_r = travel_f = travel_r = force_f = force_r = 0.0
            stress_f = stress_r = 1.0  # the limit for a run that has not left the static load
        return {
            "road_damage": road_damage, "ride_rms": ride_rms, "vdv": vdv,
            "crest_factor": crest,
            "max_defl_f": self.peaks[K.PK_DEFLF], "max_defl_r": self.peaks[K.PK_DEFLR],
            "ride_rms_w": ride_w, "vdv_w": vdv_w,
            "mtvv": math.sqrt(max(self.peaks[K.PK_EW], 0.0)), "crest_factor_w": crest_w,
            "dlc_f": dlc_f, "dlc_r": dlc_r, "road_stress_f": stress_f, "road_stress_r": stress_r,
            "liftoff_f": lift_f, "liftoff_r": lift_r,
            "travel_rms_f": travel_f, "travel_rms_r": travel_r,
            "damper_force_rms_f": force_f, "damper_force_rms_r": force_r,
        }

    # -- state snapshot -----------------------------------------------------------------------
    def get_snapshot(self) -> dict:
        """Everything needed to continue this run exactly, as JSON-compatible data."""
        return {
            "params": dict(self.params),
            "time": self.time,
            "start_time": self.start_time,
            "stop_time": self.stop_time,
            "state": _jit.tolist(self.state),
            "peaks": _jit.tolist(self.peaks),
            "initialized": self.initialized,
            "road_samples": len(self._samples),
            "decay_trace": self.trace(),
            "decay_recorder": _jit.tolist(self._rec),
            "analysis_start": self.analysis_start,
            "analysing": self.analysing,
            "inputs": dict(self.inputs),
            "held_inputs": _jit.tolist(self._held),
            "twin": self._twin.snapshot() if self._twin is not None else None,
        }

    def set_snapshot(self, snap: dict) -> None:
        """Restore a snapshot from :meth:`get_snapshot` (possibly of another instance)."""
        self.params = dict(snap["params"])
        self._checked = False  # a snapshot's values are checked by initialize()
        if snap["initialized"]:
            self.initialize(snap["start_time"], snap["stop_time"])
            if self._kind in SAMPLED_ROADS and len(self._samples) < snap["road_samples"]:
                try:
                    self._samples = sampled_road(self.params, snap["road_samples"],
                                                 self._profile)
                except ValueError as exc:
                    raise ModelError(str(exc)) from None
        else:
            self.initialized = False
        self.time = float(snap["time"])
        if snap["initialized"]:
            self.analysis_start = float(snap.get("analysis_start", self.analysis_start))
            self.analysing = bool(snap.get("analysing", self.analysing))
        self.inputs = dict(snap.get("inputs", self.inputs))
        held = snap.get("held_inputs")
        if held is not None:
            for j, v in enumerate(held):  # in place: an external road's table reads this array
                self._held[j] = float(v)
        if snap["initialized"]:
            self._apply_damper_inputs()
        self.state = _jit.array(snap["state"])
        self.peaks = _jit.array(snap["peaks"])
        if self._twin is not None and snap.get("twin"):
            self._twin.restore(snap["twin"])
        if snap["initialized"]:
            self._rec = _jit.array(snap["decay_recorder"])
            recorded = snap["decay_trace"]
            if recorded:
                self._trace = _jit.zeros(len(recorded))
                self._trace[:len(recorded)] = _jit.array(recorded)
                self._ensure_trace(self.stop_time if self.stop_time is not None
                                   else self.time + 10.0)
        self._forget()


class _Twin:
    """The linear twin of one run (:mod:`halftruck_phys.twin`): its state, running sums and
    step grid ``start + j H``, ``H`` a whole number of solver steps; before the hand-over it
    takes steps of :data:`~halftruck_phys.twin.VIRTUAL_STEPS` ``H`` (what it then
    misrepresents of the road is fast wheel motion, gone within the full model's own lead-in).

    Attributes
    ----------
    handover : float
        Time [s] the full model takes the twin's state over (the start without
        ``twin_lead_in``): ``twin_lead_in / V`` rounded down to the virtual steps' grid.
    running : bool
        Whether the twin goes on after the hand-over (``twin = true``).
    """

    #: Twin steps propagated in one piece (the road table of a piece: 2 rows a step).
    PIECE = 1 << 15

    def __init__(self, model: "HalfTruckModel"):
        p = model.body
        h = float(p["solver_step"])
        self.model = model
        self.steps_per = T.twin_steps_per(h)
        self.h = self.steps_per * h
        self.start = model.start_time
        d0f, d0r = (-model.static_deflection[0], -model.static_deflection[1])
        self.z = _jit.zeros(T.N_TWIN)
        for i, name in enumerate(("y_s0", "theta0", "y_uf0", "y_ur0")):
            self.z[i] = float(p[name])
        self.z[T.Z_GAS] = model.state[K.S_GAS_F]  # the air at rest, as the full model's
        self.z[T.Z_GAS + 1] = model.state[K.S_GAS_R]
        self.quad = _jit.zeros(T.N_QUAD)
        self.done = 0  # twin steps (of h) taken
        virtual = float(p["twin_lead_in"]) / float(p["V"])
        coarse = T.VIRTUAL_STEPS * self.h
        #: Twin steps (of h) before the hand-over: a whole number of virtual steps.
        self.handover_steps = T.VIRTUAL_STEPS * int(math.floor(virtual / coarse + _GRID_SLACK))
        self.handover = self.start + self.handover_steps * self.h
        # The virtual steps' matrices are the twin step's to the power VIRTUAL_STEPS (one
        # exponential for both).
        packed = T.pack_steps(p, d0f, d0r, model.wheel_loads, self.h, model.air,
                              T.VIRTUAL_STEPS if self.handover_steps else 1)
        self.fine = packed[0]
        self.virtual = packed[1] if self.handover_steps else None
        self.running = bool(p["twin"])
        self.window = model.analysis_start

    def advance_to(self, t: float) -> None:
        """Every twin step that ends by ``t`` [s]."""
        last = int(math.floor((t - self.start) / self.h + _GRID_SLACK))
        ratio = T.VIRTUAL_STEPS
        while self.done < last:
            if self.done < self.handover_steps:
                # Whole virtual steps only: a host's shorter step leaves the twin at its last
                # virtual grid point, so the hand-over state is the same however the host
                # cuts its steps (the hand-over is on that grid).
                n = min((min(last, self.handover_steps) - self.done) // ratio, self.PIECE)
                if n == 0:
                    return
                self._steps(self.virtual, self.h * ratio, self.done // ratio, n, n)
                self.done += n * ratio
                continue
            n = min(last - self.done, self.PIECE)
            # The first step whose end lies inside the analysed window counts.
            first = int(math.ceil((self.window + _GRID_SLACK * self.h - self.start) / self.h)) - 1
            self._steps(self.fine, self.h, self.done, n, min(max(first - self.done, 0), n))
            self.done += n

    def _steps(self, packed, h: float, first: int, n: int, counting: int) -> None:
        """``n`` steps of ``h`` [s] from step ``first`` of that grid, the road table shared by a
        study's runs on one road (the step plans' cache)."""
        m = self.model
        key = ("twin", m._kind, tuple(_jit.tolist(m._rp)), self.start, h, first, n)
        road = _cached_plan(key, m._samples, lambda: [self._road(h, first, n)])[0][1]
        phi, g, cols, n_cols, out, gas = packed
        T.propagate(self.z, phi, g, cols, n_cols, road, n, counting, self.quad, out, gas)

    def _road(self, h: float, first: int, n: int) -> tuple:
        """``(times, road table)`` of the steps ``first .. first + n - 1`` of ``h`` [s]."""
        m = self.model
        times = _jit.zeros(2 * n + 1)
        T.fill_twin_times(self.start, h, first, n, times)
        return times, road_table(m._kind, m._rp, m._samples, times, ascending=True)

    def snapshot(self) -> dict:
        return {"z": _jit.tolist(self.z), "quad": _jit.tolist(self.quad), "done": self.done}

    def restore(self, snap: dict) -> None:
        self.z = _jit.array(snap["z"])
        self.quad = _jit.array(snap["quad"])
        self.done = int(snap["done"])
