"""``halftruck semiactive``: the controlled truck judged as a reviewer would.

1. **The passive baseline** is the best linear passive design of the static-deflection limit
   ``s`` on the ISO road at the design speed: the exact stationary optimum
   (:func:`~halftruck.optim.stationary.exact_optimum`, no simulation, no noise).
2. **The semi-active truck** keeps that design's springs (the same static deflection) and gets
   semi-active dampers whose coefficients stay within the passive problem's own damper bounds
   (``[c_min, c_max]``), behind the valve's first-order lag (``damper_lag``, 15 ms by default)
   and saturating at ``F_damper_max``. Its four gains (sky-hook and ground-hook, per axle) are
   optimised by the project's GA on the same objective, road damage, over common realisations
   (:class:`~halftruck.optim.semiactive_problem.SemiActiveProblem`), from each of ``seeds``
   (at least three): the spread of the gains and of the gain is reported, and the seed whose
   optimised objective is least gives the truck judged everywhere else (its figures are all
   judged on fresh roads, so that choice biases none of them).
3. **Fair travel**: the same GA with the passive truck's exact r.m.s. travel as a limit per
   axle (``travel_rms_front``, ``travel_rms_rear``), reported beside the unconstrained gains.
4. **Judging**: every truck drives the same fresh ISO realisations (none a GA saw) after one
   lead-in and over one record planned for all. Each figure (road stress, road damage, DLC,
   weighted acceleration a_w, suspension travel, lift-off, damper force) is pooled with its
   95 % interval (:mod:`halftruck.model.realizations`), and its change from passive is a
   paired ratio estimate with its own 95 % interval.
5. **The lag curve**: the chosen gains judged at each valve lag of ``lags``.
6. **Off the design point**: both trucks on every ISO class of ``map_roads`` at every speed of
   ``map_speeds`` and each load case of ``map_loads``; where the controller's DLC gain falls
   short (a paired interval that does not exclude no change, or under :data:`KEPT_SHARE` of
   the design point's reduction, on either axle), the gains are re-optimised at that corner
   (one per load and speed, its worst class; at most ``reoptimize``, the worst first) and
   judged there again on fresh roads.
7. **Fail-safe**: the Annex II test (:mod:`halftruck.standards.road_friendly`) of the truck
   with its dampers stuck at ``c_min`` and at ``c_max``, of the working semi-active truck and of
   the passive one.
8. **The active limit** (:mod:`halftruck.optim.active_limit`): the least DLC any linear
   full-state controller reaches at each r.m.s. force budget with the passive truck's travel,
   and where the passive and semi-active trucks lie against it.

Published work (Valasek et al. 1997, *Vehicle System Dynamics* 27, 289-303; heavy-vehicle
simulations) reports up to about 20 % lower dynamic tyre forces with ground-hook control; the
report says, from this run's numbers, whether this model agrees, and holds the other claims
against their published figures too (:mod:`halftruck.reports.semiactive`).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from halftruck_phys.parameters import ISO_CLASSES, MIN_STEPS_PER_LAG, PARAM_BY_NAME

from halftruck.core.errors import UsageError
from halftruck.core.settings import SEED_RANGE_TEXT, check_settings, seed_ok, setting
from halftruck.model.realizations import (POOL_POWER, against_exact, pooling, realizations,
                                          summarize, t_quantile)
from halftruck.model.road_spec import check_speed, parse_road
from halftruck.optim.ga import GASettings
from halftruck.records.serial import Record

#: The figures the comparison reports (their pooling from realizations.POOLING), in the
#: report's order: what the road sees first.
FIGURES = ("road_stress_f", "road_stress_r", "road_damage", "dlc_f", "dlc_r", "ride_rms_w",
           "travel_rms_f", "travel_rms_r", "liftoff_f", "liftoff_r", "damper_force_rms_f",
           "damper_force_rms_r")
#: The figures of the off-design map.
MAP_FIGURES = ("road_stress_f", "road_stress_r", "road_damage", "dlc_f", "dlc_r",
               "ride_rms_w", "travel_rms_f", "travel_rms_r")
#: Differential evolution's population and generations for the passive optimum: on the
#: default problem they find the optimum of the defaults (20, 200) to 4e-10 in road damage with
#: a sixth of the evaluations (5 s instead of 27 s, measured).
SEARCH_POPSIZE = 8
SEARCH_GENERATIONS = 60
#: The published figure the dynamic tyre force is held against: "about 20 % less", read as a
#: reduction between 15 % and 25 % (:func:`verdict`).
PUBLISHED_REDUCTION = 0.20
PUBLISHED_BAND = (0.15, 0.25)
#: A corner's gain counts as short when its DLC reduction is under this share of the design
#: point's on either axle (or its interval does not exclude no change): the gains are
#: re-optimised there (the worst first, at most ``reoptimize`` corners).
KEPT_SHARE = 0.8
#: The load cases of the map: name -> payload fraction (halftruck_phys.loading).
LOADS = {"laden": 1.0, "unladen": 0.0}


def _csv(text: str, what: str, parse, limit: int = 10) -> list:
    try:
        found = [parse(v.strip()) for v in text.split(",") if v.strip()]
    except (ValueError, KeyError):
        raise UsageError(f"--{what} {text!r}: comma-separated values, see --help") from None
    if not found or len(found) > limit or len(set(found)) != len(found):
        raise UsageError(f"--{what} {text!r}: 1 to {limit} distinct values")
    return found


@dataclass
class SemiActiveSettings:
    """The study's set-up. Each field's ``metadata["help"]`` is its command-line help."""

    road: str = setting("iso:C", "ISO 8608 road of the design and the judging (iso:A..iso:H)")
    s: float = setting(0.15, "static deflection limit of the passive design [m]")
    design_speed: float = setting(80.0, "speed the passive design and the gains are optimised "
                                  "at [km/h]")
    speeds: str = setting("60,80,100", "judging speeds [km/h], comma-separated")
    realizations: int = setting(32, "fresh ISO realisations every truck is judged on")
    population: int = setting(16, "GA designs per generation (gains)")
    generations: int = setting(12, "GA generations")
    seeds: str = setting("1,2,3", "GA seeds, comma-separated, at least 3 (the spread of the "
                         "gains); the first also seeds the passive optimum's search")
    lags: str = setting("0,5,10,15,20,30,50", "valve lags the chosen gains are judged at [ms], "
                        f"comma-separated, each in [0, 50]: 0 (no lag) or at least "
                        f"{MIN_STEPS_PER_LAG:g} solver steps ("
                        f"{MIN_STEPS_PER_LAG * PARAM_BY_NAME['solver_step'].default * 1e3:g} ms "
                        f"at the default solver_step of "
                        f"{PARAM_BY_NAME['solver_step'].default * 1e3:g} ms)")
    map_roads: str = setting("B,C,D,E", "ISO 8608 classes of the off-design map")
    map_speeds: str = setting("40,60,80,100", "speeds of the off-design map [km/h]")
    map_loads: str = setting("laden,unladen", "load cases of the off-design map (laden, unladen)")
    map_realizations: int = setting(16, "fresh realisations per corner of the map")
    reoptimize: int = setting(4, "corners of the map whose gains are re-optimised at most "
                              "(where the DLC gain is under 80 %% of the design point's, the "
                              "worst first)")

    def speed_list(self) -> list[float]:
        found = _csv(self.speeds, "speeds", float)
        for v in found:
            check_speed(v)
        return found

    def seed_list(self) -> list[int]:
        found = _csv(self.seeds, "seeds", int)
        if len(found) < 3 or not all(seed_ok(v) for v in found):
            raise UsageError(f"--seeds {self.seeds!r}: at least 3 distinct seeds, each "
                             f"{SEED_RANGE_TEXT}")
        return found

    def lag_list(self) -> list[float]:
        found = _csv(self.lags, "lags", float)
        if not all(0.0 <= v <= 50.0 for v in found):
            raise UsageError(f"--lags {self.lags!r}: each in [0, 50] ms")
        return found

    def map_road_list(self) -> list[str]:
        # A class (C) or the road it names (iso:C), as --road takes it.
        found = _csv(self.map_roads, "map-roads", lambda v: v.upper().removeprefix("ISO:"),
                     limit=8)
        for c in found:
            if c not in ISO_CLASSES or len(c) != 1:
                raise UsageError(f"--map-roads {self.map_roads!r}: iso:{c} is no ISO 8608 "
                                 f"road; classes A..H (C or iso:C), comma-separated")
        return found

    def map_speed_list(self) -> list[float]:
        found = _csv(self.map_speeds, "map-speeds", float)
        for v in found:
            check_speed(v, "--map-speeds")
        return found

    def map_load_list(self) -> list[str]:
        found = _csv(self.map_loads, "map-loads", str, limit=2)
        if not all(v in LOADS for v in found):
            raise UsageError(f"--map-loads {self.map_loads!r}: laden and/or unladen")
        return found

    def check(self) -> None:
        check_settings(self, "semiactive setting", lambda: [
            ("s", 0.0 < self.s <= 1.0, "in (0, 1] m"),
            ("realizations", 2 <= self.realizations <= 1024, "in [2, 1024]"),
            ("population", 4 <= self.population <= 1000, "in [4, 1000]"),
            ("generations", 1 <= self.generations <= 1000, "in [1, 1000]"),
            ("map_realizations", 2 <= self.map_realizations <= 1024, "in [2, 1024]"),
            ("reoptimize", 0 <= self.reoptimize <= 64, "in [0, 64]"),
        ])
        check_speed(self.design_speed)
        self.speed_list()
        self.seed_list()
        self.lag_list()
        self.map_road_list()
        self.map_speed_list()
        self.map_load_list()
        spec = parse_road(self.road)
        if spec.kind != "iso":
            raise UsageError(f"--road {self.road!r}: the comparison is on an ISO 8608 road "
                             f"(iso:A .. iso:H), where the passive optimum is exact")

    def ga(self, seed: int) -> GASettings:
        return GASettings(population=self.population, generations=self.generations,
                          seed=seed, refine=False, stall_generations=self.generations)


@dataclass
class SemiActiveResult(Record):
    """The study's record (JSON via :meth:`to_dict`); every number of the report is here."""

    settings: dict
    passive: dict
    semiactive: dict
    speeds: list = field(default_factory=list)
    published: dict = field(default_factory=dict)
    seeds: list = field(default_factory=list)
    fair: dict = field(default_factory=dict)
    lags: dict = field(default_factory=dict)
    map: list = field(default_factory=list)
    reoptimized: list = field(default_factory=list)
    failsafe: list = field(default_factory=list)
    active: dict = field(default_factory=dict)


