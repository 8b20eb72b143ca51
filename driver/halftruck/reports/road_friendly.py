"""What a road-friendly test's folder shows: ``road_friendly.json`` and ``road_friendly.png``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from halftruck.standards.road_friendly import METHODS
from halftruck.storage.files import ensure_output_dir, save_figure, write_json


def road_friendly_figure(result) -> Figure:
    """The decay traces with the compression peaks used (dots), one panel per excitation."""
    fig = Figure(figsize=(10, 7), layout="constrained")
    axes = fig.subplots(len(METHODS), 1, sharex=False)
    for ax, method in zip(np.atleast_1d(axes), METHODS):
        for test in (t for t in result.tests if t.method == method):
            seen = (f"f {test.frequency_hz:.3g} Hz, D {100 * test.damping_annex:.1f} %"
                    if test.measured else f"not measured ({test.peaks} compression peaks)")
            line, = ax.plot(test.time, 1e3 * test.trace,
                            label=f"dampers {test.dampers}: {seen}")
            ax.plot(test.peak_times, -1e3 * test.peak_heights, "o", ms=4,
                    color=line.get_color())
        ax.set_title(f"{method}", fontsize=9)
        ax.set_ylabel("body at rear axle [mm]")
        ax.legend(fontsize=7)
        ax.grid(True, alpha=0.3)
    np.atleast_1d(axes)[-1].set_xlabel("time [s]")
    fig.suptitle(f"Directive 96/53/EC Annex II: {result.summary()}", fontsize=7, wrap=True)
    return fig


def write_road_friendly(out_dir: Path, result) -> None:
    """The test's record and figure into ``out_dir`` (made if missing)."""
    ensure_output_dir(out_dir)
    save_figure(road_friendly_figure(result), out_dir / "road_friendly.png")
    write_json(out_dir / "road_friendly.json", result.to_dict())
