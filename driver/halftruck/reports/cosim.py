"""What a co-simulation's folder shows: ``outputs.csv`` and ``indices.json``."""

from __future__ import annotations

from pathlib import Path

from halftruck.storage.files import atomic_write, write_json
from halftruck.storage.tables import csv_text


def outputs_csv(result) -> str:
    names = list(result.outputs)
    rows = [[t, *(result.outputs[n][i] for n in names)] for i, t in enumerate(result.time)]
    return csv_text(["time", *names], rows)


def write_cosim(out_dir: Path, run) -> None:
    atomic_write(Path(out_dir) / "outputs.csv", outputs_csv(run.result))
    write_json(Path(out_dir) / "indices.json", run.to_dict())


def summary_text(run, out_dir: Path) -> str:
    s = run.result.settings
    worst = max(run.coupling_error.items(), key=lambda kv: abs(kv[1]))
    return (f"co-simulated {run.ssp} in the Python master ({s['method']}, "
            f"{s['step'] * 1e3:g} ms steps{', input derivatives' if s['derivatives'] else ''}, "
            f"0-{s['stop']:g} s): road damage {run.result.indices['road_damage']:.4e} N^4 "
            f"(HalfTruck.fmu alone {run.internal['road_damage']:.4e}), DLC front "
            f"{run.result.indices['dlc_f']:.4f}, largest coupling error "
            f"{worst[1] * 100:+.3f} % ({worst[0]}); wrote {Path(out_dir) / 'outputs.csv'}, "
            f"{Path(out_dir) / 'indices.json'}")
