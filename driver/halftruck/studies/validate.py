"""FMU-vs-reference validation, as the study checks Simulink against MATLAB code (Figs. 2, 3, 6, 7).

Each case runs the FMU through fmpy (stepped at 1 ms, as a co-simulation host would) and the
independent scipy reference, and compares the sprung-mass displacement and every index. The
spectral cases run a linear design over a long ISO 8608 road and compare its statistics with the
exact stationary figures of :mod:`halftruck.model.spectral`, within the statistical error of one
realisation of that length.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from halftruck_phys.model import INDEX_NAMES
from halftruck_phys.parameters import TABLE3_LINEAR, TABLE4_NONLINEAR, defaults

from halftruck.core.errors import UsageError
from halftruck.fmu.runner import FmuRunner
from halftruck.model.profiles import example_profile_path
from halftruck.model.realizations import realizations, summarize, t_quantile
from halftruck.model.record_plan import plan_record
from halftruck.model.reference import HeldRoad, ReferenceModel, simulate_reference
from halftruck.model.spectral import output_psd, spectral_figures
from halftruck.records.simulation import CaseMetrics, SimulationRun
from halftruck.records.validation import (COMMUNICATION_STEP, DISPLACEMENT_TOL, EXCESS_INDICES,
                                          INDEX_TOL, PSD_BAND, PSD_TOL, SPECTRAL_FIGURES,
                                          SPECTRAL_SIGMAS, ValidationResult)
from halftruck.reports.validation import write_validation

@dataclass
class ValidationCase:
    """One FMU-vs-reference comparison."""

    name: str
    description: str
    params: dict
    duration: float


@dataclass
class CosimCase(ValidationCase):
    """The truck co-simulated with its road FMU from an SSP file (the road FMU and the
    controller FMU beside HalfTruck.fmu, :func:`~halftruck.fmu.build.component_path`), against
    the reference on the road that co-simulation passed; ``params`` are the truck's with its
    road, which becomes the road FMU's."""

    host: str = "python"


#: The air-suspended truck of the validation: levelled bellows on both axles of the Table 4
#: vehicle, each with a reservoir behind a 5-6 mm pipe (its flow mostly turbulent on a road),
#: a widening piston at the front, and dampers of the air-suspended truck's size.
AIR_DESIGN = {**TABLE4_NONLINEAR, "gravity": True, "spring_f": 1, "spring_r": 1,
              "air_reservoir_f": 0.04, "air_reservoir_r": 0.03, "air_pipe_diameter_f": 0.006,
              "air_pipe_diameter_r": 0.005, "air_area_slope_f": 0.05, "c_sf": 8000.0,
              "c_sr": 7000.0}
#: The same bellows without reservoirs: nearly linear for a road's strokes (what a spectral
#: comparison can hold to its exact figures).
AIR_BELLOWS = {**AIR_DESIGN, "air_reservoir_f": 0.0, "air_reservoir_r": 0.0}

#: The semi-active truck of the ground-hook cases (Table 4 springs on the bump, preloaded).
GROUND_HOOK_BUMP = {**TABLE4_NONLINEAR, "road": 2, "gravity": True, "damping": 2,
                    "G_gnd_f": 5000.0, "G_gnd_r": 5000.0, "G_sky_f": 1000.0,
                    "G_sky_r": 1000.0, "c_min": 300.0, "c_max": 10000.0}

