"""The study's optimisation problem, independent of any optimiser (like pymoo's ``Problem``).

Minimise the road-damage index of the FMU over the suspension design variables, subject to

* static deflection of each suspension <= ``s`` (from its static axle load, solving
  ``k d + k' d^3 = W`` in closed form: no simulation needed), and
* maximum dynamic suspension travel ``|defl| <= travel_limit`` (0.2 m) on each axle over the run,
* optionally (``road_friendly``) Directive 96/53/EC Annex II's three conditions, from the model
  linearised about its static equilibrium (:func:`halftruck.standards.road_friendly.linear_checks`).

Constraints are returned as ``g <= 0`` values normalised by their limits. Ranking uses
feasibility first (Deb's rules): any feasible design beats any infeasible one, feasible designs
compare by objective, infeasible ones by total violation. No penalty weight is involved.
"""

from __future__ import annotations

import math

import numpy as np

from halftruck_phys.parameters import (ROAD_PROFILE, SPRING_AIR, SUSPENSION_NAMES,
                                       ParameterError, coerce_parameter, defaults)
from halftruck_phys.air_spring import flow_problems
from halftruck_phys.statics import air_springs, cubic_spring_deflection, suspension_loads

from halftruck.core.errors import HalftruckError
from halftruck.core.modes import mode_of
from halftruck.model.realizations import (OPTIMIZE_REALIZATIONS, RealizationError, check_count,
                                          is_random, realizations)
from halftruck.model.record_plan import (OPTIMIZE_POOLED_ERROR, OWN_TWIN_REALIZATIONS, RecordPlan,
                                         RecordPlanError,
                                         check_lead_in, check_length, plan_over, slowest_decay)
from halftruck.model.road_spec import RoadSpecError, check_covers, parse_road
from halftruck.records.design import Design
from halftruck.records.profile import RoadProfile
from halftruck.standards.road_friendly import LINEAR_CONSTRAINTS, linear_checks

SUSPENSIONS = ("linear", "nonlinear")
#: The suspensions one optimisation poses (a sweep over ``s`` takes the steel ones only: an air
#: spring has no static deflection).
POINT_SUSPENSIONS = SUSPENSIONS + ("air",)
TRAVEL_LIMIT = 0.2
#: Largest levelled gauge pressure [Pa] an air design may need to carry its laden axle: a round
#: 8 bar, within the maximum working pressures of commercial-vehicle bellows (about 7-10 bar).
AIR_PRESSURE_LIMIT = 8e5
#: An air design's constraints. A levelled spring stands at its ride height under any load:
#: the static deflection that keeps a steel spring stiff does not bind it (that is what lets
#: an air suspension be soft). In its place its levelled pressure is limited, its travel as a
#: steel spring's, and Annex II's three conditions (the 2.0-Hz limit among them) are always on.
#: A given ``s`` limits its equivalent static deflection ``W / k_static`` too (the deflection a
#: linear spring of the same quasi-static stiffness would take: ``static_front``,
#: ``static_rear`` first).
AIR_CONSTRAINTS = ("pressure_front", "pressure_rear", "travel_front", "travel_rear")
#: Largest allowed static deflection s [m]: a suspension that sinks more than this under its
#: static load is no vehicle suspension (the study's grid ends at 0.3 m).
MAX_S = 10.0
#: Constraint names, each a normalised ``g <= 0`` (the order of every constraint vector);
#: a road-friendly problem adds :data:`~halftruck.standards.road_friendly.LINEAR_CONSTRAINTS`.
CONSTRAINTS = ("static_front", "static_rear", "travel_front", "travel_rear")

