"""Global sensitivity of road damage, DLC and weighted comfort (SALib: Sobol and Morris).

What varies (a *factor*) and over which range:

* any real FMU parameter by its name, in SI (``k1`` .. ``k4``, ``c_sf``, ``c_sr``, ``m_s``, ``V``,
  ``k_tf``, ``k_tr``, ...), uniformly between two values;
* ``iso_class``: the ISO 8608 road class as a real number c (2 = B, 3 = C, 4 = D), the road's
  Gd(n0) = 16e-6 * 4^(c - 1) m^3 (the geometric interpolation of ISO 8608 Table 1 that its
  classes sample): only on an ISO road, whose random phases (seed) stay fixed.

Default ranges (:data:`DEFAULT_RANGES`) are factors of the design's own value: suspension
springs and dampers x 0.5 .. 1.5, sprung mass (the load) x 0.75 .. 1.25, speed x 0.75 .. 1.25
(60 .. 100 km/h at 80 km/h), tyre stiffness x 0.7 .. 1.3, and on an ISO road its class
+-1 (B .. D at class C); an air axle's bellows area, volume, reservoir and pipe x 0.8 .. 1.2
in place of its steel springs. A factor whose design value is 0 (k2, k4 of a linear
suspension) is left out. A TOML file replaces them: a ``[ranges]`` table of ``name = [low, high]`` in SI
(only the names it lists vary).

Every run lasts the same time (``length`` of road at the design's speed): all outputs are time
means or ratios, so a run at another speed is judged over the same time, not the same road. On a
random road every run first drives the same lead-in time (:func:`lead_in_time`: four decay times
of the slowest design the ranges' corners give, linearised), so that no sample is judged on a
response still building up from rest.

On a random road every sample is simulated on the same ``K`` realisations (common random
numbers: seeds ``road_seed`` .. ``road_seed + K - 1``) and its output is their mean, so the
indices describe the mean response. What is left of the realisations' scatter in those means is
reported as the **noise share**: the mean within-sample variance over ``K`` against the variance
of the sample means (a share near 0 means the indices are the factors', not the road's). The
design itself is judged on :data:`~halftruck.model.realizations.DEFAULT_REALIZATIONS` realisations,
each output pooled with its 95 % interval, beside its exact stationary value for a linear design
on an ISO road.

Methods: **Sobol** (Saltelli's scheme on a scrambled Sobol' sequence, first- and total-order
indices with bootstrap confidence intervals) with a convergence check: the base sample of 2N
starts with the base sample of N, so the indices at N come from the first half of the same runs;
**Morris** elementary effects (mu*, sigma, bootstrap interval of mu*) as a cheap screen.
"""

from __future__ import annotations

from pathlib import Path

from halftruck.core.errors import UsageError
from halftruck.core.settings import check_seed
from halftruck.model.param_files import read_toml
from halftruck.model.road_spec import check_covers
from halftruck.studies.simulate import MAX_DURATION

from halftruck.core.errors import HalftruckError

import itertools
import math
import time

import numpy as np
from halftruck_phys.parameters import PARAM_BY_NAME, ROAD_ISO, SUSPENSION_NAMES, defaults

from halftruck.model.realizations import DEFAULT_REALIZATIONS, interval, is_random, realizations
from halftruck.optim.objectives import OBJECTIVES
from halftruck.records.sensitivity import (BOOTSTRAP, DEFAULT_OUTPUTS, METHODS, MORRIS_LEVELS,
                                           SENSITIVITY_REALIZATIONS, SensitivityResult)

#: name -> (low factor, high factor) of the design's value; ``iso_class`` -> (-1, +1) classes.
DEFAULT_RANGES = {**{n: (0.5, 1.5) for n in SUSPENSION_NAMES},
                  "m_s": (0.75, 1.25), "V": (0.75, 1.25), "k_tf": (0.7, 1.3),
                  "k_tr": (0.7, 1.3), "iso_class": (-1.0, 1.0)}
#: Runs per executor call: a progress line each, and a safe point for Ctrl-C between them.
BATCH = 512


class SensitivityError(HalftruckError, ValueError):
    """A sensitivity study that cannot run as asked; the message names the field."""


