"""Independent realisations of a random road: each index as a mean with a 95 % confidence interval.

One realisation of a random road is one sample of a random variable: over 500 m a Table 4
truck's DLC scatters by 20-27 % from seed to seed (class C, 30-110 km/h), its road damage by
90 %. So every evaluation on a random road (``road = 3`` or ``4``) runs ``K`` realisations, seeds
``road_seed, road_seed + 1, ..., road_seed + K - 1`` (independent: a new seed draws new phases
for every line of the road), and pools each index by what it is (:data:`POOLING`, the one home
of that rule):

* **mean-type** (road damage, road stress, lift-off fraction: time means) pool as the mean of
  the realisations' values;
* **r.m.s.-type** (DLC, ride_rms, ride_rms_w, travel r.m.s.: standard deviations) pool as the
  square root of the mean of their squares. Variances pool, standard deviations do not: the
  mean of per-realisation standard deviations is biased low by Jensen's inequality, by a tenth
  of the squared relative scatter of the variances (10 % for a realisation of 500 m of the
  study's Table 3 truck);
* **dose-type** (VDV: the fourth root of an integral) pool as the fourth root of the mean of
  fourth powers, likewise;
* **maxima** (MTVV, max travel, crest factors) are a distribution, not a stationary figure:
  reported as the mean over the realisations, with the largest beside it.

**Control variates.** A run with the linear twin (FMU parameter ``twin``,
:mod:`halftruck_phys.twin`) also gives each figure of :data:`~halftruck_phys.twin.TWIN_OF` for
the design linearised about its equilibrium on the same road, whose stationary value is known
exactly on an ISO 8608 road (:func:`twin_expectations`, the reference's own linearisation by
the spectral method). The pooled figure is then estimated as (:func:`control_variate`)::

    theta = mean_k (v_k - beta (w_k - E[w]))

with ``v_k = x_k^p`` the design's and ``w_k = y_k^p`` the twin's pooled powers, ``E[w]`` the
twin's exact value to that power and ``beta`` the regression of ``v`` on ``w`` over the same
realisations (:data:`MIN_REGRESSION` of them or more; fewer: ``beta = 1``, the difference
estimator). Its 95 % interval is Student's on the residuals ``e_k`` with ``K - 2`` degrees of
freedom (``K - 1`` for ``beta = 1``), the interval of a regression's mean response at ``E[w]``
(its standard error ``s_e sqrt(1/K + (mean(w) - E[w])^2 / S_ww)``). The estimate is unbiased whatever the design (the twin
need only have a known mean; ``beta`` estimated on the same sample adds a bias of order
``1 / K`` of the residual variance, covered by the tested coverage), and its variance is that
of the residuals: ``1 - rho^2`` of the plain mean's for a twin that correlates at ``rho``. A
linear design whose tyres never left the road *is* its twin: its figure is the exact value
(``"exact": True``, the measured correction beside it). Figures without a twin (maxima, VDV,
lift-off) keep the plain estimate.

Each pooled figure is ``{"mean": x, "ci95": [lo, hi], "realizations": K, "pooled": kind}``
(``"largest"`` too for maxima; ``mean`` is the pooled estimate). The interval is Student's t
interval of the mean of the pooled powers ``v_k = x_k^p`` (``p`` = 1, 2, 4),
``m +- t s / sqrt(K)`` with ``t`` the 97.5 % quantile with ``K - 1`` degrees of freedom, mapped
through the monotone ``v -> v^(1/p)``: a transformed interval, whose coverage is that of the t
interval of the mean power (tested), intersected with ``[0, inf)``: every pooled figure is
non-negative, so that keeps the coverage. Two designs (or speeds) compared on the same seeds see the
same roads (common random numbers), so their difference is far less noisy than either figure; a
ranking is still stated only where the intervals separate (:func:`separated`).
"""

from __future__ import annotations

import functools
import math

from halftruck_phys.parameters import (DAMPING_PASSIVE, PARAM_BY_NAME, ROAD_ISO, ROAD_RANDOM,
                                       defaults)
from halftruck_phys.statics import has_air
from halftruck_phys.twin_names import TWIN_NAMES, TWIN_OF

_TWIN_SET = frozenset(TWIN_NAMES)

#: Realisations of an evaluation on a random road (see the module docstring).
DEFAULT_REALIZATIONS = 128
#: Realisations each design of an optimisation is simulated on (common random numbers: the
#: same seeds for every design, so that rankings see the same roads); the optimum is then
#: re-evaluated on :data:`DEFAULT_REALIZATIONS` fresh ones.
OPTIMIZE_REALIZATIONS = 8
#: Most realisations one evaluation takes.
MAX_REALIZATIONS = 4096
#: Roads that are random processes (realisations differ by seed).
RANDOM_ROADS = (ROAD_RANDOM, ROAD_ISO)