CASES: tuple[ValidationCase, ...] = (
    ValidationCase("linear_sine", "linear suspension (Table 3), sine road, 10 s (study Fig. 2)",
                   {**TABLE3_LINEAR, "road": 1}, 10.0),
    ValidationCase("nonlinear_sine",
                   "nonlinear suspension (Table 4), sine road, 10 s (study Fig. 3)",
                   {**TABLE4_NONLINEAR, "road": 1}, 10.0),
    ValidationCase("linear_bump", "linear suspension (Table 3), bump road, 5 s (study Fig. 6)",
                   {**TABLE3_LINEAR, "road": 2}, 5.0),
    ValidationCase("nonlinear_bump",
                   "nonlinear suspension (Table 4), bump road, 5 s (study Fig. 7)",
                   {**TABLE4_NONLINEAR, "road": 2}, 5.0),
    ValidationCase("nonlinear_random",
                   "nonlinear suspension (Table 4), random road (eqs. 8-9, seed 1), 10 s",
                   {**TABLE4_NONLINEAR, "road": 3, "road_seed": 1}, 10.0),
    ValidationCase("preloaded_nonlinear_bump",
                   "nonlinear suspension (Table 4), gravity on, from static equilibrium, "
                   "bump road, 5 s", {**TABLE4_NONLINEAR, "road": 2, "gravity": True}, 5.0),
    ValidationCase("nonlinear_iso_c",
                   "nonlinear suspension (Table 4), ISO 8608 class C road (seed 1), 80 km/h, "
                   "gravity on, 10 s", {**TABLE4_NONLINEAR, "road": 4, "iso_class": 3,
                                        "V": 80 / 3.6, "gravity": True}, 10.0),
    ValidationCase("preloaded_iso_c_lead_in",
                   "nonlinear suspension (Table 4), ISO 8608 class C road (seed 3), 80 km/h, "
                   "gravity on, a 250-m lead-in, then 5 s analysed: every index over the "
                   "window only", {**TABLE4_NONLINEAR, "road": 4, "iso_class": 3, "road_seed": 3,
                                   "V": 80 / 3.6, "gravity": True, "lead_in": 250.0},
                   250.0 / (80 / 3.6) + 5.0),
    ValidationCase("preloaded_liftoff_iso_e",
                   "nonlinear suspension (Table 4), ISO 8608 class E road (seed 7), 90 km/h, "
                   "gravity on, 20 s: both tyres leave the road (unilateral contact)",
                   {**TABLE4_NONLINEAR, "road": 4, "iso_class": 5, "road_seed": 7, "V": 25.0,
                    "gravity": True}, 20.0),
    ValidationCase("preloaded_ground_hook_bump",
                   "semi-active dampers (damping = 2: ground-hook G_gnd = 5000 N s/m per axle, "
                   "sky-hook 1000 N s/m, coefficients in [300, 10000] N s/m) on the Table 4 "
                   "springs, gravity on, bump road, 5 s: the FMU's coefficient law against the "
                   "reference's own force law",
                   {**GROUND_HOOK_BUMP, "damper_lag": 0.0}, 5.0),
    ValidationCase("preloaded_lagged_saturating_dampers_bump",
                   "semi-active dampers as preloaded_ground_hook_bump behind a 15 ms valve lag "
                   "(the default) and saturating at 800 N per axle (both axles saturate), "
                   "gravity on, the bump at the start, 5 s: the FMU's lagged coefficient state "
                   "against the reference's own (the bump at the start: a truck at rest has no "
                   "defined command, and the reference's equilibrium is exact only to 1e-16 m/s)",
                   {**GROUND_HOOK_BUMP, "damper_lag": 0.015, "F_damper_max": 800.0,
                    "bump_start": 0.0}, 5.0),
    ValidationCase("linear_measured_profile",
                   "linear suspension (Table 3, tyre damping 700 N s/m), the shipped example "
                   "profile (ISO class B with a 25-mm joint at 300 m), 72 km/h, 10 s",
                   {**TABLE3_LINEAR, "c_tf": 700.0, "c_tr": 700.0, "road": 5,
                    "road_file": str(example_profile_path()), "V": 20.0}, 10.0),
    ValidationCase("air_reservoir_bump",
                   "air springs with reservoirs (AIR_DESIGN: bellows 0.09 m2, 40 l, reservoirs "
                   "40 / 30 l behind 6 / 5 mm pipes), laden, bump road, 5 s: the FMU's "
                   "moved-air state against the reference's two pressure states",
                   {**AIR_DESIGN, "road": 2}, 5.0),
    ValidationCase("air_reservoir_unladen_bump",
                   "the same air truck unladen (load = 0: the payload rule's 4000-kg body, "
                   "re-levelled bellows), bump road, 5 s", {**AIR_DESIGN, "road": 2,
                                                           "load": 0.0}, 5.0),
    ValidationCase("steel_unladen_bump",
                   "Table 4 steel springs, unladen (load = 0), gravity on, bump road, 5 s: the "
                   "laden design's springs under the light body", {**TABLE4_NONLINEAR, "road": 2,
                                                                    "gravity": True,
                                                                    "load": 0.0}, 5.0),
    ValidationCase("air_reservoir_iso_c",
                   "the air truck with reservoirs, ISO 8608 class C road (seed 2), 80 km/h, 5 s",
                   {**AIR_DESIGN, "road": 4, "iso_class": 3, "road_seed": 2, "V": 80 / 3.6},
                   5.0),
    CosimCase("cosim_ssp_bump",
              "HalfTruck.ssp: the truck (Table 4, gravity on, road = 6) driven by Road.fmu's "
              "bump, 5 s, in the project's Python master (Gauss-Seidel, 1 ms, held inputs), "
              "against the reference driven through its own external-road path by the road "
              "the co-simulation passed (each 1-ms step's held elevations and velocities)",
              {**TABLE4_NONLINEAR, "road": 2, "gravity": True}, 5.0),
)


