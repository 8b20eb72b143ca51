"""``halftruck semiactive``: the controlled truck against the best passive one, honestly.

1. **The passive baseline** is the best linear passive design of the static-deflection limit
   ``s`` on the ISO road at the design speed: the exact stationary optimum
   (:func:`~halftruck.optim.stationary.exact_optimum`, no simulation, no noise).
2. **The semi-active truck** keeps that design's springs (the same static deflection) and gets
   semi-active dampers whose coefficients stay within the passive problem's own damper bounds
   (``[c_min, c_max]``: it can do at any instant what some passive design of the box does). Its
   four gains (sky-hook and ground-hook, per axle) are optimised by the project's GA on the
   same objective, road damage, over common realisations
   (:class:`~halftruck.optim.semiactive_problem.SemiActiveProblem`).
3. **Judging**: both trucks drive the same fresh ISO realisations (none the GA saw) at every
   judging speed, after one lead-in and over one record planned for both. Each figure (road
   stress, DLC, weighted acceleration a_w, suspension travel, lift-off, road damage) is pooled
   with its 95 % interval (:mod:`halftruck.model.realizations`), and its change from passive is
   a paired ratio estimate with its own 95 % interval (the common roads cancel most of the
   noise).

Published work (Valasek et al. 1997, *Vehicle System Dynamics* 27, 289-303; heavy-vehicle
simulations) reports up to about 20 % lower dynamic tyre forces with ground-hook control; the
report says, from this run's numbers, whether this model agrees.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from halftruck.core.errors import UsageError
from halftruck.core.settings import SEED_RANGE_TEXT, check_settings, seed_ok, setting
from halftruck.model.realizations import (POOL_POWER, against_exact, pooling, realizations,
                                          summarize, t_quantile)
from halftruck.model.road_spec import check_speed, parse_road
from halftruck.optim.ga import GASettings
from halftruck.records.serial import Record

#: The figures the comparison reports (their pooling from realizations.POOLING).
FIGURES = ("road_stress_f", "road_stress_r", "dlc_f", "dlc_r", "ride_rms_w", "travel_rms_f",
           "travel_rms_r", "liftoff_f", "liftoff_r", "road_damage")
#: Differential evolution's population and generations for the passive optimum: on the
#: default problem they find the optimum of the defaults (20, 200) to 4e-10 in road damage with
#: a sixth of the evaluations (5 s instead of 27 s, measured).
SEARCH_POPSIZE = 8
SEARCH_GENERATIONS = 60
#: The published figure the dynamic tyre force is held against: "about 20 % less", read as a
#: reduction between 15 % and 25 % (:func:`verdict`).
PUBLISHED_REDUCTION = 0.20
PUBLISHED_BAND = (0.15, 0.25)


@dataclass
class SemiActiveSettings:
    """The study's set-up. Each field's ``metadata["help"]`` is its command-line help."""

    road: str = setting("iso:C", "ISO 8608 road of the design and the judging (iso:A..iso:H)")
    s: float = setting(0.15, "static deflection limit of the passive design [m]")
    design_speed: float = setting(80.0, "speed the passive design and the gains are optimised "
                                  "at [km/h]")
    speeds: str = setting("60,80,100", "judging speeds [km/h], comma-separated")
    realizations: int = setting(32, "fresh ISO realisations both trucks are judged on")
    population: int = setting(16, "GA designs per generation (gains)")
    generations: int = setting(12, "GA generations")
    seed: int = setting(1, "seed of the GA and of the optimum's search")

    def speed_list(self) -> list[float]:
        try:
            found = [float(v) for v in self.speeds.split(",") if v.strip()]
        except ValueError:
            raise UsageError(f"--speeds {self.speeds!r}: comma-separated speeds in km/h") from None
        if not found or len(found) > 10:
            raise UsageError(f"--speeds {self.speeds!r}: 1 to 10 speeds in km/h")
        for v in found:
            check_speed(v)
        return found

    def check(self) -> None:
        check_settings(self, "semiactive setting", lambda: [
            ("s", 0.0 < self.s <= 1.0, "in (0, 1] m"),
            ("realizations", 2 <= self.realizations <= 1024, "in [2, 1024]"),
            ("population", 4 <= self.population <= 1000, "in [4, 1000]"),
            ("generations", 1 <= self.generations <= 1000, "in [1, 1000]"),
            ("seed", seed_ok(self.seed), SEED_RANGE_TEXT),
        ])
        check_speed(self.design_speed)
        self.speed_list()
        spec = parse_road(self.road)
        if spec.kind != "iso":
            raise UsageError(f"--road {self.road!r}: the comparison is on an ISO 8608 road "
                             f"(iso:A .. iso:H), where the passive optimum is exact")

    def ga(self) -> GASettings:
        return GASettings(population=self.population, generations=self.generations,
                          seed=self.seed, refine=False, stall_generations=self.generations)


@dataclass
class SemiActiveResult(Record):
    """The comparison's record (JSON via :meth:`to_dict`)."""

    settings: dict
    passive: dict
    semiactive: dict
    speeds: list = field(default_factory=list)
    published: dict = field(default_factory=dict)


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


