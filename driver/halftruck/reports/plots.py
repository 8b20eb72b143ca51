"""Plots as functions: data in, ``matplotlib.figure.Figure`` out; the caller saves or shows it.

Figures are built without pyplot, so no global state or backend is touched: importing this
module in a notebook leaves its backend alone, and nothing needs closing (save with
:func:`halftruck.storage.files.save_figure`; in Jupyter a Figure displays itself).
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from halftruck_phys.parameters import ROAD_NAMES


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
    fig = Figure(figsize=(8, 5.5), layout="constrained")
    ax1, ax2 = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [2, 1]})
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


def psd_figure(psd: dict, *, title: str) -> Figure:
    """Simulated (Welch) PSDs against the exact ``|H|^2 G`` on log axes, one panel a signal.

    Parameters
    ----------
    psd : dict
        Signal name -> ``(f [Hz], Welch estimate, exact PSD)`` [unit^2/Hz].
    title : str
    """
    units = {"F_wf": "N^2/Hz", "F_wr": "N^2/Hz", "a_s": "(m/s^2)^2/Hz"}
    fig = Figure(figsize=(8, 3.2 * len(psd)), layout="constrained")
    axes = np.atleast_1d(fig.subplots(len(psd), 1, sharex=True))
    for ax, (name, (f, estimate, exact)) in zip(axes, psd.items()):
        keep = (f > 0) & (exact > 0)
        ax.loglog(f[keep], estimate[keep], color="tab:orange", lw=0.8,
                  label="FMU, Welch estimate")
        ax.loglog(f[keep], exact[keep], color="tab:blue", lw=1.6, ls="--",
                  label="exact |H|^2 G (transfer matrix)")
        ax.set_ylabel(f"PSD of {name} [{units.get(name, '1/Hz')}]")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(loc="lower left", fontsize=8)
    axes[0].set_title(title)
    axes[-1].set_xlabel("frequency [Hz]")
    return fig


def simulation_figure(time: np.ndarray, series: dict, *, title: str) -> Figure:
    """Four panels of one run: body motion, wheel motion and road, tyre forces, deflections."""
    fig = Figure(figsize=(8, 9), layout="constrained")
    axes = fig.subplots(4, 1, sharex=True)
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


def convergence_figure(history: list, *, title: str) -> Figure:
    """Best road damage per generation (feasible designs), and the violation before that."""
    gens = [h["generation"] for h in history]
    rd = [h["best_road_damage"] if h["best_road_damage"] is not None else np.nan
          for h in history]
    fig = Figure(figsize=(7, 4), layout="constrained")
    ax = fig.subplots()
    ax.plot(gens, np.asarray(rd, dtype=float) / 1e13, marker=".", lw=1.2)
    ax.set_xlabel("generation")
    ax.set_ylabel("best feasible road damage [10^13 N^4]")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    if any(h["best_road_damage"] is None for h in history):
        ax2 = ax.twinx()
        viol = [h["best_violation"] if h["best_road_damage"] is None else np.nan
                for h in history]
        ax2.plot(gens, viol, color="tab:red", ls=":", label="violation (no feasible yet)")
        ax2.set_ylabel("constraint violation [-]", color="tab:red")
    return fig


def sweep_convergence_figure(results: list, *, mode: str) -> Figure:
    """Every point's convergence in one figure: best feasible road damage per generation, one
    panel per suspension and road, one line per allowed static deflection s (drawn once, at
    the end of the sweep, from the points' records)."""
    points = [r for r in results if r.mode == mode and r.ga is not None]
    suspensions = sorted({r.suspension for r in points})
    roads = sorted({r.road for r in points})
    fig = Figure(figsize=(5 * max(len(roads), 1), 3.4 * max(len(suspensions), 1)),
                 layout="constrained")
    axes = np.atleast_2d(fig.subplots(max(len(suspensions), 1), max(len(roads), 1),
                                      squeeze=False))
    s_all = sorted({r.s for r in points})
    colours = {s: _colour(i, len(s_all)) for i, s in enumerate(s_all)}
    for i, susp in enumerate(suspensions):
        for j, road in enumerate(roads):
            ax = axes[i, j]
            for r in sorted((r for r in points if r.suspension == susp and r.road == road),
                            key=lambda r: r.s):
                h = r.ga.history
                rd = [x["best_road_damage"] if x["best_road_damage"] is not None else np.nan
                      for x in h]
                ax.plot([x["generation"] for x in h], np.asarray(rd, dtype=float) / 1e13,
                        lw=1.0, color=colours[r.s], label=f"s = {r.s:g} m")
            ax.set_title(f"{susp} suspension, {road} road", fontsize=9)
            ax.set_xlabel("generation")
            ax.set_ylabel("best feasible road damage [10^13 N^4]")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=6, ncol=2)
    fig.suptitle(f"GA convergence of every sweep point, {mode} mode", fontsize=10)
    return fig


def _colour(i: int, n: int):
    """Colour ``i`` of ``n`` along the viridis map (no pyplot state)."""
    from matplotlib import colormaps

    return colormaps["viridis"](i / max(n - 1, 1))


def sweep_figure(results: list, *, road: str, mode: str | None = None) -> Figure:
    """Road damage of the optimum vs allowed static deflection, linear vs nonlinear (Figs. 4, 8).

    ``results`` are :class:`~halftruck.records.results.OptimizationResult` records (the final design of
    each feasible one is plotted).
    """
    fig = Figure(figsize=(7, 4.2), layout="constrained")
    ax = fig.subplots()
    for susp, marker in (("linear", "s"), ("nonlinear", "o")):
        pts = sorted((r.s, r.design.road_damage) for r in results
                     if r.suspension == susp and r.road == road and r.feasible)
        if pts:
            s, rd = zip(*pts)
            ax.plot(s, np.asarray(rd) / 1e13, marker=marker, label=f"{susp} suspension")
    ax.set_xlabel("allowed static deflection s [m]")
    ax.set_ylabel("optimal road damage [10^13 N^4]")
    ax.set_title(f"{road} road{f', {mode} mode' if mode else ''}: optimal road damage vs "
                 f"static-deflection limit")
    ax.grid(alpha=0.3)
    ax.legend()
    return fig


def run_figure(run, title: str | None = None) -> Figure:
    """The four-panel figure of a :class:`~halftruck.records.simulation.SimulationRun` (title:
    its road and length unless given)."""
    if title is None:
        road = ROAD_NAMES.get(int(run.params.get("road", 1)), "?")
        title = f"{road} road, {run.time[-1] - run.time[0]:g} s"
    return simulation_figure(run.time, run.series, title=title)