from halftruck.core.errors import HalftruckError


class RealizationError(HalftruckError, ValueError):
    """A realisation count out of range; the message names the flag."""


def is_random(params: dict) -> bool:
    """Whether the road of ``params`` is a random process."""
    return int(params.get("road", PARAM_BY_NAME["road"].default)) in RANDOM_ROADS


def check_count(k: int, flag: str = "--realizations") -> int:
    """``k`` when it is a realisation count in [1, :data:`MAX_REALIZATIONS`]."""
    if isinstance(k, bool) or not isinstance(k, int) or not 1 <= k <= MAX_REALIZATIONS:
        raise RealizationError(f"{flag} {k!r} must be an integer in [1, {MAX_REALIZATIONS}]")
    return k


def seeds(params: dict, k: int, skip: int = 0) -> list[int]:
    """Road seeds of ``k`` realisations from ``road_seed + skip`` on (``skip = k``: fresh ones
    after the first ``k``); one seed, unchanged, for a deterministic road."""
    first = int(params.get("road_seed", PARAM_BY_NAME["road_seed"].default)) + skip
    if not is_random(params):
        return [int(params.get("road_seed", PARAM_BY_NAME["road_seed"].default))]
    top = PARAM_BY_NAME["road_seed"].upper
    if first + k - 1 > top:
        raise RealizationError(f"road_seed {first} and {k} realisations need seeds up to "
                               f"{first + k - 1}, past the largest, {int(top)}; lower road_seed "
                               f"to at most {int(top) - k + 1 - skip}")
    return list(range(first, first + k))


def realizations(params: dict, k: int, skip: int = 0) -> list[dict]:
    """``params`` once per realisation (:func:`seeds`)."""
    return [{**params, "road_seed": seed} for seed in seeds(params, k, skip)]


#: How each index pools over realisations (see the module docstring): ``mean``, ``rms``,
#: ``dose`` or ``max``. An index not named here (the Annex II figures) pools as a mean.
POOLING = {
    "road_damage": "mean", "road_stress_f": "mean", "road_stress_r": "mean",
    "liftoff_f": "mean", "liftoff_r": "mean",
    "dlc_f": "rms", "dlc_r": "rms", "ride_rms": "rms", "ride_rms_w": "rms",
    "travel_rms_f": "rms", "travel_rms_r": "rms",
    "vdv": "dose", "vdv_w": "dose",
    "mtvv": "max", "max_defl_f": "max", "max_defl_r": "max", "crest_factor": "max",
    "crest_factor_w": "max",
}
#: The power each kind pools: the mean of ``x^p``, its ``1/p``-th power the estimate.
POOL_POWER = {"mean": 1, "rms": 2, "dose": 4, "max": 1}


def pooling(name: str) -> str:
    """How index ``name`` pools (:data:`POOLING`; a mean when not listed)."""
    return POOLING.get(name, "mean")


@functools.lru_cache(maxsize=None)
def t_quantile(dof: int) -> float:
    """Student's t 97.5 % quantile with ``dof`` degrees of freedom."""
    from scipy.stats import t

    return float(t.ppf(0.975, dof))


def interval(values: list[float], kind: str = "mean", signed: bool = False) -> dict:
    """The pooled estimate of independent ``values`` with its 95 % confidence interval
    (``kind``: :data:`POOL_POWER`'s; see the module docstring), intersected with ``[0, inf)``
    unless the figure is ``signed`` (every pooled index is non-negative); one value gives no
    interval (``ci95`` None)."""
    k = len(values)
    power = POOL_POWER[kind]
    powers = values if power == 1 else [v ** power for v in values]
    mean = math.fsum(powers) / k
    out = {"mean": _root(mean, power), "ci95": None, "realizations": k, "pooled": kind}
    if kind == "max":
        out["largest"] = max(values)
    if k < 2:
        return out
    var = math.fsum((v - mean) ** 2 for v in powers) / (k - 1)
    half = t_quantile(k - 1) * math.sqrt(var / k)
    low, high = _root(mean - half, power), _root(mean + half, power)
    out["ci95"] = [low, high] if signed else _nonnegative(low, high)
    return out