@dataclass
class SpectralCase:
    """A linear design over ``length_m`` of ISO 8608 road against its exact spectral figures."""

    name: str
    description: str
    params: dict
    length_m: float


SPECTRAL_CASES: tuple[SpectralCase, ...] = (
    SpectralCase("linear_iso_c_spectral",
                 "linear suspension (Table 3, no tyre damping), ISO 8608 class C road (seed 1), "
                 "80 km/h, 80 km after its planned lead-in: simulation vs exact spectral "
                 "figures, and the PSDs of a 20-km record against |H|^2 G",
                 {**TABLE3_LINEAR, "road": 4, "iso_class": 3, "road_seed": 1, "V": 80 / 3.6},
                 80_000.0),
    SpectralCase("air_bellows_iso_c_spectral",
                 "air springs without reservoirs (AIR_BELLOWS), ISO 8608 class C road (seed 4), "
                 "80 km/h, 80 km after its planned lead-in: the polytropic bellows against the "
                 "exact figures of its linearisation, and the PSDs of a 20-km record",
                 {**AIR_BELLOWS, "road": 4, "iso_class": 3, "road_seed": 4, "V": 80 / 3.6},
                 80_000.0),
)
#: The spectral case's PSD record [m] and sampling interval [s] (200 Hz: above twice the road
#: band's top, 2.83 cycle/m x 22 m/s = 63 Hz), and Welch's segment (about 82 s: 0.012-Hz bins,
#: which resolve the 0.47-Hz body mode's 0.013-Hz half-power width).
PSD_LENGTH = 20_000.0
PSD_INTERVAL = 0.005
PSD_SEGMENT = 2**14
PSD_SIGNALS = ("F_wf", "a_s")


@dataclass
class PooledCase:
    """A linear design over many short realisations, pooled, against its exact figures."""

    name: str
    description: str
    params: dict
    realizations: int
    length_m: float