def gd_of_class(c: float) -> float:
    """Gd(n0) [m^3] of a real-valued ISO 8608 class c (1 = A): 16e-6 * 4^(c - 1)."""
    return 16e-6 * 4.0 ** (c - 1.0)


#: An air axle's factors in place of its steel springs' (x0.8..1.2: wider, the pipe's flow can
#: leave what the integrator follows, and the pressure its limit).
AIR_RANGES = {"air_area": (0.8, 1.2), "air_volume": (0.8, 1.2), "air_reservoir": (0.8, 1.2),
              "air_pipe_diameter": (0.8, 1.2)}
_STEEL_OF = {"f": ("k1", "k2"), "r": ("k3", "k4")}


def default_ranges(params: dict) -> dict:
    """The :data:`DEFAULT_RANGES` of a design (every FMU parameter, SI) as name -> (lo, hi);
    an air axle's :data:`AIR_RANGES` in place of its steel springs' (which it does not use)."""
    from halftruck_phys.statics import is_air

    table = dict(DEFAULT_RANGES)
    for axle, steel in _STEEL_OF.items():
        if is_air(params, axle):
            for name in steel:
                table.pop(name, None)
            if float(params.get(f"air_reservoir_{axle}", 0.0)) == 0.0:
                table.update({f"{k}_{axle}": v for k, v in AIR_RANGES.items()
                              if k in ("air_area", "air_volume")})
            else:
                table.update({f"{k}_{axle}": v for k, v in AIR_RANGES.items()})
    out = {}
    for name, (a, b) in table.items():
        if name == "iso_class":
            if int(params["road"]) == ROAD_ISO:
                c = float(params["iso_class"])
                out[name] = (max(1.0, c + a), min(8.0, c + b))
            continue
        value = float(params[name])
        if value != 0.0:
            out[name] = (a * value, b * value)
    return out


def check_ranges(ranges: dict, params: dict, where: str = "ranges") -> dict:
    """``ranges`` (name -> [low, high]) checked against the FMU's parameter table."""
    out = {}
    if not ranges:
        raise SensitivityError(f"{where}: no factor to vary; give [ranges] name = [low, high]")
    for name, pair in ranges.items():
        if not (isinstance(pair, (list, tuple)) and len(pair) == 2 and all(
                isinstance(v, (int, float)) and not isinstance(v, bool) for v in pair)):
            raise SensitivityError(f"{where}: {name} = {pair!r} must be [low, high], two "
                                   f"numbers in SI")
        lo, hi = float(pair[0]), float(pair[1])
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise SensitivityError(f"{where}: {name} = [{lo:g}, {hi:g}] must have low < high "
                                   f"(finite)")
        if name == "iso_class":
            if int(params["road"]) != ROAD_ISO:
                raise SensitivityError(f"{where}: iso_class varies only on an ISO 8608 road "
                                       f"(--road iso:C)")
            if not (1.0 <= lo and hi <= 8.0):
                raise SensitivityError(f"{where}: iso_class = [{lo:g}, {hi:g}] must lie in "
                                       f"[1, 8] (A..H)")
        else:
            spec = PARAM_BY_NAME.get(name)
            if spec is None or spec.kind != "real":
                allowed = ", ".join(n for n, s in PARAM_BY_NAME.items() if s.kind == "real")
                raise SensitivityError(f"{where}: {name!r} is not a real FMU parameter; "
                                       f"allowed: iso_class, {allowed}")
            for v in (lo, hi):
                problem = spec.check(v)
                if problem:
                    raise SensitivityError(f"{where}: {problem}")
        out[name] = (lo, hi)
    return out


