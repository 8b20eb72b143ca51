"""The semi-active problem: the gains of the sky-hook/ground-hook law on a fixed passive truck.

The springs are those of a given passive design (so the static deflection is that design's),
the dampers are semi-active (``damping = 2``: the law of :mod:`halftruck_phys.control` inside
the FMU) with coefficients in ``[c_min, c_max]``, by default the passive problem's own damper
bounds, so that the controlled truck can do nothing a passive design of the box could not do at
any one instant. The variables are the four gains ``G_sky_f, G_sky_r, G_gnd_f, G_gnd_r``
[N s/m]; the objective and constraints are :class:`~halftruck.optim.problem.SuspensionProblem`'s
(road damage; static deflection, which the fixed springs meet or not, and travel).
"""

from __future__ import annotations

from halftruck_phys.parameters import DAMPING_CONTROLLED, SUSPENSION_NAMES

from halftruck.optim.problem import DEFAULT_BOUNDS, ProblemError, SuspensionProblem

SEMIACTIVE = "semiactive"
GAINS = ("G_sky_f", "G_sky_r", "G_gnd_f", "G_gnd_r")
#: Gain bounds [N s/m]: up to the passive box's largest damper coefficient.
DEFAULT_BOUNDS[SEMIACTIVE] = {name: (0.0, 60e3) for name in GAINS}
#: The r.m.s. travel constraints of a comparison at equal travel.
RMS_CONSTRAINTS = ("travel_rms_front", "travel_rms_rear")
#: What the problem sets itself over its base parameters (a description's base leaves them).
_SET_HERE = (*GAINS, "c_min", "c_max", "damping")


class SemiActiveProblem(SuspensionProblem):
    """Road-damage minimisation over the control law's gains.

    Parameters
    ----------
    springs : dict
        The fixed suspension: the six :data:`SUSPENSION_NAMES` of the passive design (its
        ``c_sf``, ``c_sr`` are kept in the records and unused by the controlled dampers).
    limits : tuple of float
        ``(c_min, c_max)`` of the semi-active dampers [N s/m].
    travel_rms : tuple of float, optional
        ``(front, rear)`` r.m.s. suspension travel the controlled truck may use at most [m]
        (constraints ``travel_rms_front``, ``travel_rms_rear``): the passive truck's, for a
        comparison at equal travel. None: only the peak travel of the passive problem.
    **kwargs
        As :class:`SuspensionProblem` (road, ``s``, base parameters, record, realisations).
    """

    KINDS = (SEMIACTIVE,)
    box_is_linear = False  # the law's truck is not its own twin: it takes the realisations

    def __init__(self, springs: dict, limits: tuple, road: str, s: float,
                 travel_rms: tuple | None = None, **kwargs):
        missing = [n for n in SUSPENSION_NAMES if n not in springs]
        if missing:
            raise ProblemError(f"springs: {', '.join(missing)} missing")
        c_min, c_max = map(float, limits)
        if not 0.0 <= c_min <= c_max:
            raise ProblemError(f"semi-active limits [{c_min:g}, {c_max:g}] N s/m must satisfy "
                               f"0 <= c_min <= c_max")
        self.springs = {n: float(springs[n]) for n in SUSPENSION_NAMES}
        self.limits = (c_min, c_max)
        base = {**kwargs.pop("base_params", {}), **self.springs, "c_min": c_min,
                "c_max": c_max, "damping": DAMPING_CONTROLLED}
        super().__init__(SEMIACTIVE, road, s, base_params=base, **kwargs)
        self.travel_rms = None
        if travel_rms is not None:
            self.travel_rms = tuple(map(float, travel_rms))
            if len(self.travel_rms) != 2 or not all(v > 0 for v in self.travel_rms):
                raise ProblemError(f"travel_rms {travel_rms!r}: two r.m.s. travels > 0 m "
                                   f"(front, rear)")
            self.constraint_names = tuple(self.constraint_names) + RMS_CONSTRAINTS

    def run_constraints(self, indices: dict) -> dict:
        """The r.m.s. travel limits, when given."""
        if self.travel_rms is None:
            return {}
        return {name: (indices[f"travel_rms_{axle}"] - limit) / limit
                for name, axle, limit in zip(RMS_CONSTRAINTS, "fr", self.travel_rms)}

    def plan_designs(self) -> list[dict]:
        """The record is planned on the truck's passive dampers at the two ends of the
        coefficient range: the law moves between them, and the lightest decays slowest."""
        return [{**self.base_params, "damping": 0, "c_sf": c, "c_sr": c} for c in self.limits]

    def _statically_feasible(self, x: list) -> list | None:
        return list(x)  # the springs are fixed: nothing to raise

    def suspension_params(self, x) -> dict:
        """The fixed springs and dampers and the gains of ``x``."""
        return {**self.springs, **dict(zip(self.names, map(float, x)))}

    def to_x(self, suspension_params: dict) -> list[float]:
        return [float(suspension_params[n]) for n in self.names]

    def describe(self) -> dict:
        return {**super().describe(), "springs": self.springs, "limits": list(self.limits),
                "travel_rms": None if self.travel_rms is None else list(self.travel_rms)}

    @classmethod
    def from_description(cls, desc: dict) -> "SemiActiveProblem":
        try:
            record = desc.get("record") or {}
            base = {k: v for k, v in desc["base_params"].items()
                    if k not in SUSPENSION_NAMES and k not in _SET_HERE}
            if record.get("lead_in") is None:
                base.pop("lead_in", None)
            return cls(desc["springs"], tuple(desc["limits"]), desc["road"], desc["s"],
                       travel_rms=desc.get("travel_rms"),
                       bounds={n: tuple(v) for n, v in desc["bounds"].items()},
                       base_params=base, travel_limit=desc["travel_limit"],
                       realizations=desc.get("realizations"),
                       **{k: record.get(k) for k in ("lead_in", "length", "duration")})
        except (KeyError, TypeError, AttributeError) as exc:
            raise ProblemError(f"problem record is incomplete or malformed ({exc!r})") from None
