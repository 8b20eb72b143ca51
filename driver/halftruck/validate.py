"""FMU-vs-reference validation, as the study checks Simulink against MATLAB code (Figs. 2, 3, 6, 7).

Each case runs the FMU through fmpy (stepped at 1 ms, as a co-simulation host would) and the
independent scipy reference, and compares the sprung-mass displacement and every index. The
spectral cases run a linear design over a long ISO 8608 road and compare its statistics with the
exact stationary figures of :mod:`halftruck.spectral`, within the statistical error of one
realisation of that length.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from halftruck_phys.comfort import evaluation_method
from halftruck_phys.model import INDEX_NAMES
from halftruck_phys.parameters import TABLE3_LINEAR, TABLE4_NONLINEAR

from .files import atomic_write, save_figure, write_json
from .fmu_runner import FmuRunner
from .plots import validation_figure
from .profiles import example_profile_path
from .records import CaseMetrics, SimulationRun
from .reference import simulate_reference
from .spectral import spectral_figures

#: Displacement: max |FMU - reference| over the run, relative to the reference's peak |y_s|.
DISPLACEMENT_TOL = 1e-3
#: Relative tolerance per index. Integral indices are integrated by both sides; peak indices
#: are sampled on the FMU's internal 1 ms grid against the reference's 0.1 ms grid.
INDEX_TOL = {"road_damage": 1e-3, "ride_rms": 1e-3, "vdv": 1e-3,
             "crest_factor": 2e-3, "max_defl_f": 2e-3, "max_defl_r": 2e-3,
             "ride_rms_w": 1e-3, "vdv_w": 1e-3, "mtvv": 2e-3, "crest_factor_w": 2e-3,
             "dlc_f": 1e-3, "dlc_r": 1e-3, "road_stress_f": 1e-3, "road_stress_r": 1e-3,
             # A lift-off's start and end fall inside the FMU's 1-ms steps: its airborne time
             # converges as O(h^2) (1.6 % at 1 ms, 0.2 % at 0.5 ms on the class E case).
             "liftoff_f": 3e-2, "liftoff_r": 3e-2}
#: Indices compared by their excess over 1 (a factor of 1.004 agreeing to 1e-3 says nothing).
EXCESS_INDICES = ("road_stress_f", "road_stress_r")
COMMUNICATION_STEP = 1e-3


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


#: Figures compared in a spectral case (the standard deviations a simulation estimates).
SPECTRAL_FIGURES = ("dlc_f", "dlc_r", "ride_rms", "ride_rms_w")
#: A spectral case passes within this many standard errors of one Gaussian realisation.
SPECTRAL_SIGMAS = 4.0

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


def run_validation(fmu_path: Path, out_dir: Path, cases=CASES, *, runner: FmuRunner | None = None,
                   log=print, spectral_cases=SPECTRAL_CASES) -> dict:
    """Run every case, write ``report.md``, one PNG per case and ``metrics.json`` in ``out_dir``.

    Returns the metrics dict ``{"passed": bool, "cases": [...]}``.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    own_runner = runner is None
    runner = runner or FmuRunner(fmu_path)
    results, spectral = [], []
    try:
        for case in cases:
            fmu = runner.run(case.params, case.duration, output_interval=COMMUNICATION_STEP)
            ref = simulate_reference(fmu.params, case.duration, fmu.time)
            metrics = compare(case, fmu, ref)
            fig = validation_figure(fmu.time, fmu.series["y_s"], ref.series["y_s"],
                                    title=f"{case.name}: sprung-mass displacement")
            save_figure(fig, out_dir / f"{case.name}.png")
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
    every = [m for _, m, _, _ in results] + [m for _, m, _, _ in spectral]
    report = {"passed": all(m.passed for m in every), "cases": [m.to_dict() for m in every]}
    write_json(out_dir / "metrics.json", report)
    atomic_write(out_dir / "report.md", _markdown(results, report["passed"], Path(fmu_path))
                 + _spectral_markdown(spectral))
    return report


def comfort_sentence(indices: dict, duration: float) -> str:
    """Which ISO 2631-1 evaluation method applies to a run, in one sentence with its figures."""
    e = evaluation_method(indices["crest_factor_w"], indices["ride_rms_w"], indices["mtvv"],
                          indices["vdv_w"], duration)
    figures = (f"weighted r.m.s. {indices['ride_rms_w']:.4g} m/s^2, crest factor "
               f"{e['crest_factor']:.3g}, MTVV/a_w {e['mtvv_ratio']:.3g}, "
               f"VDV/(a_w T^1/4) {e['vdv_ratio']:.3g}")
    if e["method"] == "basic":
        return (f"ISO 2631-1: the basic method (weighted r.m.s.) applies ({figures}; limits 9, "
                f"1.5, 1.75).")
    return (f"ISO 2631-1: the basic method underestimates this run ({'; '.join(e['reasons'])}); "
            f"use the running r.m.s. (MTVV {indices['mtvv']:.4g} m/s^2) and VDV "
            f"({indices['vdv_w']:.4g} m/s^1.75) ({figures}).")