#: The study's eq. 14 bounds in SI: N/m, N/m^3, N s/m.
DEFAULT_BOUNDS = {
    "linear": {"k_sf": (100e3, 1500e3), "k_sr": (100e3, 1500e3),
               "c_sf": (5e3, 60e3), "c_sr": (5e3, 60e3)},
    "nonlinear": {"k1": (0.0, 500e3), "k2": (0.0, 1e8), "k3": (0.0, 500e3), "k4": (0.0, 1e8),
                  "c_sf": (5e3, 60e3), "c_sr": (5e3, 60e3)},
    # Per axle, two rolling-lobe bellows of the ranges commercial-vehicle catalogues list
    # (effective diameters about 180-320 mm, 10-60 l at design height), a reservoir of 5-50 l
    # per bellows behind a 1-m pipe of 3-6 mm (docs/optimization.md), the study's damper range.
    # Over this box the pipe's laminar time constant stays above 2.9 ms, two solver steps at
    # the default 1 ms (the flow's RK4 limit, halftruck_phys.air_spring); bellows without a
    # reservoir: bounds air_reservoir_f = air_reservoir_r = [0, 0].
    "air": {**{f"{name}_{axle}": box for axle in ("f", "r") for name, box in (
        ("air_area", (0.05, 0.16)), ("air_volume", (0.02, 0.12)), ("air_reservoir", (0.01, 0.1)),
        ("air_pipe_diameter", (0.003, 0.006)))},
        "c_sf": (5e3, 60e3), "c_sr": (5e3, 60e3)},
}

#: Violation given to a design whose simulation failed: worse than any computed violation.
FAILED_VIOLATION = 1e9


def limit_text(s: float | None) -> str:
    """A problem's static limit in words (``s`` of its record; None: an air design's)."""
    if s is None:
        return (f"levelled air springs (no static deflection; levelled pressure <= "
                f"{AIR_PRESSURE_LIMIT / 1e5:g} bar)")
    return f"static deflection s <= {s:g} m"


class ProblemError(HalftruckError, ValueError):
    """Invalid problem definition; the message names the field and what is allowed."""


def design_box(suspension: str, overrides: dict | None = None) -> dict:
    """:data:`DEFAULT_BOUNDS` of ``suspension`` with ``overrides`` (name -> [low, high], SI)
    checked and applied; the one place bounds are validated.

    Raises
    ------
    ProblemError
        For an unknown variable, a value that is not a pair of numbers, or a pair outside
        ``0 <= low <= high`` (finite).
    """
    box = dict(DEFAULT_BOUNDS[suspension])
    for name, pair in (overrides or {}).items():
        if name not in box:
            raise ProblemError(f"bounds: {name!r} is not a {suspension} design variable; "
                               f"allowed: {', '.join(box)}")
        if not (isinstance(pair, (list, tuple)) and len(pair) == 2
                and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in pair)):
            raise ProblemError(f"bounds: {name} = {pair!r} must be [low, high], two numbers "
                               f"in SI")
        lo, hi = float(pair[0]), float(pair[1])
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo <= hi):
            raise ProblemError(f"bounds: {name} = [{lo:g}, {hi:g}] must satisfy "
                               f"0 <= low <= high (finite, SI)")
        box[name] = (lo, hi)
    return box


