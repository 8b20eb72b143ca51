"""What a simulation's folder shows: ``outputs.csv``, ``indices.json`` and ``simulation.png``."""

from __future__ import annotations

from pathlib import Path

from halftruck.model.realizations import estimator_sentence, plus_minus
from halftruck.reports.plots import run_figure
from halftruck.reports.stationary import SHOWN, excluded_lines, interval_text
from halftruck.storage.files import atomic_write, ensure_output_dir, save_figure, write_json
from halftruck.storage.tables import csv_text


def outputs_csv(run) -> str:
    """Time (9 significant digits) and every output (12) per sample."""
    table = run.to_structured()
    rows = ([f"{row[0]:.9g}", *(f"{v:.12g}" for v in list(row)[1:])] for row in table)
    return csv_text(table.dtype.names, rows)


def write_simulation(out_dir: Path, result) -> None:
    """The run's files into ``out_dir`` (made if missing)."""
    ensure_output_dir(out_dir)
    atomic_write(out_dir / "outputs.csv", outputs_csv(result.run))
    k = result.realizations
    title = (f"{result.road} road, {result.duration:g} s"
             + (f" (realisation 1 of {k})" if k > 1 else ""))
    save_figure(run_figure(result.run, title), out_dir / "simulation.png")
    write_json(out_dir / "indices.json", result.to_dict())


def summary_text(result, out_dir: Path) -> str:
    """What ``halftruck simulate`` prints: the mode, road damage, weighted comfort and DLC (as
    mean and 95 % half-width over the realisations on a random road), and the ISO 2631-1
    sentence."""
    run, summary, k = result.run, result.summary, result.realizations

    def shown(name, fmt):
        return (format(run.indices[name], fmt) if summary is None
                else plus_minus(summary[name], fmt))

    text = (f"{result.to_dict()['mode']} mode"
            + (f", pooled ± 95 % half-width of {k} realisations" if k > 1 else "")
            + f": road_damage = {shown('road_damage', '.6g')} N^4, ride_rms_w = "
            f"{shown('ride_rms_w', '.6g')} m/s^2, DLC f/r = {shown('dlc_f', '.4f')}/"
            f"{shown('dlc_r', '.4f')} -> {out_dir}\n{result.comfort}"
            + (" (realisation 1)" if k > 1 else ""))
    return "\n".join([text, *stationary_lines(result)])


def stationary_lines(result) -> list[str]:
    """The record's plan, the exact stationary values beside the estimates, and a line for
    each interval that excludes its exact value (or a user's lead-in that biases them)."""
    lines = []
    if result.plan is not None:
        lines.append(f"record: {result.plan.summary()}")
        if result.plan.warning():
            lines.append(f"warning: {result.plan.warning()}")
    sentence = estimator_sentence(result.summary)
    if sentence:
        lines.append(f"estimates: {sentence}")
    comparison = result.comparison
    if comparison:
        estimates = result.estimates
        lines.append("exact stationary (linear design): " + ", ".join(
            f"{name} {format(c['exact'], SHOWN[name][0])} (estimate "
            f"{interval_text(estimates[name], SHOWN[name][0])})"
            for name, c in comparison.items() if name in ("dlc_f", "dlc_r", "road_damage")))
        lines += [f"warning: {line}" for line in
                  excluded_lines(comparison, estimates, result.plan)]
    return lines