POOLED_CASES: tuple[PooledCase, ...] = (
    PooledCase("pooled_iso_c_lightly_damped",
               "Table 3 (no tyre damping: body modes at 1.4-3 % damping), ISO 8608 class C, "
               "80 km/h, 64 realisations of 500 m, each after the planned lead-in",
               {**TABLE3_LINEAR, "c_tf": 0.0, "c_tr": 0.0, "road": 4, "iso_class": 3,
                "V": 80 / 3.6, "gravity": True}, 64, 500.0),
    PooledCase("pooled_air_bellows_iso_c",
               "air springs without reservoirs (AIR_BELLOWS), ISO 8608 class C, 80 km/h, 64 "
               "realisations of 500 m, each after the planned lead-in, against the exact "
               "figures of the linearised bellows",
               {**AIR_BELLOWS, "road": 4, "iso_class": 3, "V": 80 / 3.6}, 64, 500.0),
    PooledCase("pooled_iso_c_well_damped",
               "Table 3 springs with 10 kN s/m dampers, ISO 8608 class C, 80 km/h, 64 "
               "realisations of 500 m, each after the planned lead-in",
               {**TABLE3_LINEAR, "c_sf": 10_000.0, "c_sr": 10_000.0, "c_tf": 0.0, "c_tr": 0.0,
                "road": 4, "iso_class": 3, "V": 80 / 3.6, "gravity": True}, 64, 500.0),
)
@dataclass
class StiffnessCase:
    """An air spring's stiffness read off the FMU against its closed forms: the body held at
    rest ``step`` [m] above and below the equilibrium over each axle (the bellows' gauge
    pressure at t = 0 times its area: the force), with the reservoir (bellows and reservoir at
    one pressure, the quasi-static limit ``n p0 A^2 / (V0 + Vr)``) and without (the bellows
    alone, the limit with the pipe shut, ``n p0 A^2 / V0``), laden and unladen."""

    name: str
    description: str
    params: dict
    step: float = 1e-4


STIFFNESS_CASES: tuple[StiffnessCase, ...] = (
    StiffnessCase("air_stiffness_closed_forms",
                  "AIR_DESIGN's bellows (the front piston's slope set to 0: the force is the "
                  "pressure times A_0) laden and unladen: the static stiffness with its "
                  "reservoir and the bellows alone from the FMU's pressures, against n p0 "
                  "A^2 / (V0 + Vr) and n p0 A^2 / V0, p0 from the reference's own lever rule",
                  {**AIR_DESIGN, "air_area_slope_f": 0.0, "road": 1, "y_r": 0.0}),
)
#: Relative tolerance of a stiffness read off the FMU (a central difference of +-0.1 mm:
#: truncation below 1e-7).
STIFFNESS_TOL = 1e-6


def stiffness_rows(case: StiffnessCase, runner: FmuRunner) -> list[dict]:
    """One row per load, axle and limit: the FMU's stiffness, the closed form, the relative
    difference."""
    rows = []
    for load in (1.0, 0.0):
        for limit in ("static", "bellows alone"):
            p = {**defaults(), **case.params, "load": load}
            if limit == "bellows alone":
                p.update({"air_reservoir_f": 0.0, "air_reservoir_r": 0.0})
            ref = ReferenceModel(p)  # its own lever rule: the levelled pressures
            for i, axle in enumerate("fr"):
                spring = ref.air[i]
                pressures = []
                for sign in (1.0, -1.0):
                    wheel = "y_uf0" if axle == "f" else "y_ur0"
                    run = runner.run({**p, wheel: sign * case.step}, 1e-3,
                                     output_interval=1e-3, outputs=(f"p_air_{axle}",))
                    pressures.append(float(run.series[f"p_air_{axle}"][0]))
                area = p[f"air_area_{axle}"]
                measured = area * (pressures[0] - pressures[1]) / (2 * case.step)
                volume = p[f"air_volume_{axle}"] + p[f"air_reservoir_{axle}"]
                expected = p["air_n"] * spring.p0 * area**2 / volume
                rows.append({"load": load, "axle": axle, "limit": limit,
                             "fmu": measured, "closed_form": expected,
                             "rel_diff": measured / expected - 1.0})
    return rows


def compare_stiffness(case: StiffnessCase, rows: list[dict]) -> CaseMetrics:
    rel, tol, failures = {}, {}, []
    for row in rows:
        key = f"{row['axle']}_{row['limit'].replace(' ', '_')}_load{row['load']:g}"
        rel[key], tol[key] = row["rel_diff"], STIFFNESS_TOL
        if not abs(row["rel_diff"]) <= STIFFNESS_TOL:
            failures.append(f"{key} relative difference {row['rel_diff']:+.3g} > "
                            f"{STIFFNESS_TOL:g}")
    return CaseMetrics(name=case.name, passed=not failures, max_abs_error=0.0, nrmse=0.0,
                       peak=0.0, index_rel_diff=rel, tolerances=tol, failures=failures,
                       description=case.description)


