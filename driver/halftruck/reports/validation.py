"""What a validation folder shows: ``report.md``, one PNG per case and ``metrics.json``; every
number from the record (:class:`~halftruck.records.validation.ValidationResult`)."""

from __future__ import annotations

from pathlib import Path

from halftruck_phys.model import INDEX_NAMES

from halftruck.records.validation import (COMMUNICATION_STEP, DISPLACEMENT_TOL, EXCESS_INDICES,
                                          INDEX_TOL, PSD_BAND, SPECTRAL_FIGURES,
                                          SPECTRAL_SIGMAS)
from halftruck.reports.comfort import comfort_sentence
from halftruck.reports.plots import psd_figure, validation_figure
from halftruck.storage.files import atomic_write, save_figure, write_json


def write_validation(out_dir: Path, result) -> None:
    """The validation's files into ``out_dir`` (made if missing)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    for case, _, fmu, ref in result.cases:
        fig = validation_figure(fmu.time, fmu.series["y_s"], ref.series["y_s"],
                                title=f"{case.name}: sprung-mass displacement")
        save_figure(fig, out_dir / f"{case.name}.png")
    for case, _, _, _, psd in result.spectral:
        save_figure(psd_figure(psd, title=f"{case.name}: simulated and exact PSDs"),
                    out_dir / f"{case.name}.png")
    atomic_write(out_dir / "report.md", _markdown(result.cases, result.passed, result.fmu_name)
                 + _not_run_markdown(result.not_run) + _stiffness_markdown(result.stiffness)
                 + _spectral_markdown(result.spectral) + _pooled_markdown(result.pooled))
    write_json(out_dir / "metrics.json", result.metrics())


def _not_run_markdown(not_run: list) -> str:
    """The cases that could not run, each with its reason (the overall verdict is FAIL)."""
    if not not_run:
        return ""
    return "\n".join(["", "## Not run", "",
                      *(f"- **{name}**: NOT RUN: {reason}." for name, reason in not_run),
                      ""]) + "\n"


def _markdown(results, passed: bool, fmu_name: str) -> str:
    lines = [
        "# HalfTruck FMU validation against an independent scipy reference",
        "",
        f"FMU: `{fmu_name}`, run through fmpy with a {COMMUNICATION_STEP * 1e3:g} ms "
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


def _stiffness_markdown(cases) -> str:
    if not cases:
        return ""
    lines = ["## Air-spring stiffness against its closed forms", ""]
    for case, m, rows in cases:
        lines += [f"### {case.name}", "", case.description, "",
                  "| load | axle | limit | FMU [N/m] | closed form [N/m] | relative difference "
                  "| tolerance |", "|---|---|---|---|---|---|---|"]
        for row in rows:
            key = f"{row['axle']}_{row['limit'].replace(' ', '_')}_load{row['load']:g}"
            lines.append(f"| {row['load']:g} | {row['axle']} | {row['limit']} | "
                         f"{row['fmu']:.9g} | {row['closed_form']:.9g} | "
                         f"{row['rel_diff']:+.2e} | {m.tolerances[key]:g} |")
        lines += _verdict(m)
    return "\n".join(lines)


def _spectral_markdown(cases) -> str:
    if not cases:
        return ""
    lines = ["## Long ISO 8608 roads against the exact spectral figures", "",
             "A linear design is a linear system: on a stationary Gaussian road its exact "
             "stationary statistics follow from its transfer matrix and the road PSD "
             "(`halftruck spectral`, `driver/halftruck/model/spectral.py`, written apart from the "
             "FMU's kernel). One simulated realisation of length L estimates a variance with "
             "relative standard deviation 1/sqrt(B_e L) for a Gaussian signal of equivalent "
             "bandwidth B_e (half that for a standard deviation); each figure must lie within "
             f"{SPECTRAL_SIGMAS:g} such standard errors.", ""]
    for case, m, fmu, exact, psd in cases:
        lines += [f"### {case.name}", "", case.description, "",
                  f"![{case.name}]({case.name}.png)", "",
                  f"The PSDs of {', '.join(psd)} over a {next(iter(psd.values()))[0][1]:.3g}-Hz "
                  f"Welch grid against the exact |H|^2 G of the transfer matrix (figure); "
                  f"the figures below are of the whole record:", "",
                  "| figure | FMU | spectral | relative difference | standard error | "
                  "tolerance |", "|---|---|---|---|---|---|"]
        for name in SPECTRAL_FIGURES:
            se = exact.relative_std_error(name, case.length_m)
            lines.append(f"| {name} | {fmu.indices[name]:.6g} | {exact.figures[name]:.6g} | "
                         f"{m.index_rel_diff[name]:+.2%} | {se:.2%} | {m.tolerances[name]:.2%} |")
        for name in psd:
            key = f"psd_{name}"
            lines.append(f"| PSD of {name}: mean ratio to the exact, {PSD_BAND[0]:g}-"
                         f"{PSD_BAND[1]:g} Hz | {1 + m.index_rel_diff[key]:.4f} | 1 | "
                         f"{m.index_rel_diff[key]:+.2%} | - | {m.tolerances[key]:.2%} |")
        lines += _verdict(m)
    return "\n".join(lines)


def _verdict(m) -> list[str]:
    """A case's result line and its failures."""
    lines = ["", f"Result: {'PASS' if m.passed else 'FAIL'}"]
    if m.failures:
        lines += ["", "Failures:", *[f"- {f}" for f in m.failures]]
    return lines + [""]


def _pooled_markdown(cases) -> str:
    if not cases:
        return ""
    lines = ["## Many short realisations, pooled, against the exact spectral figures", "",
             "Each realisation drives its planned lead-in (the design's slowest linearised "
             "decay time, `docs/model.md`) before its short record; r.m.s. figures pool as the "
             "square root of the mean of their squares, road damage as a mean "
             "(`halftruck.model.realizations`). Each pooled figure must lie within "
             f"{SPECTRAL_SIGMAS:g} of its standard errors (from the realisations' scatter) of "
             "the exact value; whether its 95 % interval contains it is shown beside (a correct "
             "model's interval misses it 1 time in 20).", ""]
    for case, m, summary, exact, plan in cases:
        lines += [f"### {case.name}", "", case.description, "", f"Record: {plan.summary()}.", "",
                  "| figure | pooled [95 % interval] | exact | relative difference | "
                  "tolerance | interval contains it |", "|---|---|---|---|---|---|"]
        for name, rel in m.index_rel_diff.items():
            x = summary[name]
            lines.append(f"| {name} | {x['mean']:.6g} [{x['ci95'][0]:.6g}, {x['ci95'][1]:.6g}] "
                         f"| {exact.figures[name]:.6g} | {rel:+.2%} | {m.tolerances[name]:.2%} "
                         f"| {'yes' if m.inside_ci95[name] else 'no'} |")
        lines += _verdict(m)
    return "\n".join(lines)
