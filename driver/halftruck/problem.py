"""The study's optimisation problem, independent of any optimiser (like pymoo's ``Problem``).

Minimise the road-damage index of the FMU over the suspension design variables, subject to

* static deflection of each suspension <= ``s`` (from its static axle load, solving
  ``k d + k' d^3 = W`` in closed form: no simulation needed), and
* maximum dynamic suspension travel ``|defl| <= travel_limit`` (0.2 m) on each axle over the run.

Constraints are returned as ``g <= 0`` values normalised by their limits. Ranking uses
feasibility first (Deb's rules): any feasible design beats any infeasible one, feasible designs
compare by objective, infeasible ones by total violation. No penalty weight is involved.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from halftruck_phys.parameters import ROAD_NAMES, defaults
from halftruck_phys.statics import axle_loads, cubic_spring_deflection

SUSPENSIONS = ("linear", "nonlinear")
ROADS = ("sine", "bump", "random")
ROAD_CODE = {name: code for code, name in ROAD_NAMES.items()}
#: Simulated time per road, as in the study (10 s sine, 5 s bump); random like the sine.
DURATION = {"sine": 10.0, "bump": 5.0, "random": 10.0}
TRAVEL_LIMIT = 0.2

#: The study's eq. 14 bounds in SI: N/m, N/m^3, N s/m.
DEFAULT_BOUNDS = {
    "linear": {"k_sf": (100e3, 1500e3), "k_sr": (100e3, 1500e3),
               "c_sf": (5e3, 60e3), "c_sr": (5e3, 60e3)},
    "nonlinear": {"k1": (0.0, 500e3), "k2": (0.0, 1e8), "k3": (0.0, 500e3), "k4": (0.0, 1e8),
                  "c_sf": (5e3, 60e3), "c_sr": (5e3, 60e3)},
}

#: Violation given to a design whose simulation failed: worse than any computed violation.
FAILED_VIOLATION = 1e9


class ProblemError(ValueError):
    """Invalid problem definition; the message names the field and what is allowed."""


@dataclass
class Evaluation:
    """Outcome of one design.

    Attributes
    ----------
    x : list[float]
        Design variables [SI] in :attr:`SuspensionProblem.names` order.
    road_damage : float
        Objective [N^4] (``nan`` when the simulation failed).
    constraints : dict[str, float]
        Normalised ``g <= 0`` values: ``static_front``, ``static_rear``, ``travel_front``,
        ``travel_rear``.
    violation : float
        Sum of the positive constraint values (0 when feasible).
    indices : dict
        Every index of the run (ride_rms, max_defl_f, ...).
    static_deflection : tuple[float, float]
        Front, rear static deflection [m].
    error : str
        Why the simulation failed ("" when it did not).
    """

    x: list
    road_damage: float
    constraints: dict
    violation: float
    indices: dict = field(default_factory=dict)
    static_deflection: tuple = (math.nan, math.nan)
    error: str = ""

    @property
    def feasible(self) -> bool:
        return self.violation == 0.0 and not self.error

    def rank_key(self) -> tuple:
        """Smaller is better: (infeasible?, violation, objective)."""
        if self.feasible:
            return (0, 0.0, self.road_damage)
        return (1, self.violation, math.inf)

    def fitness(self) -> float:
        """Scalar for a maximising GA that orders exactly like :meth:`rank_key`.

        Feasible designs map to ``(0, 1]`` (``1 / (1 + RD / 1e13 N^4)``, decreasing in road
        damage), infeasible ones to ``-violation < 0``; the GA uses rank-based selection, so only
        this order matters and the scale constants carry no weight. This is the one place
        where the sign convention lives.
        """
        if self.feasible:
            return 1.0 / (1.0 + self.road_damage / 1e13)
        return -self.violation


class SuspensionProblem:
    """Road-damage minimisation for one suspension type, road and static-deflection limit.

    Parameters
    ----------
    suspension : {"linear", "nonlinear"}
        Linear: variables k_sf, k_sr, c_sf, c_sr (k2 = k4 = 0). Nonlinear: k1..k4, c_sf, c_sr.
    road : {"sine", "bump", "random"}
        Road profile; the simulated time follows :data:`DURATION` unless ``duration`` is given.
    s : float
        Allowed static deflection [m], > 0.
    bounds : dict, optional
        Overrides of :data:`DEFAULT_BOUNDS` for this suspension: name -> (low, high) in SI.
    base_params : dict, optional
        Fixed FMU parameters (vehicle, road, mode); defaults are the FMU's (paper mode).
    travel_limit : float
        Maximum dynamic suspension travel [m].
    duration : float, optional
        Simulated time [s].
    """

    def __init__(self, suspension: str, road: str, s: float, *, bounds: dict | None = None,
                 base_params: dict | None = None, travel_limit: float = TRAVEL_LIMIT,
                 duration: float | None = None):
        if suspension not in SUSPENSIONS:
            raise ProblemError(f"suspension {suspension!r} unknown; allowed: linear, nonlinear")
        if road not in ROADS:
            raise ProblemError(f"road {road!r} unknown; allowed: {', '.join(ROADS)}")
        if not (isinstance(s, (int, float)) and math.isfinite(s) and s > 0):
            raise ProblemError(f"s = {s!r} must be a finite static deflection > 0 m")
        if not (math.isfinite(travel_limit) and travel_limit > 0):
            raise ProblemError(f"travel_limit = {travel_limit!r} must be > 0 m")
        self.suspension = suspension
        self.road = road
        self.s = float(s)
        self.travel_limit = float(travel_limit)
        self.duration = float(duration) if duration is not None else DURATION[road]
        box = dict(DEFAULT_BOUNDS[suspension])
        for name, pair in (bounds or {}).items():
            if name not in box:
                raise ProblemError(f"bounds: {name!r} is not a {suspension} design variable; "
                                   f"allowed: {', '.join(box)}")
            try:
                lo, hi = (float(v) for v in pair)
            except (TypeError, ValueError):
                raise ProblemError(f"bounds: {name} must be [low, high] numbers") from None
            if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo <= hi):
                raise ProblemError(f"bounds: {name} = [{lo:g}, {hi:g}] must satisfy "
                                   f"0 <= low <= high (finite, SI)")
            box[name] = (lo, hi)
        self.names = tuple(box)
        self.xl = np.array([box[n][0] for n in self.names])
        self.xu = np.array([box[n][1] for n in self.names])
        params = defaults()
        params.update(base_params or {})
        params["road"] = ROAD_CODE[road]
        self.base_params = params
        self.loads = axle_loads(params["m_s"], params["a1"], params["a2"])

    @property
    def n_var(self) -> int:
        return len(self.names)

    # -- design <-> FMU parameters --------------------------------------------------------------
    def suspension_params(self, x) -> dict:
        """The six FMU suspension parameters [SI] of design ``x``."""
        v = dict(zip(self.names, map(float, x)))
        if self.suspension == "linear":
            return {"k1": v["k_sf"], "k2": 0.0, "k3": v["k_sr"], "k4": 0.0,
                    "c_sf": v["c_sf"], "c_sr": v["c_sr"]}
        return {k: v[k] for k in ("k1", "k2", "k3", "k4", "c_sf", "c_sr")}

    def to_params(self, x) -> dict:
        """Every FMU parameter for design ``x``."""
        return {**self.base_params, **self.suspension_params(x)}

    def from_unit(self, u) -> np.ndarray:
        """Map the unit cube [0, 1]^n to the bounds."""
        return self.xl + np.asarray(u, dtype=float) * (self.xu - self.xl)

    def to_unit(self, x) -> np.ndarray:
        span = np.where(self.xu > self.xl, self.xu - self.xl, 1.0)
        return (np.asarray(x, dtype=float) - self.xl) / span

    # -- constraints --------------------------------------------------------------------------
    def static_deflections(self, x) -> tuple[float, float]:
        """Static deflection of the front and rear suspension [m] (closed form)."""
        sp = self.suspension_params(x)
        w_f, w_r = self.loads
        return (cubic_spring_deflection(sp["k1"], sp["k2"], w_f),
                cubic_spring_deflection(sp["k3"], sp["k4"], w_r))

    def min_static_deflection(self) -> tuple[float, float]:
        """Smallest static deflection attainable inside the bounds (stiffest springs) [m]."""
        return self.static_deflections(self.xu)

    def statically_feasible_exists(self) -> bool:
        return max(self.min_static_deflection()) <= self.s

    def evaluate_outcome(self, x, indices: dict | None, error: str = "") -> Evaluation:
        """Build the :class:`Evaluation` of ``x`` from a run's indices (or its error)."""
        d_f, d_r = self.static_deflections(x)
        g = {"static_front": (d_f - self.s) / self.s, "static_rear": (d_r - self.s) / self.s}
        if error or indices is None:
            g.update({"travel_front": math.nan, "travel_rear": math.nan})
            return Evaluation(x=list(map(float, x)), road_damage=math.nan, constraints=g,
                              violation=FAILED_VIOLATION, indices={},
                              static_deflection=(d_f, d_r), error=error or "no result")
        g["travel_front"] = (indices["max_defl_f"] - self.travel_limit) / self.travel_limit
        g["travel_rear"] = (indices["max_defl_r"] - self.travel_limit) / self.travel_limit
        violation = float(sum(max(0.0, v) for v in g.values()))
        return Evaluation(x=list(map(float, x)), road_damage=float(indices["road_damage"]),
                          constraints=g, violation=violation, indices=dict(indices),
                          static_deflection=(d_f, d_r))

    def describe(self) -> dict:
        return {"suspension": self.suspension, "road": self.road, "s": self.s,
                "travel_limit": self.travel_limit, "duration": self.duration,
                "bounds": {n: [float(lo), float(hi)] for n, lo, hi in
                           zip(self.names, self.xl, self.xu)},
                "base_params": self.base_params}