#: Figures a pooled case compares (standard deviations and the road damage, a mean).
POOLED_FIGURES = ("dlc_f", "dlc_r", "ride_rms", "ride_rms_w", "travel_rms_f", "travel_rms_r",
                  "road_damage")


def compare_pooled(case: PooledCase, summary: dict, exact) -> CaseMetrics:
    """Pooled figures against the exact ones: each within :data:`SPECTRAL_SIGMAS` of its own
    standard error (the 95 % half-width over Student's t); whether its 95 % interval contains
    the exact value is recorded beside (a correct model's interval misses 1 time in 20)."""
    rel, tol, failures, inside = {}, {}, [], {}
    t = t_quantile(case.realizations - 1)
    for name in POOLED_FIGURES:
        x, value = summary[name], exact.figures[name]
        lo, hi = x["ci95"]
        rel[name] = x["mean"] / value - 1.0
        tol[name] = SPECTRAL_SIGMAS * 0.5 * (hi - lo) / t / value
        inside[name] = lo <= value <= hi
        if not abs(rel[name]) <= tol[name]:
            failures.append(f"{name} relative difference {rel[name]:+.3g} > {tol[name]:.3g}")
    return CaseMetrics(name=case.name, passed=not failures, max_abs_error=0.0, nrmse=0.0,
                       peak=0.0, index_rel_diff=rel, tolerances=tol, failures=failures,
                       description=case.description, inside_ci95=inside)


def psd_ratio(f: np.ndarray, estimate: np.ndarray, exact: np.ndarray) -> float:
    """Mean of the Welch estimate over the exact PSD on :data:`PSD_BAND`'s bins."""
    band = (f >= PSD_BAND[0]) & (f <= PSD_BAND[1]) & (exact > 0)
    return float(np.mean(estimate[band] / exact[band]))


def compare_spectral(case: SpectralCase, fmu: SimulationRun, spectral,
                     psd: dict | None = None) -> CaseMetrics:
    """Relative differences of a long simulation from the exact figures, each against
    :data:`SPECTRAL_SIGMAS` standard errors of a realisation of the case's length; and the
    mean ratio of each simulated PSD of ``psd`` (signal -> ``(f, Welch, exact)``) to the exact
    one, within :data:`PSD_TOL` of 1."""
    rel, tol, failures = {}, {}, []
    for name in SPECTRAL_FIGURES:
        exact = spectral.figures[name]
        rel[name] = (fmu.indices[name] - exact) / exact
        tol[name] = SPECTRAL_SIGMAS * spectral.relative_std_error(name, case.length_m)
        if not abs(rel[name]) <= tol[name]:
            failures.append(f"{name} relative difference {rel[name]:+.3g} > {tol[name]:.3g}")
    for name, (f, estimate, exact) in (psd or {}).items():
        key = f"psd_{name}"
        rel[key] = psd_ratio(f, estimate, exact) - 1.0
        tol[key] = PSD_TOL
        if not abs(rel[key]) <= PSD_TOL:
            failures.append(f"the PSD of {name} is {rel[key]:+.3g} off the exact one on "
                            f"{PSD_BAND[0]:g}-{PSD_BAND[1]:g} Hz (mean ratio), > {PSD_TOL:g}")
    return CaseMetrics(name=case.name, passed=not failures, max_abs_error=0.0, nrmse=0.0,
                       peak=0.0, index_rel_diff=rel, tolerances=tol, failures=failures,
                       description=case.description)