class SuspensionProblem:
    """Road-damage minimisation for one suspension type, road and static-deflection limit.

    Parameters
    ----------
    suspension : {"linear", "nonlinear"}
        Linear: variables k_sf, k_sr, c_sf, c_sr (k2 = k4 = 0). Nonlinear: k1..k4, c_sf, c_sr.
    road : str
        Road specification (``halftruck.model.road_spec``: sine, bump, random, iso:C, profile:PATH);
        the analysed time follows ``ROAD_DURATION`` unless ``duration`` or ``length`` is given;
        on a random road the lead-in and record are planned over the design box
        (:meth:`plan_designs`, :func:`~halftruck.model.record_plan.plan_over` with the target
        :data:`~halftruck.model.record_plan.OPTIMIZE_POOLED_ERROR`).
    s : float
        Allowed static deflection [m], > 0.
    bounds : dict, optional
        Overrides of :data:`DEFAULT_BOUNDS` for this suspension: name -> (low, high) in SI.
    base_params : dict, optional
        Fixed FMU parameters (vehicle, road, mode); defaults are the FMU's (``gravity`` false:
        paper mode; the command line defaults to preloaded, :mod:`halftruck.core.modes`). In
        preloaded mode a design without a static equilibrium (no stiffness on an axle) is
        infeasible with that reason.
    travel_limit : float
        Maximum dynamic suspension travel [m].
    duration : float, optional
        Analysed time after the lead-in [s] (:attr:`duration` is then the whole run's).
    length : float, optional
        Analysed road after the lead-in [m], instead of ``duration``.
    lead_in : float, optional
        Road before the analysed record [m] (default: planned on a random road, else a
        ``lead_in`` of ``base_params`` or 0).
    road_friendly : bool
        Add Annex II's frequency, damping and removed-damper conditions (linearised).
    realizations : int, optional
        On a random road (iso, random): realisations every design is simulated on, the same
        seeds for all (common random numbers), its indices their means; default
        :data:`~halftruck.model.realizations.OPTIMIZE_REALIZATIONS`, or
        :data:`~halftruck.model.record_plan.OWN_TWIN_REALIZATIONS` when every design of the
        box is its own linear twin (its figures are exact). 1 on any other road.
    """

    #: The suspension types this class poses (a subclass adds its own).
    KINDS = POINT_SUSPENSIONS
    #: Whether every design of the box is linear when the designs its record is planned on are
    #: (a controlled truck's record is planned on passive ones, and it is not linear).
    box_is_linear = True

    def __init__(self, suspension: str, road: str, s: float, *, bounds: dict | None = None,
                 base_params: dict | None = None, travel_limit: float = TRAVEL_LIMIT,
                 duration: float | None = None, road_friendly: bool = False,
                 realizations: int | None = None, length: float | None = None,
                 lead_in: float | None = None, twin: bool = True):
        if suspension not in self.KINDS:
            raise ProblemError(f"suspension {suspension!r} unknown; allowed: "
                               f"{', '.join(self.KINDS)}")
        try:
            spec = parse_road(road)
        except RoadSpecError as exc:
            raise ProblemError(str(exc)) from None
        #: Whether the design is an air suspension (levelled springs: no static limit s).
        self.air = suspension == "air"
        if self.air:
            road_friendly = True
        if (s is not None or not self.air) and (
                isinstance(s, bool) or not (isinstance(s, (int, float)) and math.isfinite(s)
                                            and 0 < s <= MAX_S)):
            raise ProblemError(f"s = {s!r} must be a static deflection in (0, {MAX_S:g}] m")
        if not (isinstance(travel_limit, (int, float)) and math.isfinite(travel_limit)
                and travel_limit > 0):
            raise ProblemError(f"travel_limit = {travel_limit!r} must be > 0 m")
        self.suspension = suspension
        self.road_spec = spec
        self.road = spec.text
        self.road_friendly = bool(road_friendly)
        static = ("static_front", "static_rear") if s is not None else ()
        self.constraint_names = ((static + AIR_CONSTRAINTS if self.air else CONSTRAINTS)
                                 + (LINEAR_CONSTRAINTS if self.road_friendly else ()))
        #: The static-deflection limit [m]; None: an air design without one.
        self.s = None if s is None else float(s)
        self.travel_limit = float(travel_limit)
        self.twin = bool(twin)
        try:
            self.record_inputs = {"lead_in": check_lead_in(lead_in),
                                  "length": check_length(length, "length"),
                                  "duration": check_length(duration, "duration")}
        except RecordPlanError as exc:
            raise ProblemError(str(exc)) from None
        if length is not None and duration is not None:
            raise ProblemError("length and duration exclude each other: give one")
        box = design_box(suspension, bounds)
        self.names = tuple(box)
        self.xl = np.array([box[n][0] for n in self.names])
        self.xu = np.array([box[n][1] for n in self.names])
        params = defaults()
        for name, value in (base_params or {}).items():
            try:
                params[name] = coerce_parameter(name, value)
            except ParameterError as exc:
                raise ProblemError(f"base_params: {exc}") from None
        params.update(spec.params)
        if self.air:
            if not params["gravity"]:
                raise ProblemError("an air suspension is levelled for its load: it needs the "
                                   "preloaded mode (gravity = true, --mode preloaded)")
            params.update({"spring_f": SPRING_AIR, "spring_r": SPRING_AIR})
        if self.record_inputs["lead_in"] is None and "lead_in" in (base_params or {}):
            self.record_inputs["lead_in"] = params["lead_in"]
        self.base_params = params
        if not is_random(params):
            realizations = 1
        try:
            self.realizations = check_count(OPTIMIZE_REALIZATIONS if realizations is None
                                            else realizations, "realizations")
        except RealizationError as exc:
            raise ProblemError(str(exc)) from None
        #: The static loads [N] of the front and rear suspension at the load case.
        self.loads = suspension_loads(params)
        #: The lead-in and record on a random road (None elsewhere).
        self.record_plan: RecordPlan | None = None
        self._plan_record()
        if (realizations is None and self.record_plan is not None and self.record_plan.linear
                and self.box_is_linear):
            # Every design of the box is its own linear twin: its figures are exact, and one
            # realisation gives its maxima and checks that no tyre leaves the road.
            self.realizations = OWN_TWIN_REALIZATIONS
            self._plan_record()
        if params["road"] == ROAD_PROFILE:
            self._check_profile_length()

    def _plan_record(self) -> None:
        """The lead-in and the run's :attr:`duration` [s], lead-in included."""
        given = self.record_inputs
        p = self.base_params
        if is_random(p):
            try:
                self.record_plan = plan_over(self.plan_designs(), self.realizations,
                                             lead_in=given["lead_in"], length=given["length"],
                                             duration=given["duration"],
                                             target=OPTIMIZE_POOLED_ERROR, twin=self.twin)
            except RecordPlanError as exc:
                raise ProblemError(str(exc)) from None
            p.update({"twin": False, "twin_lead_in": 0.0, **self.record_plan.run_params()})
            self.duration = self.record_plan.duration
            return
        p["lead_in"] = float(given["lead_in"] or 0.0)
        record = (given["length"] / p["V"] if given["length"] is not None
                  else given["duration"] or self.road_spec.duration)
        self.duration = p["lead_in"] / p["V"] + record

    def plan_designs(self) -> list[dict]:
        """The designs the record is planned over: the corners of the bounds with the lower
        stiffness ends raised to the static-deflection limit ``s`` (the designs that can be
        feasible; the softest springs and the lightest dampers decay slowest), without those
        whose linearised motion has a mode that does not decay (no stiffness about the
        equilibrium). None left: the box's centre."""
        import itertools

        found = []
        for corner in self._corners():
            x = [self.xu[i] if c else self.xl[i] for i, c in enumerate(corner)]
            x = self._statically_feasible(x)
            if x is None:
                continue
            p = self.to_params(x)
            try:
                if math.isfinite(slowest_decay(p)[0]):
                    found.append(p)
            except (RuntimeError, np.linalg.LinAlgError):
                continue  # no static equilibrium: no design of the problem
        return found or [self.to_params(0.5 * (self.xl + self.xu))]

    def _corners(self):
        """The corners of the box :meth:`plan_designs` plans over: every corner; for an air
        design the front and rear variables of a kind at the same end (32, not 1024)."""
        import itertools

        if not self.air:
            return itertools.product((0, 1), repeat=self.n_var)
        kinds = sorted({n.rsplit("_", 1)[0] if n.startswith("air_") else "c"
                        for n in self.names})

        def kind(name):
            return name.rsplit("_", 1)[0] if name.startswith("air_") else "c"

        return ([ends[kinds.index(kind(n))] for n in self.names]
                for ends in itertools.product((0, 1), repeat=len(kinds)))

    def _statically_feasible(self, x: list) -> list | None:
        """``x`` with each axle's stiffness raised to meet ``s`` (the linear stiffness, else the
        cubic, within the bounds), or None when neither can; an air design's area raised to
        carry its axle within :data:`AIR_PRESSURE_LIMIT`."""
        x = list(x)
        idx = {n: i for i, n in enumerate(self.names)}
        if self.air:
            for axle, w in zip("fr", self.loads):
                i = idx[f"air_area_{axle}"]
                need = w / AIR_PRESSURE_LIMIT
                if x[i] < need:
                    if need > self.xu[i]:
                        return None
                    x[i] = need
            # Stiff enough only: the bellows shrunk to the volume that meets s.
            for axle, d in zip("fr", self.static_deflections(x)):
                if self.s is not None and d > self.s:
                    i, r = idx[f"air_volume_{axle}"], idx[f"air_reservoir_{axle}"]
                    # d grows with the whole volume V_0 + V_r (k_static = n p0 A^2 / it).
                    need = (x[i] + x[r]) * self.s / d - x[r]
                    if need < self.xl[i]:
                        return None
                    x[i] = need
            return x
        pairs = ((("k_sf", None), ("k_sr", None)) if self.suspension == "linear"
                 else (("k1", "k2"), ("k3", "k4")))
        for (lin, cub), w in zip(pairs, self.loads):
            i, j = idx[lin], idx.get(cub)
            k_cub = x[j] if j is not None else 0.0
            if cubic_spring_deflection(x[i], k_cub, w) <= self.s:
                continue
            need = (w - k_cub * self.s**3) / self.s
            if self.xl[i] <= need <= self.xu[i]:
                x[i] = need
            elif j is not None and self.xl[j] <= (w - x[i] * self.s) / self.s**3 <= self.xu[j]:
                x[j] = (w - x[i] * self.s) / self.s**3
            else:
                return None
        return x

    def _check_profile_length(self) -> None:
        p = self.base_params
        try:
            check_covers(self.road_spec, p["V"] * self.duration,
                         f"{self.duration:g} s at {p['V'] * 3.6:g} km/h", p["road_dx"])
        except RoadSpecError as exc:
            raise ProblemError(str(exc)) from None

    def bound_pairs(self) -> list[list[float]]:
        """``[low, high]`` of each design variable, in the order of ``x`` [SI]."""
        return [[float(lo), float(hi)] for lo, hi in zip(self.xl, self.xu)]

    @property
    def n_var(self) -> int:
        return len(self.names)

    @property
    def mode(self) -> str:
        """``paper`` or ``preloaded`` (:mod:`halftruck.core.modes`), from the fixed parameters."""
        return mode_of(self.base_params)

    # -- design <-> FMU parameters --------------------------------------------------------------
    def suspension_params(self, x) -> dict:
        """The six FMU suspension parameters [SI] of design ``x``."""
        v = dict(zip(self.names, map(float, x)))
        if self.air:
            return v
        if self.suspension == "linear":
            v = {"k1": v["k_sf"], "k2": 0.0, "k3": v["k_sr"], "k4": 0.0, **v}
        return {k: v[k] for k in SUSPENSION_NAMES}

    def to_x(self, suspension_params: dict) -> list[float]:
        """Design variables of a set of the six suspension parameters (the inverse of
        :meth:`suspension_params` for a design of this suspension type)."""
        alias = {"k_sf": "k1", "k_sr": "k3"}
        return [float(suspension_params[alias.get(n, n)]) for n in self.names]

    def to_params(self, x) -> dict:
        """Every FMU parameter for design ``x``."""
        return {**self.base_params, **self.suspension_params(x)}

    def runs(self, x) -> list[dict]:
        """The runs design ``x`` is judged by: one per realisation of the road."""
        return realizations(self.to_params(x), self.realizations)

    def unrunnable(self, x) -> str:
        """Why design ``x`` cannot be simulated at all (empty when it can): an air design whose
        pipe lets the air settle faster than the integrator can follow (bounds widened past
        :data:`DEFAULT_BOUNDS`'). Such a design is infeasible with that reason, unsimulated."""
        if not self.air:
            return ""
        p = self.to_params(x)
        springs = air_springs(p)
        return "; ".join(msg for spring, axle in zip(springs, "fr")
                         for msg in flow_problems(spring, axle, float(p["solver_step"])))

    def from_unit(self, u) -> np.ndarray:
        """Map the unit cube [0, 1]^n to the bounds."""
        return self.xl + np.asarray(u, dtype=float) * (self.xu - self.xl)

    def to_unit(self, x) -> np.ndarray:
        span = np.where(self.xu > self.xl, self.xu - self.xl, 1.0)
        return (np.asarray(x, dtype=float) - self.xl) / span

    # -- constraints --------------------------------------------------------------------------
    def static_deflections(self, x, suspension_params: dict | None = None
                           ) -> tuple[float, float]:
        """Static deflection of the front and rear suspension [m] (closed form);
        ``suspension_params``: those of ``x``, when the caller has them already."""
        if self.air:  # the equivalent static deflections W / k_static (see AIR_CONSTRAINTS)
            p = self.to_params(x)
            return tuple(w / spring.stiffness_low()
                         for w, spring in zip(self.loads, air_springs(p)))
        sp = suspension_params or self.suspension_params(x)
        w_f, w_r = self.loads
        return (cubic_spring_deflection(sp["k1"], sp["k2"], w_f),
                cubic_spring_deflection(sp["k3"], sp["k4"], w_r))

    def levelled_pressures(self, x) -> tuple[float, float]:
        """The gauge pressures [Pa] an air design's bellows hold to carry the front and rear
        axle at the load case (``W / A``)."""
        v = dict(zip(self.names, map(float, x)))
        return tuple(w / v[f"air_area_{axle}"] for axle, w in zip("fr", self.loads))

    def point_label(self) -> str:
        """What names this point beside suspension and road: ``s=...`` (``no s``: an air
        design without one)."""
        return "no s" if self.s is None else f"s={self.s:g}"

    def min_static_deflection(self) -> tuple[float, float]:
        """Smallest static deflection attainable inside the bounds (stiffest springs) [m]."""
        return self.static_deflections(self.xu)

    def statically_feasible_exists(self) -> bool:
        if self.air:  # the stiffest bellows (largest area, least volume) for s
            stiff = [hi if "area" in n else lo for n, lo, hi in zip(self.names, self.xl,
                                                                     self.xu)]
            return (max(self.levelled_pressures(self.xu)) <= AIR_PRESSURE_LIMIT
                    and (self.s is None or max(self.static_deflections(stiff)) <= self.s))
        return max(self.min_static_deflection()) <= self.s

    def static_infeasibility(self) -> str | None:
        """Why no design inside the bounds can meet ``s`` (None when one can)."""
        if self.statically_feasible_exists():
            return None
        if self.air:
            p_f, p_r = self.levelled_pressures(self.xu)
            if max(p_f, p_r) > AIR_PRESSURE_LIMIT:
                return (f"the largest bellows inside the bounds need {p_f / 1e5:.3g} bar front, "
                        f"{p_r / 1e5:.3g} bar rear to carry the truck; at most "
                        f"{AIR_PRESSURE_LIMIT / 1e5:g} bar is allowed")
            return (f"the stiffest bellows inside the bounds (largest area, least volume) have "
                    f"an equivalent static deflection above s = {self.s:g} m")
        d_f, d_r = self.min_static_deflection()
        return (f"the stiffest springs inside the bounds give static deflections front "
                f"{d_f:.4g} m, rear {d_r:.4g} m; s = {self.s:g} m cannot be met")

    def evaluate_outcome(self, x, indices: dict | None, error: str = "") -> Design:
        """The :class:`~halftruck.records.design.Design` of ``x`` from a run's indices (or its error).

        A run whose road damage or travel is not a finite number counts as failed: no ranking
        can use it.
        """
        x = [float(v) for v in x]
        sp = self.suspension_params(x)
        d_f, d_r = self.static_deflections(x, sp)
        static = {"front": d_f, "rear": d_r}
        g = ({} if self.s is None else
             {"static_front": (d_f - self.s) / self.s, "static_rear": (d_r - self.s) / self.s})
        if self.air:
            p_f, p_r = self.levelled_pressures(x)
            g.update({"pressure_front": (p_f - AIR_PRESSURE_LIMIT) / AIR_PRESSURE_LIMIT,
                      "pressure_rear": (p_r - AIR_PRESSURE_LIMIT) / AIR_PRESSURE_LIMIT})
        if self.mode == "preloaded" and not self.air:
            for axle, (k_lin, k_cub) in (("front", ("k1", "k2")), ("rear", ("k3", "k4"))):
                if sp[k_lin] == 0.0 and sp[k_cub] == 0.0:
                    error = (f"no static equilibrium: {k_lin} = {k_cub} = 0, the {axle} "
                             f"suspension cannot carry the loaded truck")
        if not error and indices is not None:
            bad = [n for n in ("road_damage", "max_defl_f", "max_defl_r")
                   if not math.isfinite(indices.get(n, math.nan))]
            if bad:
                error = f"non-finite {', '.join(bad)} ({', '.join(str(indices.get(n)) for n in bad)})"
        if error or indices is None:
            g.update({c: math.nan for c in self.constraint_names if c not in g})
            return Design(x=x, params=sp, road_damage=math.nan,
                          indices={}, static_deflection=static, constraints=g,
                          violation=FAILED_VIOLATION, error=error or "no result")
        g["travel_front"] = (indices["max_defl_f"] - self.travel_limit) / self.travel_limit
        g["travel_rear"] = (indices["max_defl_r"] - self.travel_limit) / self.travel_limit
        if self.road_friendly:
            g.update(linear_checks({**self.base_params, **sp}))
        g.update(self.run_constraints(indices))
        violation = float(sum(max(0.0, g[c]) for c in self.constraint_names))
        return Design(x=x, params=sp,
                      road_damage=float(indices["road_damage"]), indices=dict(indices),
                      static_deflection=static,
                      constraints={c: g[c] for c in self.constraint_names}, violation=violation)

    def run_constraints(self, indices: dict) -> dict:
        """Constraints a subclass adds from a run's indices (``g <= 0`` when met)."""
        return {}

    def describe(self) -> dict:
        """Everything that defines the problem, as JSON data (see :meth:`from_description`)."""
        return {"mode": self.mode, "suspension": self.suspension, "road": self.road, "s": self.s,
                "travel_limit": self.travel_limit, "duration": self.duration,
                "road_friendly": self.road_friendly, "realizations": self.realizations,
                "bounds": {n: [float(lo), float(hi)] for n, lo, hi in
                           zip(self.names, self.xl, self.xu)},
                "base_params": self.base_params, **self._input_digests(),
                "record": {**self.record_inputs, "twin": self.twin,
                           "plan": (self.record_plan.to_dict() if self.record_plan else None)}}

    def _input_digests(self) -> dict:
        # A file is named by its path in records, but what shapes the result is its content:
        # its SHA-256 makes it part of every run identity built from this description.
        profile = self.base_params.get("road_file")
        return {"road_file_sha256": profile.sha256} if isinstance(profile, RoadProfile) else {}

    @classmethod
    def from_description(cls, desc: dict) -> "SuspensionProblem":
        """The problem of a :meth:`describe` record (e.g. from a sweep's ``sweep.json``)."""
        try:
            bounds = {n: tuple(v) for n, v in desc["bounds"].items()}
            record = desc.get("record")
            given = ({k: record.get(k) for k in ("lead_in", "length", "duration")} if record
                     else {"duration": desc["duration"]})
            base = dict(desc["base_params"])
            if record is not None and record.get("lead_in") is None:
                for name in ("lead_in", "twin_lead_in", "twin"):
                    base.pop(name, None)  # planned, not given: planned again from the box
            problem = cls(desc["suspension"], desc["road"], desc["s"], bounds=bounds,
                          base_params=base, travel_limit=desc["travel_limit"],
                          road_friendly=bool(desc.get("road_friendly", False)),
                          realizations=desc.get("realizations"),
                          twin=bool(record.get("twin", True)) if record else True, **given)
        except (KeyError, TypeError, AttributeError) as exc:
            raise ProblemError(f"problem record is incomplete or malformed ({exc!r})") from None
        recorded = desc.get("road_file_sha256")
        now = problem._input_digests().get("road_file_sha256")
        if recorded is not None and recorded != now:
            raise ProblemError(f"road {problem.road}: the file's content changed since the run "
                               f"was recorded (SHA-256 {now} now, {recorded} then); restore it "
                               f"or run again")
        return problem