def plan_sensitivity(params: dict, spec, *, ranges_file: Path | None, length: float, n: int,
                     trajectories: int, seed: int, lead_in: float | None = None
                     ) -> tuple[dict, float, float]:
    """``(ranges, duration [s], lead-in time [s])`` of a study of ``params`` on road ``spec``,
    every setting checked before anything runs: the seed, the Sobol base sample ``n`` (a power
    of 2), the Morris ``trajectories``, the ranges (``ranges_file``'s ``[ranges]`` table or the
    defaults), the run length, the lead-in (``lead_in`` [m] at the design's speed, default
    :func:`lead_in_time`) and the road's reach at the fastest sampled speed."""
    full = {**defaults(), **params}
    check_seed(seed, "--seed")
    if n < 2 or n & (n - 1) or n > 65536:
        raise UsageError(f"--n {n} must be a power of 2 in [2, 65536]")
    if not 2 <= trajectories <= 10000:
        raise UsageError(f"--trajectories {trajectories} must be in [2, 10000]")
    if ranges_file:
        data = read_toml(ranges_file, "--ranges")
        if set(data) != {"ranges"} or not isinstance(data["ranges"], dict):
            raise UsageError(f"--ranges {ranges_file}: expected one [ranges] table of "
                             f"name = [low, high]")
        ranges = check_ranges(data["ranges"], full, f"--ranges {ranges_file}")
    else:
        ranges = check_ranges(default_ranges(full), full, "default ranges")
    duration = length / full["V"]
    lead_s = lead_in_time(full, ranges, lead_in)
    if duration + lead_s > MAX_DURATION:
        raise UsageError(f"--length {length:g} m at {full['V'] * 3.6:g} km/h after a "
                         f"{lead_s:g}-s lead-in is {duration + lead_s:g} s; at most "
                         f"{MAX_DURATION:g} s")
    fastest = ranges.get("V", (full["V"], full["V"]))[1]
    check_covers(spec, fastest * (duration + lead_s),
                 f"{duration + lead_s:g} s at up to {fastest * 3.6:g} km/h", full["road_dx"])
    return ranges, duration, lead_s


def lead_in_time(full: dict, ranges: dict, lead_in: float | None = None) -> float:
    """The lead-in [s] every run drives before its record: ``lead_in`` [m] at the design's
    speed when given; on a random road, the planned lead-in of the slowest design among the
    corners of the ranges of the factors that shape the motion (the road class and the speed
    do not change a decay time); 0 elsewhere."""
    from halftruck.model.record_plan import RecordPlanError, check_lead_in, plan_over

    try:
        if lead_in is not None:
            return check_lead_in(lead_in) / full["V"]
        if not is_random(full):
            return 0.0
        shaping = {k: v for k, v in ranges.items() if k not in ("iso_class", "V")}
        corners = []
        for pick in itertools.product((0, 1), repeat=len(shaping)):
            corners.append({**full, **{k: float(v[c]) for (k, v), c in
                                       zip(shaping.items(), pick)}})
        plan = plan_over(corners, 1, length=1.0, twin=False)
    except RecordPlanError as exc:
        raise UsageError(str(exc)) from None
    except (RuntimeError, np.linalg.LinAlgError) as exc:  # a corner without equilibrium
        raise UsageError(f"the ranges reach a design without a static equilibrium ({exc}); "
                         f"narrow them or give --lead-in") from None
    return plan.lead_in_m / full["V"]


def run_params(base: dict, names: list, row, lead_s: float = 0.0) -> dict:
    """FMU parameters of one sample ``row`` (values of ``names``) over ``base``, its lead-in
    ``lead_s`` [s] of driving at its own speed."""
    p = dict(base)
    for name, v in zip(names, row):
        if name == "iso_class":
            p["road_gd_n0"] = gd_of_class(float(v))
        else:
            p[name] = float(v)
    p["lead_in"] = lead_s * p["V"]
    return p


def _problem(ranges: dict) -> dict:
    return {"num_vars": len(ranges), "names": list(ranges),
            "bounds": [list(b) for b in ranges.values()]}