def paired_change(a: list[float], b: list[float], kind: str) -> dict:
    """The relative change of the pooled figure of ``a`` (semi-active) from ``b`` (passive) on
    the same realisations, and its 95 % interval: a ratio estimate of the pooled powers
    (``kind`` as :func:`~halftruck.model.realizations.interval`), its variance by the delta
    method on the paired values, mapped back to the figure."""
    power = POOL_POWER[kind]
    pa = [v ** power for v in a]
    pb = [v ** power for v in b]
    k = len(pa)
    mean_b = math.fsum(pb) / k
    if mean_b == 0.0:
        return {"change": None, "ci95": None}
    ratio = math.fsum(pa) / k / mean_b
    residual = [x - ratio * y for x, y in zip(pa, pb)]
    se = math.sqrt(math.fsum(r * r for r in residual) / (k - 1) / k) / mean_b
    half = t_quantile(k - 1) * se

    def figure(r: float) -> float:
        return max(r, 0.0) ** (1.0 / power) - 1.0

    return {"change": figure(ratio), "ci95": [figure(ratio - half), figure(ratio + half)]}


class RunMemo:
    """The outcomes of the study's runs by their parameters and duration: the same truck on the
    same realisation is simulated once however many comparisons it is in (the design speed's
    row and the seeds' spread, the lag curve's default lag, a re-optimised corner's design
    gains). A run is deterministic, so its outcome is the same either way."""

    def __init__(self, executor):
        self.executor = executor
        self.outcomes: dict = {}

    def map_runs(self, runs: list[dict], duration: float) -> list:
        from halftruck_phys.parameters import defaults
        # Keyed by the full parameter set: a default given or left out is the same run.
        keys = [(json.dumps({**defaults(), **p}, sort_keys=True), duration) for p in runs]
        new = {key: p for key, p in zip(keys, runs) if key not in self.outcomes}
        for key, outcome in zip(new, self.executor.map_runs(list(new.values()), duration)):
            self.outcomes[key] = outcome
        return [self.outcomes[key] for key in keys]