def _markdown(results, passed: bool, fmu_path: Path) -> str:
    lines = [
        "# HalfTruck FMU validation against an independent scipy reference",
        "",
        f"FMU: `{fmu_path.name}`, run through fmpy with a {COMMUNICATION_STEP * 1e3:g} ms "
        "communication step (internal fixed-step RK4, 1 ms). Reference: direct `solve_ivp` "
        "integration of the matrix form M q'' + C q' + K q + f_nl(q) = B u (DOP853, rtol 1e-10; "
        "RK45, rtol 1e-8 on the C1 sampled roads), split at every kink of the road input, indices "
        "by composite Simpson on a 0.1 ms grid. Its ISO 2631-1 Wk weighting is its own (the "
        "standard's transfer functions realised by scipy.signal.tf2ss), integrated with the "
        "motion, and its static wheel loads come from its own equilibrium. It shares no "
        "dynamics, filter or index code with the FMU.",
        "",
        f"**Overall: {'PASS' if passed else 'FAIL'}**",
        "",
        "## Tolerances",
        "",
        f"- sprung-mass displacement: max |FMU - reference| <= {DISPLACEMENT_TOL:g} x peak |y_s|",
        *[f"- {k}: relative difference{' of the excess over 1' if k in EXCESS_INDICES else ''}"
          f" <= {v:g}" for k, v in INDEX_TOL.items()],
        "",
        "## Summary",
        "",
        "| case | result | peak y_s [m] | max abs error [m] | NRMSE | road damage rel. diff |",
        "|---|---|---|---|---|---|",
    ]
    for case, m, _, _ in results:
        lines.append(f"| {case.name} | {'PASS' if m.passed else 'FAIL'} | {m.peak:.4g} | "
                     f"{m.max_abs_error:.3e} | {m.nrmse:.3e} | "
                     f"{m.index_rel_diff['road_damage']:+.2e} |")
    for case, m, fmu, ref in results:
        lines += ["", f"## {case.name}", "", case.description, "",
                  f"![{case.name}]({case.name}.png)", "",
                  "| index | FMU | reference | relative difference | tolerance |",
                  "|---|---|---|---|---|"]
        for name in INDEX_NAMES:
            lines.append(f"| {name} | {fmu.indices[name]:.8g} | {ref.indices[name]:.8g} | "
                         f"{m.index_rel_diff[name]:+.2e} | {INDEX_TOL[name]:g} |")
        lines += ["", comfort_sentence(fmu.indices, case.duration)]
        if m.failures:
            lines += ["", "Failures:", *[f"- {f}" for f in m.failures]]
    lines.append("")
    return "\n".join(lines)


def _spectral_markdown(cases) -> str:
    if not cases:
        return ""
    lines = ["## Long ISO 8608 roads against the exact spectral figures", "",
             "A linear design is a linear system: on a stationary Gaussian road its exact "
             "stationary statistics follow from its transfer matrix and the road PSD "
             "(`halftruck spectral`, `driver/halftruck/spectral.py`, written apart from the "
             "FMU's kernel). One simulated realisation of length L estimates a variance with "
             "relative standard deviation 1/sqrt(B_e L) for a Gaussian signal of equivalent "
             "bandwidth B_e (half that for a standard deviation); each figure must lie within "
             f"{SPECTRAL_SIGMAS:g} such standard errors.", ""]
    for case, m, fmu, exact in cases:
        lines += [f"### {case.name}", "", case.description, "",
                  "| figure | FMU | spectral | relative difference | standard error | "
                  "tolerance |", "|---|---|---|---|---|---|"]
        for name in SPECTRAL_FIGURES:
            se = exact.relative_std_error(name, case.length_m)
            lines.append(f"| {name} | {fmu.indices[name]:.6g} | {exact.figures[name]:.6g} | "
                         f"{m.index_rel_diff[name]:+.2%} | {se:.2%} | {m.tolerances[name]:.2%} |")
        lines += ["", f"Result: {'PASS' if m.passed else 'FAIL'}"]
        if m.failures:
            lines += ["", "Failures:", *[f"- {f}" for f in m.failures]]
        lines.append("")
    return "\n".join(lines)