def compare(case: ValidationCase, fmu: SimulationRun, ref: SimulationRun) -> CaseMetrics:
    """Agreement metrics of one case against the stated tolerances."""
    if fmu.time.shape != ref.time.shape or np.max(np.abs(fmu.time - ref.time)) > 1e-12:
        raise ValueError("FMU and reference are sampled at different times")
    diff = fmu.series["y_s"] - ref.series["y_s"]
    peak = float(np.max(np.abs(ref.series["y_s"])))
    span = float(np.ptp(ref.series["y_s"]))
    max_abs = float(np.max(np.abs(diff)))
    nrmse = float(np.sqrt(np.mean(diff**2)) / span) if span > 0 else math.inf
    rel = {}
    failures = []
    if not max_abs <= DISPLACEMENT_TOL * peak:
        failures.append(f"y_s max error {max_abs:.3g} m > {DISPLACEMENT_TOL:g} x peak {peak:.3g} m")
    for name in INDEX_NAMES:
        r, f = ref.indices[name], fmu.indices[name]
        if name in EXCESS_INDICES:
            r, f = r - 1.0, f - 1.0
        rel[name] = (f - r) / abs(r) if r != 0 else (0.0 if f == 0 else math.inf)
        if not abs(rel[name]) <= INDEX_TOL[name]:
            failures.append(f"{name} relative difference {rel[name]:.3g} > {INDEX_TOL[name]:g}")
    return CaseMetrics(name=case.name, passed=not failures, max_abs_error=max_abs, nrmse=nrmse,
                       peak=peak, index_rel_diff=rel,
                       tolerances={"y_s_max_abs_over_peak": DISPLACEMENT_TOL, **INDEX_TOL},
                       failures=failures, description=case.description)


def select_cases(names: list[str] | None) -> tuple[tuple, tuple, tuple]:
    """The FMU-vs-reference (with the stiffness cases), spectral and pooled cases named
    (``--case``; all when None)."""
    if not names:
        return CASES + STIFFNESS_CASES, SPECTRAL_CASES, POOLED_CASES
    known = {c.name: c for c in CASES + STIFFNESS_CASES + SPECTRAL_CASES + POOLED_CASES}
    unknown = [n for n in names if n not in known]
    if unknown:
        raise UsageError(f"--case {unknown[0]!r} unknown; allowed: {', '.join(known)}")
    return (tuple(c for c in CASES + STIFFNESS_CASES if c.name in names),
            tuple(c for c in SPECTRAL_CASES if c.name in names),
            tuple(c for c in POOLED_CASES if c.name in names))


def welch_psd(series: np.ndarray, interval: float) -> tuple[np.ndarray, np.ndarray]:
    """One-sided Welch PSD (Hann, half overlap, :data:`PSD_SEGMENT` samples) of a record
    sampled every ``interval`` [s]: ``(f [Hz], PSD [unit^2/Hz])``."""
    from scipy.signal import welch

    return welch(series, fs=1.0 / interval, nperseg=min(PSD_SEGMENT, len(series)))


def missing_fmus(case: CosimCase, fmu_path: Path) -> list[str]:
    """The FMUs ``case``'s system needs beside ``fmu_path`` that are not there."""
    from halftruck.cosim.system import truck_system
    from halftruck.fmu.build import component_path

    return [str(component_path(fmu_path, name)) for name in truck_system(case.params).elements
            if not component_path(fmu_path, name).is_file()]