def _judge(memo: RunMemo, designs: dict, base: dict, kmh: float, k: int, skip: int,
           figures: tuple, limits: tuple) -> dict:
    """Every design of ``designs`` (name -> parameters; ``passive`` the baseline) at one speed
    on the same ``k`` realisations (seeds after ``skip``): pooled figures with intervals, and
    each other design's paired change from passive. ``limits``: the dampers' ``(c_min,
    c_max)`` [N s/m], whose passive trucks the record is planned on."""
    from halftruck.model.record_plan import plan_over
    from halftruck.model.spectral import exact_figures
    speed = kmh / 3.6
    runs = {name: {**base, **params, "V": speed} for name, params in designs.items()}
    passive_like = [{**runs["passive"]}, *({**runs["passive"], "c_sf": c, "c_sr": c}
                                           for c in limits)]
    plan = plan_over(passive_like, k, twin=False)  # paired plain means, as published
    batch, slots = [], []
    for name, params in runs.items():
        for j, p in enumerate(realizations({**params, "lead_in": plan.lead_in_m}, k, skip)):
            batch.append(p)
            slots.append((name, j))
    outcomes = memo.map_runs(batch, plan.duration)
    per = {name: [None] * k for name in runs}
    for (name, j), outcome in zip(slots, outcomes):
        per[name][j] = outcome
    out = {"speed_kmh": kmh, "record": plan.to_dict(), "figures": {}, "change": {}}
    for name in runs:
        summary, error = summarize(per[name])
        if summary is None:
            raise UsageError(f"the {name} truck's run at {kmh:g} km/h failed: {error}")
        out["figures"][name] = {f: summary[f] for f in figures}
    out["exact_passive"] = against_exact(out["figures"]["passive"],
                                         exact_figures(runs["passive"]))
    for name in runs:
        if name == "passive":
            continue
        out["change"][name] = {
            f: paired_change([ind[f] for ind, _ in per[name]],
                             [ind[f] for ind, _ in per["passive"]], pooling(f))
            for f in figures}
    return out


