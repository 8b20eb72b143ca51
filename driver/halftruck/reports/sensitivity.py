"""What a sensitivity study's folder shows: ``sensitivity.json``, ``sensitivity.png`` and
``report.md``; every number from the record
(:class:`~halftruck.records.sensitivity.SensitivityResult`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from halftruck_phys.parameters import ROAD_ISO

from halftruck.core.modes import mode_of
from halftruck.optim.objectives import OBJECTIVES
from halftruck.records.sensitivity import BOOTSTRAP, MORRIS_LEVELS
from halftruck.records.suspension import suspension_text
from halftruck.storage.files import atomic_write, ensure_output_dir, save_figure, write_json


def sensitivity_figure(result) -> Figure:
    """Bars of S1 and ST (2N, with their 95 % intervals) per output; Morris mu* when no
    Sobol study was run."""
    n_out = len(result.outputs)
    fig = Figure(figsize=(max(6.4, 0.55 * len(result.factors) + 2), 2.6 * n_out + 0.6))
    axes = fig.subplots(n_out, 1, squeeze=False)[:, 0]
    x = np.arange(len(result.factors))
    for ax, out in zip(axes, result.outputs):
        if result.sobol:
            s = result.sobol["2N"][out]
            for k, (key, color, dx) in enumerate((("S1", "tab:blue", -0.2),
                                                   ("ST", "tab:orange", 0.2))):
                ax.bar(x + dx, [s[f][key] for f in result.factors], 0.4,
                       yerr=[s[f][key + "_conf"] for f in result.factors], color=color,
                       capsize=2, label={"S1": "first order", "ST": "total order"}[key])
            ax.set_ylabel("Sobol index")
        else:
            m = result.morris[out]
            ax.bar(x, [m[f]["mu_star"] for f in result.factors],
                   yerr=[m[f]["mu_star_conf"] for f in result.factors], color="tab:green",
                   capsize=2, label="Morris mu*")
            ax.set_ylabel(f"mu* [{OBJECTIVES[out].unit}]")
        ax.set_title(OBJECTIVES[out].axis_label(), fontsize=10)
        ax.set_xticks(x, result.factors, fontsize=8)
        ax.grid(True, axis="y", alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def report(result) -> str:
    """``report.md`` of a sensitivity study; every number from the result."""
    p = result.params
    road = ("ISO 8608 class " + "ABCDEFGH"[int(p["iso_class"]) - 1] if int(p["road"]) == ROAD_ISO
            else f"road {int(p['road'])}")
    lines = ["# Global sensitivity", "",
             f"Design: {suspension_text(p)} (SI); "
             f"{road}, {p['V'] * 3.6:.4g} km/h, "
             f"{mode_of(p)} mode; every run {result.duration_s:g} s"
             + (f" after a {result.lead_in_s:.4g}-s lead-in (four decay times of the slowest "
                f"design at the ranges' corners, linearised)" if result.lead_in_s else "")
             + (f"; every sample on the same {result.realizations} realisations of the road "
                f"(seeds {int(p['road_seed'])}-{int(p['road_seed']) + result.realizations - 1}), "
                f"its output their mean" if result.realizations > 1 else "")
             + f"; {result.wall_time_s:.1f} s in all.", "",
             "| factor | low | high |", "|---|---|---|"]
    lines += [f"| {f} | {lo:.6g} | {hi:.6g} |" for f, (lo, hi) in result.ranges.items()]
    lines.append("")
    for out in result.outputs:
        r = result.output_ranges[out]
        d = result.design[out]
        at_design = f"At the design: {d['mean']:.4g}"
        if d["ci95"]:
            at_design += (f" (pooled over {d['realizations']} realisations, 95 % interval "
                          f"{d['ci95'][0]:.4g} to {d['ci95'][1]:.4g})")
        exact = (result.exact or {}).get(out)
        if exact is not None:
            inside = d["ci95"] is None or d["ci95"][0] <= exact <= d["ci95"][1]
            at_design += (f"; exact stationary value {exact:.4g}"
                          + ("" if inside else " (**outside the interval**: the record of "
                             f"{result.duration_s:g} s or the lead-in is too short)"))
        noise = result.noise_share.get(out)
        lines += [f"## {OBJECTIVES[out].axis_label()}", "",
                  f"{at_design}. Over the samples: min {r['min']:.4g}, median "
                  f"{r['median']:.4g}, max {r['max']:.4g}. Ranking (total order): "
                  f"{', '.join(result.ranking[out])}."
                  + (f" Realisation noise makes up {100 * noise:.2g} % of the variance of the "
                     f"sample outputs the indices divide"
                     + (" (more than 10 %: raise --realizations)." if noise > 0.1 else ".")
                     if noise is not None else ""), ""]
        if result.sobol:
            big, small = result.sobol["2N"][out], result.sobol["N"][out]
            lines += ["| factor | S1 (2N) | ST (2N) | ST (N) | ST from N to 2N moved less "
                      "than the 2N interval |" + (" Morris mu* | sigma |" if result.morris else ""),
                      "|---|---|---|---|---|" + ("---|---|" if result.morris else "")]
            for f in result.ranking[out]:
                b, s = big[f], small[f]
                cells = [f"{b['S1']:.3f} +- {b['S1_conf']:.3f}",
                         f"{b['ST']:.3f} +- {b['ST_conf']:.3f}",
                         f"{s['ST']:.3f} +- {s['ST_conf']:.3f}",
                         "yes" if abs(b["ST"] - s["ST"]) <= b["ST_conf"] else "no"]
                if result.morris:
                    m = result.morris[out][f]
                    cells += [f"{m['mu_star']:.4g} +- {m['mu_star_conf']:.3g}",
                              f"{m['sigma']:.4g}"]
                lines.append(f"| {f} | " + " | ".join(cells) + " |")
            sum_s1 = sum(big[f]["S1"] for f in result.factors)
            lines += ["", f"Sum of first-order indices {sum_s1:.3f}: "
                      + ("the output is nearly additive in the factors." if sum_s1 > 0.9 else
                         f"{100 * (1 - sum_s1):.0f} % of the variance comes from interactions."),
                      ""]
        elif result.morris:
            lines += ["| factor | Morris mu* | sigma |", "|---|---|---|"]
            for f in result.ranking[out]:
                m = result.morris[out][f]
                lines.append(f"| {f} | {m['mu_star']:.4g} +- {m['mu_star_conf']:.3g} | "
                             f"{m['sigma']:.4g} |")
            lines.append("")
    if result.sobol:
        lines += [f"Sobol: Saltelli's scheme on a scrambled Sobol' sequence (seed "
                  f"{result.seed}), base sample 2N = {result.sobol['n']} ({result.sobol['runs']} "
                  f"runs); N = {result.sobol['n'] // 2} uses the first half of the same runs. "
                  f"Intervals: 95 % bootstrap ({BOOTSTRAP} resamples)."]
    if result.morris:
        lines += [f"Morris: {result.morris['trajectories']} trajectories, {MORRIS_LEVELS} levels "
                  f"({result.morris['runs']} runs)."]
    lines += ["", "![indices](sensitivity.png)", ""]
    return "\n".join(lines)


def write_sensitivity(out_dir: Path, result) -> None:
    """The study's files into ``out_dir`` (made if missing)."""
    ensure_output_dir(out_dir)
    save_figure(sensitivity_figure(result), out_dir / "sensitivity.png")
    atomic_write(out_dir / "report.md", report(result))
    write_json(out_dir / "sensitivity.json", result.to_dict())
