"""What ``halftruck spectral --out DIR`` writes: ``spectral.json``."""

from __future__ import annotations

from pathlib import Path

from halftruck.model.spectral import FIGURES
from halftruck.records.serial import jsonable
from halftruck.storage.files import ensure_output_dir, write_json

#: Figures the command's table shows.
SHOWN = ("dlc_f", "dlc_r", "road_stress_f", "road_stress_r", "ride_rms", "ride_rms_w",
         "travel_rms_f", "travel_rms_r")


def write_spectral(out_dir: Path, points: list) -> None:
    """``spectral.json``: every figure's unit and each ``(road, speed, figures)`` point."""
    ensure_output_dir(out_dir)
    write_json(out_dir / "spectral.json", jsonable({
        "units": {n: u for n, (u, _) in FIGURES.items()},
        "points": [{"road": road.text, "speed_kmh": v, **figures.to_dict()}
                   for road, v, figures in points]}))