def verdict(change: dict) -> str:
    """Whether a paired change of the dynamic tyre force (a DLC) agrees with "about 20 %
    less": its 95 % interval meets the reductions of :data:`PUBLISHED_BAND`."""
    if change["change"] is None:
        return "no figure (no dynamic load)"
    lo, hi = change["ci95"]
    least, most = PUBLISHED_BAND
    if lo <= -least and hi >= -most:
        return "agrees"
    if -least < lo and hi < 0.0:
        return "a smaller reduction"
    if hi < -most:
        return "a larger reduction"
    if lo > 0.0:
        return "an increase, not a reduction"
    return "no significant change"


def _ga(problem, executor, settings: SemiActiveSettings, seed: int, out_dir, tag: str, log):
    """The GA on ``problem`` from ``seed``: its best design (UsageError when none)."""
    from halftruck.studies.optimize import optimize
    ga = optimize(problem, executor, settings.ga(seed),
                  out_dir=None if out_dir is None else Path(out_dir) / "ga" / tag, log=log,
                  figure=False)
    best = ga.design
    if best is None or best.error:
        raise UsageError(f"the semi-active GA ({tag}) found no design: {ga.message}")
    return best, (ga.ga.evaluations if ga.ga is not None else None)


def _seed_runs(executor, settings, make_problem, seeds, out_dir, tag, log) -> list[dict]:
    """One GA per seed: gains, the in-sample objective and feasibility."""
    from halftruck.optim.semiactive_problem import GAINS
    out = []
    for seed in seeds:
        best, evaluations = _ga(make_problem(), executor, settings, seed, out_dir,
                                f"{tag}-seed{seed}", log)
        out.append({"seed": seed, "gains": dict(zip(GAINS, map(float, best.x))),
                    "road_damage_optimised": best.road_damage, "feasible": best.feasible,
                    "constraints": best.constraints, "evaluations": evaluations})
        log(f"{tag} seed {seed}: " + ", ".join(f"{k} {v:.4g}"
                                               for k, v in out[-1]["gains"].items()))
    return out