def _nonnegative(low: float, high: float) -> list[float]:
    """``[low, high]`` intersected with ``[0, inf)``: every pooled figure (an index of
    :data:`POOLING`: a mean of non-negative values, an r.m.s., a dose, a maximum of a
    magnitude) is >= 0, so the intersection holds the true value whenever the interval does
    (its coverage is kept), and a t interval at few realisations (K = 2: t = 12.7) no longer
    reaches below zero."""
    return [max(low, 0.0), max(high, 0.0)]


def _root(v: float, power: int) -> float:
    """``v^(1/power)``; a lower interval end below 0 of a power of a positive figure is 0."""
    if power == 1:
        return v
    return max(v, 0.0) ** (1.0 / power)


#: Realisations from which ``beta`` is regressed (fewer: ``beta = 1``).
MIN_REGRESSION = 6


def control_variate(values: list[float], twins: list[float], expected: float,
                    kind: str = "mean") -> dict:
    """The pooled estimate of ``values`` with the twin's ``twins`` (same realisations) as
    control variate, ``expected`` the twin's exact stationary figure (see the module
    docstring): :func:`interval`'s record with ``"estimator": "control variate"``, ``beta``,
    ``"plain"`` (the plain estimate and interval) and ``variance_reduction`` (the plain mean's
    variance over the estimate's; inf for residuals that are all equal)."""
    k = len(values)
    power = POOL_POWER[kind]
    v = values if power == 1 else [x ** power for x in values]
    w = twins if power == 1 else [y ** power for y in twins]
    e_w = expected ** power
    plain = interval(values, kind)
    mean_v, mean_w = math.fsum(v) / k, math.fsum(w) / k
    s_ww = math.fsum((y - mean_w) ** 2 for y in w)
    if k >= MIN_REGRESSION:
        cov = math.fsum((x - mean_v) * (y - mean_w) for x, y in zip(v, w))
        beta, dof = (cov / s_ww if s_ww > 0 else 0.0), k - 2
    else:
        beta, dof = 1.0, k - 1
    resid = [x - beta * (y - e_w) for x, y in zip(v, w)]
    mean = math.fsum(resid) / k
    out = {"mean": _root(mean, power), "ci95": None, "realizations": k, "pooled": kind,
           "estimator": "control variate", "beta": beta,
           "plain": {"mean": plain["mean"], "ci95": plain["ci95"]}}
    if k < 2 or dof < 1:
        return out
    var_e = math.fsum((e - mean) ** 2 for e in resid) / dof
    # With beta regressed, the estimate is the regression line's value at E[w]: its variance
    # is var_e (1/K + (mean(w) - E[w])^2 / S_ww), the interval of a mean response.
    spread = 1.0 / k
    if dof == k - 2 and s_ww > 0:
        spread += (mean_w - e_w) ** 2 / s_ww
    half = t_quantile(dof) * math.sqrt(var_e * spread)
    out["ci95"] = _nonnegative(_root(mean - half, power), _root(mean + half, power))
    var_v = math.fsum((x - mean_v) ** 2 for x in v) / (k - 1)
    out["variance_reduction"] = var_v / var_e if var_e > 0 else math.inf
    return out


def is_linear(params: dict) -> bool:
    """Whether the design of ``params`` is its own linear twin wherever its tyres stay on the
    road: linear springs and passive dampers."""
    p = {**defaults(), **params}
    return (p["k2"] == 0.0 and p["k4"] == 0.0 and int(p["damping"]) == DAMPING_PASSIVE
            and not has_air(p))


#: Frequency points per decade of a twin's expectation, times its least damping ratio: its
#: sharpest resonance's half-power band (2 zeta / ln 10 decades) then spans about 14 points,
#: and the figures agree with the default 2000 per decade's to 1e-5 (tested), at a third of
#: the cost for a well-damped design (at least 400 per decade, at most the default's).
POINTS_PER_DAMPING = 16.0


#: How far a twin's exact figure may lie from the default grid's (see POINTS_PER_DAMPING).
EXACT_TOLERANCE = 1e-5


@functools.lru_cache(maxsize=256)
def _expectations(items: tuple) -> dict | None:
    from halftruck.model.spectral import (POINTS_PER_DECADE, SpectralError, linearised_figures,
                                          linearised_model, modes)

    p = dict(items)
    try:
        model = linearised_model(p)
        zeta = min(z for _, z, _ in modes(model))
        points = int(min(POINTS_PER_DECADE, max(400, math.ceil(POINTS_PER_DAMPING / zeta))))
        return dict(linearised_figures(p, points, model).figures)
    except (SpectralError, ValueError, ArithmeticError, RuntimeError):
        return None