def _judge(executor, designs: dict, base: dict, kmh: float, k: int, skip: int) -> dict:
    """Both designs at one speed on the same ``k`` realisations (seeds after ``skip``)."""
    from halftruck.model.record_plan import plan_over
    from halftruck.model.spectral import exact_figures
    speed = kmh / 3.6
    runs = {name: {**base, **params, "V": speed} for name, params in designs.items()}
    passive_like = [{**runs["passive"]}, *({**runs["passive"], "c_sf": c, "c_sr": c}
                                           for c in (runs["semiactive"]["c_min"],
                                                     runs["semiactive"]["c_max"]))]
    plan = plan_over(passive_like, k, twin=False)  # paired plain means, as published
    batch, slots = [], []
    for name, params in runs.items():
        for j, p in enumerate(realizations({**params, "lead_in": plan.lead_in_m}, k, skip)):
            batch.append(p)
            slots.append((name, j))
    outcomes = executor.map_runs(batch, plan.duration)
    per = {name: [None] * k for name in runs}
    for (name, j), outcome in zip(slots, outcomes):
        per[name][j] = outcome
    out = {"speed_kmh": kmh, "record": plan.to_dict(), "figures": {}, "change": {}}
    for name in runs:
        summary, error = summarize(per[name])
        if summary is None:
            raise UsageError(f"the {name} truck's run at {kmh:g} km/h failed: {error}")
        out["figures"][name] = {f: summary[f] for f in FIGURES}
    out["exact_passive"] = against_exact(out["figures"]["passive"],
                                         exact_figures(runs["passive"]))
    for f in FIGURES:
        a = [ind[f] for ind, _ in per["semiactive"]]
        b = [ind[f] for ind, _ in per["passive"]]
        out["change"][f] = paired_change(a, b, pooling(f))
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


def semiactive(executor, settings: SemiActiveSettings, base_params: dict, *,
               out_dir: Path | None = None, log=None) -> SemiActiveResult:
    """Run the study (see the module); the GA checkpoints into ``out_dir/ga`` when given."""
    # Imported here: the command's --help and argument errors load no scipy or numba.
    from halftruck.optim.problem import DEFAULT_BOUNDS, SuspensionProblem
    from halftruck.optim.semiactive_problem import GAINS, SemiActiveProblem
    from halftruck.optim.stationary import exact_optimum
    from halftruck.studies.optimize import optimize
    log = log or (lambda msg: None)
    settings.check()
    spec = parse_road(settings.road)
    base = {**base_params, **spec.params, "V": settings.design_speed / 3.6}
    passive_problem = SuspensionProblem("linear", spec.text, settings.s, base_params=base,
                                        realizations=1, length=1000.0)
    found = exact_optimum(passive_problem, seed=settings.seed, popsize=SEARCH_POPSIZE,
                          maxiter=SEARCH_GENERATIONS)
    passive = passive_problem.suspension_params(found["x"])
    log(f"passive optimum (exact, {spec.text}, s = {settings.s:g} m, "
        f"{settings.design_speed:g} km/h): k_sf {passive['k1']:.4g} N/m, k_sr "
        f"{passive['k3']:.4g} N/m, c_sf {passive['c_sf']:.4g}, c_sr {passive['c_sr']:.4g} N s/m")
    limits = DEFAULT_BOUNDS["linear"]["c_sf"]
    problem = SemiActiveProblem(passive, limits, spec.text, settings.s, base_params=base)
    ga = optimize(problem, executor, settings.ga(),
                  out_dir=None if out_dir is None else Path(out_dir) / "ga", log=log,
                  figure=False)
    best = ga.design
    if best is None or best.error:
        raise UsageError(f"the semi-active GA found no design: {ga.message}")
    gains = dict(zip(GAINS, best.x))
    log("semi-active gains: " + ", ".join(f"{k} {v:.4g}" for k, v in gains.items()))
    designs = {"passive": {**passive, "damping": 0},
               "semiactive": {**passive, **gains, "damping": 2, "c_min": limits[0],
                              "c_max": limits[1]}}
    rows = []
    for kmh in settings.speed_list():
        rows.append(_judge(executor, designs, base, kmh, settings.realizations,
                           skip=problem.realizations))
        log(f"judged at {kmh:g} km/h on {settings.realizations} fresh realisations")
    published = {}
    for row in rows:
        for f in ("dlc_f", "dlc_r"):
            published[f"{row['speed_kmh']:g} km/h {f}"] = verdict(row["change"][f])
    return SemiActiveResult(
        settings=vars(settings) | {"limits": list(limits)},
        passive={"params": passive, "road_damage_exact": found["road_damage"]},
        semiactive={"gains": gains, "limits": list(limits),
                    "road_damage_optimised": best.road_damage,
                    "ga_evaluations": ga.ga.evaluations if ga.ga is not None else None,
                    "constraints": best.constraints},
        speeds=rows, published=published)
