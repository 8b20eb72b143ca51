"""What a semi-active comparison's folder shows: ``semiactive.json`` and ``report.md``; every
number in the report comes from the run's record."""

from __future__ import annotations

from pathlib import Path

from halftruck.storage.files import atomic_write, write_json

#: Figure -> (label, unit, scale, format) of the report's tables.
LABELS = {
    "road_stress_f": ("road stress factor, front", "1", 1.0, ".4f"),
    "road_stress_r": ("road stress factor, rear", "1", 1.0, ".4f"),
    "dlc_f": ("DLC front (dynamic tyre force / static)", "1", 1.0, ".4f"),
    "dlc_r": ("DLC rear", "1", 1.0, ".4f"),
    "ride_rms_w": ("a_w, ISO 2631-1 weighted r.m.s.", "m/s2", 1.0, ".4f"),
    "travel_rms_f": ("suspension travel r.m.s., front", "mm", 1e3, ".3f"),
    "travel_rms_r": ("suspension travel r.m.s., rear", "mm", 1e3, ".3f"),
    "liftoff_f": ("lift-off time fraction, front", "%", 100.0, ".3f"),
    "liftoff_r": ("lift-off time fraction, rear", "%", 100.0, ".3f"),
    "road_damage": ("road damage (mean F_t^4 sum)", "N^4", 1.0, ".4e"),
}


def _interval(x: dict, scale: float, fmt: str) -> str:
    mean = format(x["mean"] * scale, fmt)
    if x.get("ci95") is None:
        return mean
    lo, hi = (format(v * scale, fmt) for v in x["ci95"])
    return f"{mean} [{lo}, {hi}]"


def _change(c: dict) -> str:
    if c["change"] is None:
        return "-"
    lo, hi = c["ci95"]
    return f"{c['change'] * 100:+.1f} % [{lo * 100:+.1f}, {hi * 100:+.1f}]"


def report_text(result) -> str:
    st = result.settings
    p = result.passive["params"]
    g = result.semiactive["gains"]
    lo, hi = result.semiactive["limits"]
    lines = [
        "# Semi-active dampers against the best passive design",
        "",
        f"Road {st['road']}, static deflection limit s = {st['s']:g} m, design speed "
        f"{st['design_speed']:g} km/h, the loaded truck as the base parameters give it.",
        "",
        "## The two trucks",
        "",
        f"**Passive** (the exact stationary optimum of road damage, linear springs and dampers): "
        f"k_sf = {p['k1']:.4g} N/m, k_sr = {p['k3']:.4g} N/m, c_sf = {p['c_sf']:.4g} N s/m, "
        f"c_sr = {p['c_sr']:.4g} N s/m; exact road damage "
        f"{result.passive['road_damage_exact']:.4e} N^4 at the design speed.",
        "",
        f"**Semi-active**: the same springs (so the same static deflection), dampers whose "
        f"coefficient the hybrid law sets within [{lo:g}, {hi:g}] N s/m (the passive problem's "
        f"own damper bounds), gains optimised by the GA on road damage over "
        f"{result.semiactive.get('ga_evaluations')} simulations: "
        + ", ".join(f"{k} = {v:.4g} N s/m" for k, v in g.items()) + ".",
        "",
    ]
    for row in result.speeds:
        rec = row["record"]
        k = next(iter(row["figures"]["passive"].values()))["realizations"]
        lines += [
            f"## {row['speed_kmh']:g} km/h",
            "",
            f"Both trucks on the same {k} fresh ISO realisations (none the GA saw), a "
            f"{rec['lead_in_m']:g}-m lead-in, then {rec['length_m']:g} m analysed. Means with "
            f"95 % intervals; the change is the paired ratio estimate on the common roads.",
            "",
            "| figure | unit | passive | semi-active | change | passive, exact |",
            "|---|---|---|---|---|---|",
        ]
        exact = row.get("exact_passive") or {}
        for name, (label, unit, scale, fmt) in LABELS.items():
            a = row["figures"]["passive"][name]
            b = row["figures"]["semiactive"][name]
            ex = "-"
            if name in exact:
                ex = format(exact[name]["exact"] * scale, fmt)
                if not exact[name]["inside"]:
                    ex += " (outside the interval)"
            lines.append(f"| {label} | {unit} | {_interval(a, scale, fmt)} | "
                         f"{_interval(b, scale, fmt)} | {_change(row['change'][name])} | {ex} |")
        outside = [n for n, c in exact.items() if not c["inside"] and n in LABELS]
        lines.append("")
        if outside:
            lines += [
                "The passive truck's 95 % interval excludes the exact stationary value of "
                + ", ".join(f"{n} ({exact[n]['relative'] * 100:+.1f} % from it)"
                            for n in outside)
                + ". A 95 % interval misses its value one time in twenty, and one truck's "
                "figures share their roads (so they miss together); a bias would show on other "
                "seeds too (docs/optimization.md, 'Semi-active dampers'). Both trucks drive "
                "the same roads, so the changes compare like with like.",
                ""]
    lines += [
        "## Against the published figure",
        "",
        "Valasek et al. (1997, *Vehicle System Dynamics* 27, 289-303) report heavy-vehicle "
        "simulations with ground-hook control lowering the dynamic tyre force by up to about "
        "20 %. The dynamic tyre force's r.m.s. over the static load is the DLC; read as a "
        "reduction between 15 % and 25 %, this model's change of it:",
        "",
    ]
    for row in result.speeds:
        for f, axle in (("dlc_f", "front"), ("dlc_r", "rear")):
            key = f"{row['speed_kmh']:g} km/h {f}"
            lines.append(f"- {row['speed_kmh']:g} km/h, {axle}: {_change(row['change'][f])}: "
                         f"{result.published[key]}.")
    lines.append("")
    return "\n".join(lines)


def write_semiactive(out_dir: Path, result) -> None:
    write_json(Path(out_dir) / "semiactive.json", result.to_dict())
    atomic_write(Path(out_dir) / "report.md", report_text(result))


def summary_text(result, out_dir: Path) -> str:
    row = next((r for r in result.speeds
                if r["speed_kmh"] == result.settings["design_speed"]), result.speeds[0])
    c = row["change"]
    return (f"semi-active vs passive at {row['speed_kmh']:g} km/h: DLC front "
            f"{_change(c['dlc_f'])}, rear {_change(c['dlc_r'])}, road damage "
            f"{_change(c['road_damage'])}, a_w {_change(c['ride_rms_w'])}; wrote "
            f"{Path(out_dir) / 'report.md'}")
