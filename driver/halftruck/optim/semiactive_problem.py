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

from halftruck_phys.components import CONTROLLER_PARAMETERS
from halftruck_phys.parameters import DAMPING_CONTROLLED, SUSPENSION_NAMES

from halftruck.optim.problem import DEFAULT_BOUNDS, ProblemError, SuspensionProblem

SEMIACTIVE = "semiactive"
GAINS = ("G_sky_f", "G_sky_r", "G_gnd_f", "G_gnd_r")
#: Gain bounds [N s/m]: up to the passive box's largest damper coefficient.
DEFAULT_BOUNDS[SEMIACTIVE] = {name: (0.0, 60e3) for name in GAINS}


class SemiActiveProblem(SuspensionProblem):
    """Road-damage minimisation over the control law's gains.

    Parameters
    ----------
    springs : dict
        The fixed suspension: the six :data:`SUSPENSION_NAMES` of the passive design (its
        ``c_sf``, ``c_sr`` are kept in the records and unused by the controlled dampers).
    limits : tuple of float
        ``(c_min, c_max)`` of the semi-active dampers [N s/m].
    **kwargs
        As :class:`SuspensionProblem` (road, ``s``, base parameters, record, realisations).
    """

    KINDS = (SEMIACTIVE,)

    def __init__(self, springs: dict, limits: tuple, road: str, s: float, **kwargs):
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
        return {**super().describe(), "springs": self.springs, "limits": list(self.limits)}

    @classmethod
    def from_description(cls, desc: dict) -> "SemiActiveProblem":
        try:
            record = desc.get("record") or {}
            base = {k: v for k, v in desc["base_params"].items()
                    if k not in SUSPENSION_NAMES and k not in CONTROLLER_PARAMETERS}
            if record.get("lead_in") is None:
                base.pop("lead_in", None)
            return cls(desc["springs"], tuple(desc["limits"]), desc["road"], desc["s"],
                       bounds={n: tuple(v) for n, v in desc["bounds"].items()},
                       base_params=base, travel_limit=desc["travel_limit"],
                       realizations=desc.get("realizations"),
                       **{k: record.get(k) for k in ("lead_in", "length", "duration")})
        except (KeyError, TypeError, AttributeError) as exc:
            raise ProblemError(f"problem record is incomplete or malformed ({exc!r})") from None