def cosimulated(case: CosimCase, fmu_path: Path) -> tuple[SimulationRun, SimulationRun]:
    """``case`` written as an SSP file with the FMUs beside ``fmu_path`` and run in its host,
    and the reference on the road the co-simulation passed to the truck."""
    import tempfile

    from halftruck.cosim import hosts
    from halftruck.cosim.master import CosimSettings
    from halftruck.cosim.ssp import write_ssp
    from halftruck.cosim.system import TRUCK, truck_system
    from halftruck.fmu.build import component_path

    system = truck_system(case.params)
    fmus = {name: component_path(fmu_path, name) for name in system.elements}
    settings = CosimSettings(stop=case.duration, step=COMMUNICATION_STEP, method="gauss-seidel")
    with tempfile.TemporaryDirectory(prefix="halftruck_validate_") as tmp:
        ssp = write_ssp(system, fmus, Path(tmp) / "HalfTruck.ssp", case.duration)
        result = hosts.run_ssp_in_host(case.host, ssp, settings,
                                       record=("y_s", "y_rf", "v_rf", "y_rr", "v_rr"))
    t, out = result.time, result.outputs
    road = HeldRoad(t, np.column_stack([out["y_rf"], out["v_rf"], out["y_rr"], out["v_rr"]]))
    params = {**system.parameters[TRUCK]}
    cosim = SimulationRun(params=params, time=t, series={"y_s": out["y_s"]},
                          indices=dict(result.indices), source=f"cosim ({result.host})")
    ref = ReferenceModel(params, road_input=road).simulate(case.duration, t)
    return cosim, ref


_worker_runner: dict = {}


def _runner_for(fmu_path: Path, runner: FmuRunner | None) -> FmuRunner:
    """``runner``, else this process's own runner of ``fmu_path`` (a worker keeps one)."""
    if runner is not None:
        return runner
    found = _worker_runner.get(str(fmu_path))
    if found is None:
        found = _worker_runner[str(fmu_path)] = FmuRunner(fmu_path)
    return found


def run_case(case, fmu_path: Path, runner: FmuRunner | None = None) -> tuple:
    """One case's runs and metrics: the row of :class:`ValidationResult` it belongs in.

    An FMU-vs-reference case (or a co-simulated one) gives ``(case, metrics, FMU run,
    reference run)``; a spectral case ``(case, metrics, FMU run, exact figures, psd)``; a
    pooled case ``(case, metrics, summary, exact figures, plan)``.
    """
    fmu_path = Path(fmu_path)
    if isinstance(case, CosimCase):
        fmu, ref = cosimulated(case, fmu_path)
        return case, compare(case, fmu, ref), fmu, ref
    runner = _runner_for(fmu_path, runner)
    if isinstance(case, StiffnessCase):
        rows = stiffness_rows(case, runner)
        return case, compare_stiffness(case, rows), rows
    if isinstance(case, SpectralCase):
        plan = plan_record(case.params, 1, length=case.length_m, twin=False)
        params = {**case.params, "lead_in": plan.lead_in_m}
        fmu = runner.run(params, plan.duration, outputs=())
        exact = spectral_figures(fmu.params)
        record = runner.run(params, (plan.lead_in_m + PSD_LENGTH) / params["V"],
                            output_interval=PSD_INTERVAL, outputs=PSD_SIGNALS)
        window = record.time >= plan.lead_in_s - 1e-9
        psd = {}
        for name in PSD_SIGNALS:
            f, estimate = welch_psd(record.series[name][window], PSD_INTERVAL)
            psd[name] = (f, estimate, output_psd(params, f, (name,))[name])
        return case, compare_spectral(case, fmu, exact, psd), fmu, exact, psd
    if isinstance(case, PooledCase):
        plan = plan_record(case.params, case.realizations, length=case.length_m,
                           twin=False)  # plain means: the check of the model itself
        params = {**case.params, "lead_in": plan.lead_in_m}
        outcomes = [(runner.run(p, plan.duration, outputs=()).indices, "")
                    for p in realizations(params, case.realizations)]
        summary, _ = summarize(outcomes)
        exact = spectral_figures(params)
        return case, compare_pooled(case, summary, exact), summary, exact, plan
    fmu = runner.run(case.params, case.duration, output_interval=COMMUNICATION_STEP)
    ref = simulate_reference(fmu.params, case.duration, fmu.time)
    return case, compare(case, fmu, ref), fmu, ref


