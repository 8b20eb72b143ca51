"""Result records of an optimisation: the GA's outcome, the refinement's, and the final answer.

``result.json`` is :meth:`OptimizationResult.to_dict`: its top level is the **final answer**
(the refined design when the refinement was accepted, else the GA's), with the pure GA result
under ``ga`` and the refinement under ``refinement``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from halftruck.core.modes import mode_of
from halftruck.records.design import Design
from halftruck.records.serial import Record, jsonable

#: Top-level keys of result.json that are the final design's (see :meth:`Design.to_dict`).
_DESIGN_KEYS = ("feasible", "x", "params", "road_damage", "indices", "static_deflection",
                "constraints", "violation", "error")


@dataclass
class GARun(Record):
    """The genetic algorithm's own outcome.

    Attributes
    ----------
    design : Design
        Best design of every one the GA evaluated (Deb's rules).
    generations_run : int
    evaluations : int
        Distinct designs simulated.
    stalled : bool
        Whether the run ended by the stall criterion rather than the generation limit.
    history : list[dict]
        Per generation: ``generation``, ``best_road_damage`` [N^4] (None before the first
        feasible design), ``best_violation``, ``simulations`` (cumulative).
    """

    design: Design
    generations_run: int
    evaluations: int
    stalled: bool = False
    history: list = field(default_factory=list)


@dataclass
class Refinement(Record):
    """A local refinement from the GA's best design.

    Attributes
    ----------
    design : Design
        Best feasible design the refinement reached.
    accepted : bool
        Feasible and strictly better than the starting design.
    method : str
    evaluations : int
        Distinct designs it simulated.
    improvement_pct : float
        Road damage less than the starting design [%].
    wall_time_s : float
        The refinement's wall time [s] (COBYLA and its simulations).
    sim_seconds : float
        The part of it spent in simulations [s] (the rest is COBYLA's own work).
    """

    design: Design
    accepted: bool
    method: str
    evaluations: int
    improvement_pct: float = field(metadata={"null": 0.0})  # null: no improvement
    wall_time_s: float = 0.0
    sim_seconds: float = 0.0


@dataclass
class OptimizationResult:
    """Outcome of one optimisation (``result.json``).

    Attributes
    ----------
    suspension, road : str
    s : float
        Allowed static deflection [m].
    message : str
        One sentence on how the run ended.
    design : Design or None
        The final answer; None when the static limit cannot be met inside the bounds.
    chosen : str or None
        ``"refinement"`` or ``"ga"``: where :attr:`design` comes from.
    ga : GARun or None
    refinement : Refinement or None
    min_static_deflection : dict or None
        ``front``/``rear`` [m] of the stiffest springs, when no design can meet ``s``.
    problem, settings : dict
        The problem's description and the resolved GA settings.
    model : str
        SHA-256 of the FMU (or the executor's model label) the designs were simulated with.
    wall_time_s : float
    road_friendly : dict or None
        Directive 96/53/EC Annex II verdict of :attr:`design` (simulated test; see
        :meth:`halftruck.standards.road_friendly.RoadFriendlyResult.verdict`).
    fresh_realizations : dict or None
        On a random road: :attr:`design` on realisations it was not optimised on (seeds after
        the problem's), each index pooled as ``{"mean", "ci95", "realizations", "pooled"}``.
    exact : dict or None
        The exact stationary figures of :attr:`design` (a linear design on an ISO road), to
        which its fresh figures are compared.
    """

    suspension: str
    road: str
    s: float
    message: str
    design: Design | None
    chosen: str | None = None
    ga: GARun | None = None
    refinement: Refinement | None = None
    min_static_deflection: dict | None = None
    problem: dict = field(default_factory=dict)
    settings: dict = field(default_factory=dict)
    model: str = ""
    wall_time_s: float = 0.0
    road_friendly: dict | None = None
    fresh_realizations: dict | None = None
    exact: dict | None = None

    @property
    def feasible(self) -> bool:
        return self.design is not None and self.design.feasible

    @property
    def mode(self) -> str:
        """The model's mode the designs were simulated in (:mod:`halftruck.core.modes`)."""
        return mode_of(self.problem.get("base_params", {}))

    @property
    def point_key(self) -> str:
        """``mode/suspension/road/s``: the point's name in a sweep (e.g. ``verify.json``)."""
        return (f"{self.mode}/{self.suspension}/{self.road}/"
                + ("air" if self.s is None else f"{self.s:.4f}"))

    @property
    def evaluations(self) -> int:
        """Simulations of the GA and the refinement together."""
        return ((self.ga.evaluations if self.ga else 0)
                + (self.refinement.evaluations if self.refinement else 0))

    def to_dict(self) -> dict:
        d = {"mode": self.mode, "suspension": self.suspension, "road": self.road, "s": self.s,
             "message": self.message, "chosen": self.chosen}
        if self.design is not None:
            d.update(self.design.to_dict())
        else:
            d.update({k: None for k in _DESIGN_KEYS})
            d["feasible"] = False
        d.update({"min_static_deflection": self.min_static_deflection,
                  "ga": self.ga.to_dict() if self.ga else None,
                  "refinement": self.refinement.to_dict() if self.refinement else None,
                  "problem": self.problem, "settings": self.settings, "model": self.model,
                  "wall_time_s": self.wall_time_s, "road_friendly": self.road_friendly,
                  "fresh_realizations": self.fresh_realizations, "exact": self.exact})
        fresh = self.out_of_sample()
        if fresh is not None:
            # The top level is the design's out-of-sample figures: the optimiser chose it on
            # its training realisations, where its noise was kindest (selection bias). Its
            # training figures are kept, named as what they are.
            d["training"] = {"road_damage": self.design.road_damage,
                             "indices": dict(self.design.indices),
                             "realizations": self.problem.get("realizations")}
            d["road_damage"] = fresh["road_damage"]["mean"]
            d["road_damage_ci95"] = fresh["road_damage"]["ci95"]
            d["indices"] = {name: x["mean"] for name, x in fresh.items()}
        return jsonable(d)

    def out_of_sample(self) -> dict | None:
        """The design's fresh pooled figures (:attr:`fresh_realizations`) when it has them."""
        fresh = self.fresh_realizations
        if self.design is None or not fresh or "error" in fresh or "road_damage" not in fresh:
            return None
        return fresh

    @classmethod
    def from_dict(cls, d: dict) -> "OptimizationResult":
        """The record of a ``result.json`` (raises KeyError/TypeError/ValueError if malformed)."""
        if not isinstance(d, dict):
            raise TypeError("a result record must be a JSON object")
        if d.get("training"):  # the design record holds the optimiser's own figures
            d = {**d, "road_damage": d["training"]["road_damage"],
                 "indices": d["training"]["indices"]}
        design = Design.from_dict(d) if d.get("x") is not None else None
        return cls(suspension=str(d["suspension"]), road=str(d["road"]), s=None if d["s"] is None else float(d["s"]),
                   message=str(d["message"]), design=design, chosen=d.get("chosen"),
                   ga=GARun.from_dict(d["ga"]) if d.get("ga") else None,
                   refinement=Refinement.from_dict(d["refinement"]) if d.get("refinement")
                   else None,
                   min_static_deflection=d.get("min_static_deflection"),
                   problem=dict(d["problem"]), settings=dict(d["settings"]),
                   model=str(d.get("model", "")), wall_time_s=float(d.get("wall_time_s", 0.0)),
                   road_friendly=d.get("road_friendly"),
                   fresh_realizations=d.get("fresh_realizations"), exact=d.get("exact"))