def _chosen(runs: list[dict]) -> dict:
    """The run whose optimised (in-sample) objective is least, feasible ones first."""
    return min(runs, key=lambda r: (not r["feasible"], r["road_damage_optimised"]))


def _dlc_gain_short(change: dict, design: dict) -> bool:
    """Whether a corner's semi-active DLC gain falls short: on either axle the paired interval
    does not exclude no change, or the reduction is under :data:`KEPT_SHARE` of the design
    point's."""
    for f in ("dlc_f", "dlc_r"):
        c, d = change[f], design[f]
        if c["change"] is None or c["ci95"][1] >= 0.0:
            return True
        if d["change"] is not None and d["change"] < 0 and c["change"] > KEPT_SHARE * d["change"]:
            return True
    return False


def _corner_base(base: dict, road_class: str, load: str) -> dict:
    return {**base, **parse_road(f"iso:{road_class}").params, "load": LOADS[load]}


def _active_limit(passive_params: dict, base: dict, semi_row: dict, fair_row: dict | None,
                  log) -> dict:
    """The active limit at the design point (see :mod:`halftruck.optim.active_limit`): its
    surface over force and travel budgets (multiples of the passive truck's; its row at 1 x
    the travel is the curve at the passive travel), and the points at the passive, semi-active and fair-travel trucks' own
    travel and force."""
    import numpy as np

    from halftruck.optim import active_limit as AL
    p = {**base, **passive_params}
    plant = AL.half_truck_plant(p)
    dampers = np.array([passive_params["c_sf"], passive_params["c_sr"]])
    passive = AL.passive_point(plant, p, dampers)
    travel = np.array(passive["travel"])
    force = np.array(passive["force"])
    # The surface: a curve over the force budgets at each travel budget (1 x: the passive's).
    surface = {t: AL.limit_curve(plant, p, [force * m for m in AL.FORCE_MULTIPLES],
                                 travel * t) for t in AL.TRAVEL_MULTIPLES}
    points = {"passive": AL.limit_point(plant, p, force, travel).to_dict()}
    trucks = {"semiactive": semi_row}
    if fair_row is not None:
        trucks["fair"] = fair_row
    simulated = {}
    for name, figs in trucks.items():
        t = np.array([figs[f"travel_rms_{a}"]["mean"] for a in "fr"])
        fo = np.array([figs[f"damper_force_rms_{a}"]["mean"] for a in "fr"])
        simulated[name] = {"travel": t.tolist(), "force": fo.tolist(),
                           "dlc": [figs[f"dlc_{a}"]["mean"] for a in "fr"]}
        points[name] = AL.limit_point(plant, p, fo, t).to_dict()
    log(f"active limit: {sum(map(len, surface.values())) + len(points)} LQR optima")
    return {"method": "H2/LQR full-state feedback without preview (Hrovat 1997)",
            "passive": passive, "simulated": simulated,
            "force_multiples": list(AL.FORCE_MULTIPLES),
            "travel_multiples": list(AL.TRAVEL_MULTIPLES),
            "surface": [[pt.to_dict() for pt in surface[t]] for t in AL.TRAVEL_MULTIPLES],
            "points": points}