def _simulate(executor, base: dict, names: list, rows: np.ndarray, duration: float, what: str,
              log, outputs, k: int = 1, lead_s: float = 0.0) -> tuple[dict, dict]:
    """Output name -> the mean over ``k`` realisations for every sample row, and output name
    -> the mean within-sample variance of those realisations (one executor call per
    :data:`BATCH` runs)."""
    from halftruck.core import interrupt

    means = {out: [] for out in outputs}
    within = {out: [] for out in outputs}
    t0 = time.monotonic()
    per = max(1, BATCH // k)
    for start in range(0, len(rows), per):
        interrupt.check()
        chunk = rows[start:start + per]
        runs = [realizations(run_params(base, names, r, lead_s), k) for r in chunk]
        outcomes = executor.map_runs([run for reps in runs for run in reps], lead_s + duration)
        i = 0
        for row, reps in zip(chunk, runs):
            got = outcomes[i:i + len(reps)]
            i += len(reps)
            for ind, error in got:
                if ind is None:
                    raise SensitivityError(f"{what}: a run failed ({error}) at "
                                           + ", ".join(f"{n} = {v:.6g}" for n, v in
                                                       zip(names, row)) + "; narrow the ranges")
            for out in outputs:
                v = np.array([OBJECTIVES[out].value(ind) for ind, _ in got])
                means[out].append(float(v.mean()))
                within[out].append(float(v.var(ddof=1)) if len(v) > 1 else 0.0)
        done = min(start + per, len(rows))
        elapsed = time.monotonic() - t0
        log(f"{what}: {done}/{len(rows)} samples x {k} realisations ({elapsed:.1f} s, ETA "
            f"{elapsed / done * (len(rows) - done):.0f} s)")
    return ({out: _finite(out, v) for out, v in means.items()},
            {out: np.array(v) for out, v in within.items()})


def _finite(out: str, values: list) -> np.ndarray:
    v = np.array(values)
    if not np.all(np.isfinite(v)):
        raise SensitivityError(f"{out}: {int(np.sum(~np.isfinite(v)))} runs gave no finite "
                               f"value")
    return v


def sensitivity_workload(params: dict, ranges: dict, methods, n: int, trajectories: int,
                         run_s: float, realizations_per_sample: int):
    """The :class:`~halftruck.core.workload.Workload` of :func:`run_sensitivity`: Sobol's
    ``2N (D + 2)`` and Morris' ``trajectories (D + 1)`` samples, each ``run_s`` [s] on every
    realisation of a random road, and the design itself."""
    from halftruck.core.workload import Workload

    d = len(ranges)
    samples = 1 + (2 * n * (d + 2) if "sobol" in methods else 0) + \
        (trajectories * (d + 1) if "morris" in methods else 0)
    k = realizations_per_sample if is_random({**defaults(), **params}) else 1
    return Workload(samples * k, samples * k * run_s)


def run_sensitivity(executor, params: dict, *, ranges: dict | None = None,
                    outputs=DEFAULT_OUTPUTS, methods=METHODS, n: int = 256,
                    trajectories: int = 20, duration: float, seed: int = 1,
                    realizations_per_sample: int = SENSITIVITY_REALIZATIONS,
                    log=None, lead_s: float | None = None) -> SensitivityResult:
    """Sobol (base samples N = ``n`` and 2N) and/or Morris of ``outputs`` over ``ranges``.

    Parameters
    ----------
    executor : Executor
    params : dict
        The design and its fixed parameters (over the FMU's defaults).
    ranges : dict, optional
        Factor -> (low, high) in SI (default :func:`default_ranges`).
    outputs : sequence of str
    methods : sequence of {"sobol", "morris"}
    n : int
        Sobol base sample N, a power of 2; 2N (D + 2) runs are simulated.
    trajectories : int
        Morris trajectories; ``trajectories (D + 1)`` runs.
    duration : float
        Analysed time of every run after its lead-in [s].
    seed : int
    realizations_per_sample : int
        On a random road: realisations every sample is simulated on (common seeds).
    lead_s : float, optional
        Lead-in time of every run [s] (default :func:`lead_in_time`).
    """
    from SALib.analyze import morris as morris_analyze
    from SALib.analyze import sobol as sobol_analyze
    from SALib.sample import morris as morris_sample
    from SALib.sample import sobol as sobol_sample

    log = log or (lambda msg: None)
    base = {**defaults(), **params}
    ranges = check_ranges(ranges if ranges is not None else default_ranges(base), base)
    for out in outputs:
        if out not in OBJECTIVES:
            raise SensitivityError(f"outputs: {out!r} unknown; allowed: {', '.join(OBJECTIVES)}")
    if n < 2 or n & (n - 1):
        raise SensitivityError(f"n = {n} must be a power of 2 (>= 2)")
    t0 = time.monotonic()
    problem = _problem(ranges)
    names = problem["names"]
    k = realizations_per_sample if is_random(base) else 1
    lead_s = lead_in_time(base, ranges) if lead_s is None else lead_s
    result = SensitivityResult(params=base, ranges={k: list(v) for k, v in ranges.items()},
                               outputs=list(outputs), duration_s=duration, seed=seed,
                               model=executor.model_id, realizations=k, lead_in_s=lead_s)
    all_values = {out: [] for out in outputs}
    all_within = {out: [] for out in outputs}
    if "sobol" in methods:
        x = sobol_sample.sample(problem, 2 * n, calc_second_order=False, scramble=True,
                                seed=seed)
        half = sobol_sample.sample(problem, n, calc_second_order=False, scramble=True,
                                   seed=seed)
        if not np.array_equal(x[:len(half)], half):  # the convergence check relies on it
            raise RuntimeError("SALib's Sobol sample of 2N does not start with that of N")
        values, within = _simulate(executor, base, names, x, duration, "Sobol", log, outputs,
                                   k, lead_s)
        result.sobol = {"n": 2 * n, "runs": len(x) * k}
        for label, rows in (("N", len(half)), ("2N", len(x))):
            result.sobol[label] = {}
            for out in outputs:
                y = values[out][:rows]
                s = sobol_analyze.analyze(problem, y, calc_second_order=False,
                                          num_resamples=BOOTSTRAP, conf_level=0.95, seed=seed)
                result.sobol[label][out] = {f: {k: float(s[k][j]) for k in
                                                ("S1", "S1_conf", "ST", "ST_conf")}
                                            for j, f in enumerate(names)}
        for out in outputs:
            all_values[out].append(values[out])
            all_within[out].append(within[out])
            st = result.sobol["2N"][out]
            result.ranking[out] = sorted(names, key=lambda f: -st[f]["ST"])
    if "morris" in methods:
        x = morris_sample.sample(problem, trajectories, num_levels=MORRIS_LEVELS, seed=seed)
        values, within = _simulate(executor, base, names, x, duration, "Morris", log,
                                   outputs, k, lead_s)
        result.morris = {"trajectories": trajectories, "runs": len(x) * k}
        for out in outputs:
            y = values[out]
            all_values[out].append(y)
            all_within[out].append(within[out])
            m = morris_analyze.analyze(problem, x, y, num_resamples=BOOTSTRAP, conf_level=0.95,
                                       num_levels=MORRIS_LEVELS, seed=seed)
            result.morris[out] = {f: {"mu_star": float(m["mu_star"][j]),
                                      "mu_star_conf": float(m["mu_star_conf"][j]),
                                      "sigma": float(m["sigma"][j])}
                                  for j, f in enumerate(names)}
            if out not in result.ranking:
                result.ranking[out] = sorted(names, key=lambda f: -result.morris[out][f]
                                             ["mu_star"])
    for out, parts in all_values.items():
        v = np.concatenate(parts)
        result.output_ranges[out] = {"min": float(v.min()), "median": float(np.median(v)),
                                     "max": float(v.max())}
        noise = float(np.mean(np.concatenate(all_within[out]))) / k
        result.noise_share[out] = (min(1.0, noise / float(v.var(ddof=1))) if k > 1
                                   and v.var() > 0 else None)
    # The design itself, on the realisations an evaluation on this road takes.
    own = {**base, "lead_in": lead_s * base["V"]}
    reps = realizations(own, DEFAULT_REALIZATIONS if k > 1 else 1)
    got = executor.map_runs(reps, lead_s + duration)
    for ind, error in got:
        if ind is None:
            raise SensitivityError(f"the design's own run failed ({error})")
    result.design = {out: interval([OBJECTIVES[out].value(ind) for ind, _ in got],
                                   OBJECTIVES[out].pooling)
                     for out in outputs}
    from halftruck.model.spectral import exact_figures

    exact = exact_figures(own)
    if exact is not None:
        result.exact = {out: OBJECTIVES[out].value(exact) for out in outputs
                        if OBJECTIVES[out].pooling != "max"}
    result.wall_time_s = time.monotonic() - t0
    return result