def _rows(cases: list, fmu_path: Path, runner: FmuRunner | None, workers: int):
    """:func:`run_case` of each case in order; on ``workers`` processes when more than one
    (each case is serial: the scipy reference most of its time)."""
    if workers <= 1 or len(cases) <= 1:
        for case in cases:
            yield run_case(case, fmu_path, runner)
        return
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    # spawn: a forked child would inherit the parent's loaded FMU binaries and their state.
    with ProcessPoolExecutor(min(workers, len(cases)),
                             mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = [pool.submit(run_case, case, fmu_path) for case in cases]
        try:
            for future in futures:
                yield future.result()
        except BaseException:
            for future in futures:
                future.cancel()
            raise


def _line(row) -> str:
    case, metrics = row[0], row[1]
    verdict = "PASS" if metrics.passed else "FAIL"
    if isinstance(case, (SpectralCase, PooledCase, StiffnessCase)):
        fmt = "{:+.1e}" if isinstance(case, StiffnessCase) else "{:+.2%}"
        return (f"{case.name}: {verdict} ("
                + ", ".join(f"{k} {fmt.format(v)}" for k, v in metrics.index_rel_diff.items())
                + ")")
    if isinstance(case, (SpectralCase, PooledCase)):
        return (f"{case.name}: {verdict} ("
                + ", ".join(f"{k} {v:+.2%}" for k, v in metrics.index_rel_diff.items()) + ")")
    return (f"{case.name}: {verdict} (y_s max err {metrics.max_abs_error:.2e} m, road damage "
            f"rel diff {metrics.index_rel_diff['road_damage']:+.1e}, ride_rms_w "
            f"{metrics.index_rel_diff['ride_rms_w']:+.1e})")


def validate(fmu_path: Path, cases=CASES + STIFFNESS_CASES, *, runner: FmuRunner | None = None, log=print,
             spectral_cases=SPECTRAL_CASES, pooled_cases=POOLED_CASES,
             workers: int = 1) -> ValidationResult:
    """Run every case on the FMU and the reference and compare them; return the record (its
    runs included, for the report's figures). Writes nothing. ``workers`` > 1 runs the cases
    on that many processes (``runner``, when given, runs them all here); a co-simulated case
    whose FMUs are missing is reported as not run, with its reason."""
    not_run, ready = [], []
    for case in [*cases, *spectral_cases, *pooled_cases]:
        missing = missing_fmus(case, Path(fmu_path)) if isinstance(case, CosimCase) else []
        if missing:
            reason = (f"needs {', '.join(missing)} beside {Path(fmu_path).name} (build "
                      f"them: halftruck build-fmu --out {fmu_path} --component all)")
            not_run.append((case.name, reason))
            log(f"{case.name}: NOT RUN ({reason})")
        else:
            ready.append(case)
    result = ValidationResult(fmu_name=Path(fmu_path).name, not_run=not_run)
    try:
        for row in _rows(ready, Path(fmu_path), runner, 1 if runner is not None else workers):
            kind = (result.spectral if isinstance(row[0], SpectralCase) else result.pooled
                    if isinstance(row[0], PooledCase) else result.stiffness
                    if isinstance(row[0], StiffnessCase) else result.cases)
            kind.append(row)
            log(_line(row))
    finally:
        own = _worker_runner.pop(str(Path(fmu_path)), None)
        if own is not None:
            own.close()
    return result


def run_validation(fmu_path: Path, out_dir: Path, cases=CASES + STIFFNESS_CASES, *, runner: FmuRunner | None = None,
                   log=print, spectral_cases=SPECTRAL_CASES, pooled_cases=POOLED_CASES,
                   workers: int = 1) -> dict:
    """The validation's entry point: :func:`validate`, then its report, one PNG per case and
    ``metrics.json`` into ``out_dir`` (:func:`halftruck.reports.validation.write_validation`).

    Returns the metrics dict ``{"passed": bool, "cases": [...]}``.
    """
    result = validate(fmu_path, cases, runner=runner, log=log, spectral_cases=spectral_cases,
                      pooled_cases=pooled_cases, workers=workers)
    write_validation(Path(out_dir), result)
    return result.metrics()
