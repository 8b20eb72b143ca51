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
from halftruck_phys.parameters import TABLE3_LINEAR, TABLE4_NONLINEAR

from halftruck.core.errors import UsageError
from halftruck.fmu.runner import FmuRunner
from halftruck.model.profiles import example_profile_path
from halftruck.model.reference import simulate_reference
from halftruck.model.spectral import spectral_figures
from halftruck.records.simulation import CaseMetrics, SimulationRun
from halftruck.records.validation import (COMMUNICATION_STEP, DISPLACEMENT_TOL, EXCESS_INDICES,
                                          INDEX_TOL, SPECTRAL_FIGURES, SPECTRAL_SIGMAS,
                                          ValidationResult)
from halftruck.reports.validation import write_validation

@dataclass
class ValidationCase:
    """One FMU-vs-reference comparison."""

    name: str
    description: str
    params: dict
    duration: float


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
    ValidationCase("linear_measured_profile",
                   "linear suspension (Table 3, tyre damping 700 N s/m), the shipped example "
                   "profile (ISO class B with a 25-mm joint at 300 m), 72 km/h, 10 s",
                   {**TABLE3_LINEAR, "c_tf": 700.0, "c_tr": 700.0, "road": 5,
                    "road_file": str(example_profile_path()), "V": 20.0}, 10.0),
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
                 "80 km/h, 80 km: simulation vs exact spectral figures",
                 {**TABLE3_LINEAR, "road": 4, "iso_class": 3, "road_seed": 1, "V": 80 / 3.6},
                 80_000.0),
)


def compare_spectral(case: SpectralCase, fmu: SimulationRun, spectral) -> CaseMetrics:
    """Relative differences of a long simulation from the exact figures, each against
    :data:`SPECTRAL_SIGMAS` standard errors of a realisation of the case's length."""
    rel, tol, failures = {}, {}, []
    for name in SPECTRAL_FIGURES:
        exact = spectral.figures[name]
        rel[name] = (fmu.indices[name] - exact) / exact
        tol[name] = SPECTRAL_SIGMAS * spectral.relative_std_error(name, case.length_m)
        if not abs(rel[name]) <= tol[name]:
            failures.append(f"{name} relative difference {rel[name]:+.3g} > {tol[name]:.3g}")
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


def select_cases(names: list[str] | None) -> tuple[tuple, tuple]:
    """The FMU-vs-reference and spectral cases named (``--case``; all when None)."""
    if not names:
        return CASES, SPECTRAL_CASES
    known = {c.name: c for c in CASES + SPECTRAL_CASES}
    unknown = [n for n in names if n not in known]
    if unknown:
        raise UsageError(f"--case {unknown[0]!r} unknown; allowed: {', '.join(known)}")
    return (tuple(c for c in CASES if c.name in names),
            tuple(c for c in SPECTRAL_CASES if c.name in names))


def validate(fmu_path: Path, cases=CASES, *, runner: FmuRunner | None = None, log=print,
             spectral_cases=SPECTRAL_CASES) -> ValidationResult:
    """Run every case on the FMU and the reference and compare them; return the record (its
    runs included, for the report's figures). Writes nothing."""
    own_runner = runner is None
    runner = runner or FmuRunner(fmu_path)
    results, spectral = [], []
    try:
        for case in cases:
            fmu = runner.run(case.params, case.duration, output_interval=COMMUNICATION_STEP)
            ref = simulate_reference(fmu.params, case.duration, fmu.time)
            metrics = compare(case, fmu, ref)
            results.append((case, metrics, fmu, ref))
            log(f"{case.name}: {'PASS' if metrics.passed else 'FAIL'} "
                f"(y_s max err {metrics.max_abs_error:.2e} m, road damage rel diff "
                f"{metrics.index_rel_diff['road_damage']:+.1e}, ride_rms_w "
                f"{metrics.index_rel_diff['ride_rms_w']:+.1e})")
        for case in spectral_cases:
            duration = case.length_m / case.params["V"]
            fmu = runner.run(case.params, duration, outputs=())
            exact = spectral_figures(fmu.params)
            metrics = compare_spectral(case, fmu, exact)
            spectral.append((case, metrics, fmu, exact))
            log(f"{case.name}: {'PASS' if metrics.passed else 'FAIL'} ("
                + ", ".join(f"{k} {v:+.2%}" for k, v in metrics.index_rel_diff.items()) + ")")
    finally:
        if own_runner:
            runner.close()
    return ValidationResult(fmu_name=Path(fmu_path).name, cases=results, spectral=spectral)


def run_validation(fmu_path: Path, out_dir: Path, cases=CASES, *, runner: FmuRunner | None = None,
                   log=print, spectral_cases=SPECTRAL_CASES) -> dict:
    """The validation's entry point: :func:`validate`, then its report, one PNG per case and
    ``metrics.json`` into ``out_dir`` (:func:`halftruck.reports.validation.write_validation`).

    Returns the metrics dict ``{"passed": bool, "cases": [...]}``.
    """
    result = validate(fmu_path, cases, runner=runner, log=log, spectral_cases=spectral_cases)
    write_validation(Path(out_dir), result)
    return result.metrics()