def twin_expectations(params: dict) -> dict | None:
    """The exact stationary figures of the linear twin of ``params`` on its ISO 8608 road (the
    reference's tangent linearisation, :func:`~halftruck.model.spectral.linearised_figures`),
    or None where there are none (another road, a mode that does not decay)."""
    # The twin's dampers are c_sf, c_sr whatever sets the truck's: a semi-active truck's twin
    # is the passive one (the reference of damping = 2 would leave them out).
    p = {**defaults(), **params, "damping": DAMPING_PASSIVE}
    if int(p["road"]) != ROAD_ISO:
        return None
    p.pop("road_seed", None)  # every realisation's twin has the same expectation
    return _expectations(tuple(sorted(p.items())))


#: Prefix of the twin's exact figures a worker attaches to a run's indices.
EXACT_PREFIX = "twin_exact_"


def with_twin_expectations(indices: dict, params: dict) -> dict:
    """``indices`` with the twin's exact stationary figures of ``params`` beside them (as
    ``twin_exact_<name>``; none where there are none)."""
    found = twin_expectations(params)
    if not found:
        return indices
    return {**indices, **{EXACT_PREFIX + name: float(found[name]) for name in TWIN_OF
                          if name in found}}


def summarize(outcomes: list, params: dict | None = None) -> tuple[dict | None, str]:
    """Per index, :func:`interval` (pooled by :func:`pooling`) over the realisations'
    ``(indices, error)`` outcomes; the first error instead when one failed (a figure over the
    runs that happened to succeed would be biased).

    With ``params`` (the runs' parameters but the seed) and outcomes that carry the linear
    twin's figures, every figure with a twin is the :func:`control_variate` estimate (the
    exact value for a linear design whose tyres stayed on the road, see the module). The
    twin's own figures are not listed.
    """
    for indices, error in outcomes:
        if error or indices is None:
            return None, error or "no result"
    first = outcomes[0][0]
    names = [n for n in first if n not in _TWIN_SET and not n.startswith(EXACT_PREFIX)]
    expected = None
    if params is not None and TWIN_NAMES[0] in first:
        attached = {n[len(EXACT_PREFIX):]: v for n, v in first.items()
                    if n.startswith(EXACT_PREFIX)}
        expected = attached or twin_expectations(params)
    out = {}
    for name in names:
        values = [ind[name] for ind, _ in outcomes]
        twin = TWIN_OF.get(name)
        if expected is None or twin is None or name not in expected:
            out[name] = interval(values, pooling(name))
            continue
        out[name] = control_variate(values, [ind[twin] for ind, _ in outcomes],
                                    float(expected[name]), pooling(name))
    if expected is not None and is_linear(params) and _stayed_on_the_road(params, outcomes):
        for name in names:
            if out[name].get("estimator") == "control variate":
                exact = float(expected[name])
                found = out[name]
                found.update({"mean": exact, "ci95": [exact, exact], "exact": True,
                              "correction": found["mean"] / exact - 1.0 if exact else 0.0})
    return out, ""


def _stayed_on_the_road(params: dict, outcomes: list) -> bool:
    """Whether no tyre left the road in any of the outcomes (paper mode's linear tyre never
    does: it pulls instead, linearly)."""
    if not {**defaults(), **params}["gravity"]:
        return True
    return all(ind.get("liftoff_f", 0.0) == 0.0 and ind.get("liftoff_r", 0.0) == 0.0
               for ind, _ in outcomes)


def inside(x: dict, value: float) -> bool:
    """Whether ``value`` lies in the interval of the pooled figure ``x`` (its estimate equals
    it when it has no interval)."""
    if x.get("exact"):  # the twin's exact value, on its own grid: the default grid's to 1e-5
        return abs(x["mean"] - value) <= EXACT_TOLERANCE * abs(value)
    ci = x.get("ci95")
    if ci is None:
        return x["mean"] == value
    return ci[0] <= value <= ci[1]


def against_exact(summary: dict, exact: dict | None) -> dict:
    """The pooled figures of ``summary`` beside their exact stationary values ``exact`` (name
    -> value, e.g. :attr:`SpectralResult.figures`): name -> ``{"exact", "relative" (estimate
    over exact - 1), "inside" (the interval contains it)}`` for every figure both have. Maxima
    have no exact stationary value and are left out."""
    if not summary or not exact:
        return {}
    out = {}
    for name, x in summary.items():
        if name not in exact or pooling(name) == "max":
            continue
        value = float(exact[name])
        out[name] = {"exact": value,
                     "relative": x["mean"] / value - 1.0 if value else math.nan,
                     "inside": inside(x, value)}
    return out


