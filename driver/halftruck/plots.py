"""Plots as functions: data in, matplotlib Figure out (the caller saves or shows it)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")  # headless: the CLI only writes files

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402


def validation_figure(time: np.ndarray, fmu: np.ndarray, reference: np.ndarray, *,
                      title: str, signal: str = "y_s", unit: str = "m") -> Figure:
    """Overlay of the FMU and reference signal with their difference beneath.

    Parameters
    ----------
    time : array
        Sample times [s].
    fmu, reference : array
        The signal from the FMU and from the reference at ``time``.
    title : str
        Figure title.
    signal, unit : str
        Label of the signal and its unit.
    """
    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(8, 5.5),
                                   gridspec_kw={"height_ratios": [2, 1]}, layout="constrained")
    ax1.plot(time, reference, color="tab:blue", lw=2.2, label="reference (scipy solve_ivp)")
    ax1.plot(time, fmu, color="tab:orange", lw=1.0, ls="--", label="FMU (fmpy)")
    ax1.set_ylabel(f"{signal} [{unit}]")
    ax1.set_title(title)
    ax1.legend(loc="upper right")
    ax1.grid(alpha=0.3)
    ax2.plot(time, fmu - reference, color="tab:red", lw=0.8)
    ax2.set_ylabel(f"FMU - reference [{unit}]")
    ax2.set_xlabel("time [s]")
    ax2.grid(alpha=0.3)
    ax2.ticklabel_format(axis="y", style="sci", scilimits=(-2, 2))
    return fig


def simulation_figure(time: np.ndarray, series: dict, *, title: str) -> Figure:
    """Four panels of one run: body motion, wheel motion and road, tyre forces, deflections."""
    fig, axes = plt.subplots(4, 1, sharex=True, figsize=(8, 9), layout="constrained")
    panels = [
        (("y_s", "y_uf", "y_ur"), "displacement [m]"),
        (("y_rf", "y_rr"), "road [m]"),
        (("F_tf", "F_tr"), "dynamic tyre force [N]"),
        (("defl_f", "defl_r"), "suspension deflection [m]"),
    ]
    for ax, (names, label) in zip(axes, panels):
        for name in names:
            if name in series:
                ax.plot(time, series[name], lw=1.0, label=name)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize="small")
    axes[0].set_title(title)
    axes[-1].set_xlabel("time [s]")
    return fig