def semiactive(executor, settings: SemiActiveSettings, base_params: dict, *,
               out_dir: Path | None = None, log=None) -> SemiActiveResult:
    """Run the study (see the module); the GAs checkpoint into ``out_dir/ga`` when given."""
    # Imported here: the command's --help and argument errors load no scipy or numba.
    from halftruck.optim.problem import DEFAULT_BOUNDS, SuspensionProblem
    from halftruck.optim.semiactive_problem import SemiActiveProblem
    from halftruck.optim.stationary import exact_optimum
    from halftruck.model.spectral import exact_figures
    from halftruck.standards.road_friendly import road_friendly_tests
    log = log or (lambda msg: None)
    settings.check()
    seeds = settings.seed_list()
    spec = parse_road(settings.road)
    base = {**base_params, **spec.params, "V": settings.design_speed / 3.6}
    passive_problem = SuspensionProblem("linear", spec.text, settings.s, base_params=base,
                                        realizations=1, length=1000.0)
    found = exact_optimum(passive_problem, seed=seeds[0], popsize=SEARCH_POPSIZE,
                          maxiter=SEARCH_GENERATIONS)
    passive = passive_problem.suspension_params(found["x"])
    exact = exact_figures({**base, **passive})
    log(f"passive optimum (exact, {spec.text}, s = {settings.s:g} m, "
        f"{settings.design_speed:g} km/h): k_sf {passive['k1']:.4g} N/m, k_sr "
        f"{passive['k3']:.4g} N/m, c_sf {passive['c_sf']:.4g}, c_sr {passive['c_sr']:.4g} N s/m")
    limits = DEFAULT_BOUNDS["linear"]["c_sf"]
    travel_rms = (exact["travel_rms_f"], exact["travel_rms_r"])

    def problem(at: dict = base, travel=None):
        return SemiActiveProblem(passive, limits, spec.text, settings.s, base_params=at,
                                 travel_rms=travel)

    free_runs = _seed_runs(executor, settings, problem, seeds, out_dir, "free", log)
    fair_runs = _seed_runs(executor, settings, lambda: problem(travel=travel_rms), seeds,
                           out_dir, "fair", log)
    skip = problem().realizations

    def controlled(gains: dict, **extra) -> dict:
        return {**passive, **gains, "damping": 2, "c_min": limits[0], "c_max": limits[1],
                **extra}

    chosen, fair = _chosen(free_runs), _chosen(fair_runs)
    gains, fair_gains = chosen["gains"], fair["gains"]
    # Each seed's gains, and the fair-travel ones, at the design point on the same fresh roads.
    spread = {"passive": {**passive, "damping": 0}}
    spread.update({f"free_seed{r['seed']}": controlled(r["gains"]) for r in free_runs})
    spread.update({f"fair_seed{r['seed']}": controlled(r["gains"]) for r in fair_runs})
    memo = RunMemo(executor)
    at_design = _judge(memo, spread, base, settings.design_speed, settings.realizations,
                       skip, FIGURES, limits)
    for r in free_runs:
        r["change"] = at_design["change"][f"free_seed{r['seed']}"]
        r["figures"] = at_design["figures"][f"free_seed{r['seed']}"]
    for r in fair_runs:
        r["change"] = at_design["change"][f"fair_seed{r['seed']}"]
        r["figures"] = at_design["figures"][f"fair_seed{r['seed']}"]
    log(f"judged {len(spread) - 1} gain sets at the design point")
    designs = {"passive": {**passive, "damping": 0}, "semiactive": controlled(gains),
               "fair": controlled(fair_gains)}
    rows = []
    for kmh in settings.speed_list():
        rows.append(_judge(memo, designs, base, kmh, settings.realizations, skip, FIGURES,
                           limits))
        log(f"judged at {kmh:g} km/h on {settings.realizations} fresh realisations")
    lag_designs = {"passive": {**passive, "damping": 0}}
    lag_designs.update({f"lag_{ms:g}": controlled(gains, damper_lag=ms / 1000.0)
                        for ms in settings.lag_list()})
    lag_row = _judge(memo, lag_designs, base, settings.design_speed, settings.realizations,
                     skip, FIGURES, limits)
    log(f"judged the chosen gains at {len(lag_designs) - 1} valve lags")
    design_row = at_design["change"][f"free_seed{chosen['seed']}"]
    corners = []
    for load in settings.map_load_list():
        for road_class in settings.map_road_list():
            at = _corner_base(base, road_class, load)
            for kmh in settings.map_speed_list():
                row = _judge(memo, {"passive": designs["passive"],
                                    "semiactive": designs["semiactive"]}, at, kmh,
                             settings.map_realizations, skip, MAP_FIGURES, limits)
                corners.append({"road": f"iso:{road_class}", "load": load, "speed_kmh": kmh,
                                "figures": row["figures"], "change": row["change"]["semiactive"],
                                "exact_passive": row["exact_passive"],
                                "short": _dlc_gain_short(row["change"]["semiactive"], design_row),
                                "published": {f: verdict(row["change"]["semiactive"][f])
                                              for f in ("dlc_f", "dlc_r")}})
        log(f"map: {load} done ({len(corners)} corners)")
    # One corner per load and speed, its worst class: the classes are the same realisations
    # scaled, and the law's coefficient is a ratio of velocities, so their GAs would repeat.
    def shortfall(c):
        return c["change"]["dlc_f"]["change"] + c["change"]["dlc_r"]["change"]

    worst: dict = {}
    for c in corners:
        key = (c["load"], c["speed_kmh"])
        if c["short"] and (key not in worst or shortfall(c) > shortfall(worst[key])):
            worst[key] = c
    short = sorted(worst.values(), key=shortfall, reverse=True)
    reopt = []
    for corner in short[:settings.reoptimize]:
        road_class = corner["road"].split(":")[1]
        at = {**_corner_base(base, road_class, corner["load"]), "V": corner["speed_kmh"] / 3.6}
        best, evaluations = _ga(problem(at), executor, settings, seeds[0], out_dir,
                                f"corner-{road_class}-{corner['speed_kmh']:g}-{corner['load']}",
                                log)
        new_gains = dict(zip(gains, map(float, best.x)))
        row = _judge(memo, {"passive": designs["passive"],
                            "semiactive": designs["semiactive"],
                            "reoptimized": controlled(new_gains)},
                     _corner_base(base, road_class, corner["load"]), corner["speed_kmh"],
                     settings.map_realizations, skip, MAP_FIGURES, limits)
        reopt.append({"road": corner["road"], "load": corner["load"],
                      "speed_kmh": corner["speed_kmh"], "gains": new_gains,
                      "evaluations": evaluations, "figures": row["figures"],
                      "change": row["change"]})
    failsafe = []
    stuck = {"stuck at c_min": {**passive, "damping": 0, "c_sf": limits[0], "c_sr": limits[0]},
             "stuck at c_max": {**passive, "damping": 0, "c_sf": limits[1], "c_sr": limits[1]},
             "working semi-active": controlled(gains), "passive": {**passive, "damping": 0}}
    annex_base = {k: v for k, v in base.items() if k not in ("road", "iso_class", "V")}
    for (name, params), res in zip(stuck.items(), road_friendly_tests(
            executor, [{**annex_base, **params} for params in stuck.values()])):
        failsafe.append({"truck": name, **res.verdict()})
    log("fail-safe: Annex II at c_min, c_max, working and passive")
    active = _active_limit(passive, base, at_design["figures"][f"free_seed{chosen['seed']}"],
                           at_design["figures"][f"fair_seed{fair['seed']}"], log)
    published = {}
    for row in rows:
        for f in ("dlc_f", "dlc_r"):
            published[f"{row['speed_kmh']:g} km/h {f}"] = verdict(row["change"]["semiactive"][f])
    return SemiActiveResult(
        settings=vars(settings) | {"limits": list(limits), "kept_share": KEPT_SHARE},
        passive={"params": passive, "road_damage_exact": found["road_damage"],
                 "exact": exact},
        semiactive={"gains": gains, "seed": chosen["seed"], "limits": list(limits),
                    "damper_lag": float(designs["semiactive"].get(
                        "damper_lag", PARAM_BY_NAME["damper_lag"].default)),
                    "road_damage_optimised": chosen["road_damage_optimised"],
                    "ga_evaluations": chosen["evaluations"],
                    "constraints": chosen["constraints"]},
        speeds=rows, published=published, seeds=free_runs,
        fair={"travel_rms_limit": list(travel_rms), "seed": fair["seed"], "gains": fair_gains,
              "runs": fair_runs},
        lags={"ms": settings.lag_list(), "row": lag_row}, map=corners, reoptimized=reopt,
        failsafe=failsafe, active=active)