def excluded(comparison: dict) -> list[str]:
    """Names of an :func:`against_exact` comparison whose interval excludes the exact value."""
    return [name for name, c in comparison.items() if not c["inside"]]


def means(summary: dict) -> dict:
    """The means of a :func:`summarize` result, as a plain indices dict."""
    return {name: s["mean"] for name, s in summary.items()}


def estimator_sentence(summary: dict | None) -> str:
    """How the pooled figures of ``summary`` were estimated, in one sentence (empty for plain
    means): the exact values of a design that is its own twin, or control variates with the
    variance reduction they achieved."""
    if not summary:
        return ""
    found = [x for x in summary.values() if x.get("estimator") == "control variate"]
    if not found:
        return ""
    if all(x.get("exact") for x in found):
        worst = max(abs(x["correction"]) for x in found)
        return (f"The design is linear and no tyre left the road: it is its own linear twin, so "
                f"its stationary figures are the exact ones (the simulated runs differ from the "
                f"twin's by at most {100 * worst:.2g} %, the twin's sampling).")
    reductions = sorted(x["variance_reduction"] for x in found if "variance_reduction" in x)
    if not reductions:
        return ("Figures with a linear twin are control-variate estimates (twin's exact value "
                "plus the pooled correction).")
    middle = reductions[len(reductions) // 2]
    return (f"Figures with a linear twin are control-variate estimates (the twin's exact value "
            f"plus the pooled correction, `docs/model.md`): their variance is "
            f"{_times(middle)} than plain means' (median over the figures; "
            f"{_times(reductions[0])} to {_times(reductions[-1])}).")


def _times(reduction: float) -> str:
    """A variance ratio (plain over estimate) in words: ``3 times less`` where the control
    variate reduced the variance, ``1.77 times more`` where it raised it (a ratio under 1)."""
    if reduction >= 1.0:
        return f"{reduction:.3g} times less"
    return f"{1.0 / reduction:.3g} times more" if reduction > 0 else "infinitely more"


def plus_minus(x: dict, fmt: str = ".4g", scale: float = 1.0, half_fmt: str = ".2g") -> str:
    """``mean ± half-width`` of an :func:`interval` (divided by ``scale``); the mean alone
    without an interval, and marked ``(exact)`` when it is the exact value."""
    mean = format(x["mean"] / scale, fmt)
    if x.get("exact"):
        return f"{mean} (exact)"
    if x.get("ci95") is None:
        return mean
    return f"{mean} ± {format(0.5 * (x['ci95'][1] - x['ci95'][0]) / scale, half_fmt)}"


def separated(a: dict, b: dict) -> bool:
    """Whether two intervals do not overlap (a difference that is significant at 95 %)."""
    if not a.get("ci95") or not b.get("ci95"):
        return a["mean"] != b["mean"]
    return a["ci95"][1] < b["ci95"][0] or b["ci95"][1] < a["ci95"][0]


def map_runs_by_stop(executor, jobs: list[tuple[dict, float]]) -> list:
    """``executor.map_runs`` of ``(params, stop_time)`` jobs, one batch per stop time (in the
    order the stop times first appear); outcomes in the jobs' order."""
    groups: dict = {}
    for k, (_, stop) in enumerate(jobs):
        groups.setdefault(stop, []).append(k)
    outcomes = [None] * len(jobs)
    for stop, ks in groups.items():
        for k, outcome in zip(ks, executor.map_runs([jobs[k][0] for k in ks], stop)):
            outcomes[k] = outcome
    return outcomes


def run_realizations(executor, runs: list[dict], stop_time: float, k: int,
                     skip: int = 0) -> list:
    """Each of ``runs`` over ``k`` realisations (seeds from ``road_seed + skip``) in one batch:
    a list of :func:`summarize` results ``(summary or None, error)``, one per run (a
    deterministic road: one realisation, its interval None)."""
    per_run = [realizations(params, k, skip) for params in runs]
    # Realisation-major order: consecutive runs share a road (the same seed), so a worker
    # synthesises each realisation once and reuses it, and its step plan, for every run of the
    # batch instead of once per run (the runs are independent: the order changes no number).
    order = sorted(((j, i) for i, reps in enumerate(per_run) for j in range(len(reps))))
    outcomes = executor.map_runs([per_run[i][j] for j, i in order], stop_time)
    placed = [[None] * len(reps) for reps in per_run]
    for (j, i), outcome in zip(order, outcomes):
        placed[i][j] = outcome
    return [summarize(found, params) for found, params in zip(placed, runs)]
