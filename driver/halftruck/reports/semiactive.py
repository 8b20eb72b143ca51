"""What a semi-active study's folder shows: ``semiactive.json``, ``report.md`` and
``active_limit.png``; every number in the report comes from the run's record.

The report's order is the road's first: the fourth-power road-stress factor (what a road
engineer reads), then the study's road damage named as the study's index, then DLC, a_w,
travel and lift-off. Each claim is held against a published figure with its reading stated.
"""

from __future__ import annotations

from pathlib import Path

from halftruck.storage.files import atomic_write, save_figure, write_json
from halftruck.standards.road_friendly import verdict_label, verdict_why

#: Figure -> (label, unit, scale, format) of the report's tables, in the report's order.
LABELS = {
    "road_stress_f": ("road-stress factor E[(P/W)^4], front", "1", 1.0, ".4f"),
    "road_stress_r": ("road-stress factor, rear", "1", 1.0, ".4f"),
    "road_damage": ("the study's road damage index (mean F_tf^4 + F_tr^4)", "N^4", 1.0, ".4e"),
    "dlc_f": ("DLC front (dynamic wheel load r.m.s. / static)", "1", 1.0, ".4f"),
    "dlc_r": ("DLC rear", "1", 1.0, ".4f"),
    "ride_rms_w": ("a_w, ISO 2631-1 weighted r.m.s.", "m/s2", 1.0, ".4f"),
    "travel_rms_f": ("suspension travel r.m.s., front", "mm", 1e3, ".3f"),
    "travel_rms_r": ("suspension travel r.m.s., rear", "mm", 1e3, ".3f"),
    "liftoff_f": ("lift-off time fraction, front", "%", 100.0, ".3f"),
    "liftoff_r": ("lift-off time fraction, rear", "%", 100.0, ".3f"),
    "damper_force_rms_f": ("damper force r.m.s., front", "kN", 1e-3, ".3f"),
    "damper_force_rms_r": ("damper force r.m.s., rear", "kN", 1e-3, ".3f"),
}
#: The trucks of the speed tables: record name -> column title.
TRUCKS = {"semiactive": "semi-active", "fair": "semi-active, fair travel"}
#: Yi, Wargelin and Hedrick's rig reading: "close to the best passive" read as a DLC change
#: within this band.
CLOSE_BAND = 0.05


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


def _pct(x: float) -> str:
    return f"{x * 100:+.1f} %"


def _gains(g: dict) -> str:
    return ", ".join(f"{k} {v / 1e3:.2f}" for k, v in g.items()) + " kN s/m"


def _speed_tables(result) -> list[str]:
    lines = []
    for row in result.speeds:
        rec = row["record"]
        k = next(iter(row["figures"]["passive"].values()))["realizations"]
        lines += [
            f"### {row['speed_kmh']:g} km/h",
            "",
            f"All trucks on the same {k} fresh ISO realisations (none a GA saw), a "
            f"{rec['lead_in_m']:g}-m lead-in, then {rec['length_m']:g} m analysed. Means with "
            f"95 % intervals; a change is the paired ratio estimate on the common roads.",
            "",
            "| figure | unit | passive | passive, exact | "
            + " | ".join(f"{t} | change" for t in TRUCKS.values()) + " |",
            "|---|---|---|---|" + "---|---|" * len(TRUCKS),
        ]
        exact = row.get("exact_passive") or {}
        for name, (label, unit, scale, fmt) in LABELS.items():
            a = row["figures"]["passive"][name]
            ex = "-"
            if name in exact:
                ex = format(exact[name]["exact"] * scale, fmt)
                if not exact[name]["inside"]:
                    ex += " (outside the interval)"
            cells = [f"{_interval(row['figures'][t][name], scale, fmt)} | "
                     f"{_change(row['change'][t][name])}" for t in TRUCKS]
            lines.append(f"| {label} | {unit} | {_interval(a, scale, fmt)} | {ex} | "
                         + " | ".join(cells) + " |")
        outside = [n for n, c in exact.items() if not c["inside"] and n in LABELS]
        lines.append("")
        if outside:
            lines += [
                "The passive truck's 95 % interval excludes the exact stationary value of "
                + ", ".join(f"{n} ({exact[n]['relative'] * 100:+.1f} % from it)"
                            for n in outside)
                + ". A 95 % interval misses its value one time in twenty, and one truck's "
                "figures share their roads (so they miss together); all trucks drive the same "
                "roads, so the changes compare like with like.", ""]
    return lines


def _design_row(result) -> dict:
    return next((r for r in result.speeds
                 if r["speed_kmh"] == result.settings["design_speed"]), result.speeds[0])


def _active_section(result) -> list[str]:
    from halftruck.optim.active_limit import combined_dlc  # scipy: only when writing
    a = result.active
    pas = a["passive"]
    lines = [
        "## The active limit",
        "",
        f"Method: {a['method']}: the least DLC (the sum of both axles' squares) of any linear "
        "full-state controller of an ideal actuator in place of each damper, at a given r.m.s. "
        "travel and r.m.s. force per axle, on this ISO road at the design speed "
        "(`halftruck.optim.active_limit`; docs/optimization.md). Its figures are exact on the "
        "true road (the rear wheel a wheelbase behind the front, the ISO band); the LQR's own "
        "road model (independent white road velocities) differs from them as the last "
        "column says.",
        "",
        f"The passive optimum, exact: DLC {pas['dlc'][0]:.4f} front, {pas['dlc'][1]:.4f} rear, "
        f"travel {pas['travel'][0] * 1e3:.3f} / {pas['travel'][1] * 1e3:.3f} mm, damper force "
        f"{pas['force'][0] / 1e3:.3f} / {pas['force'][1] / 1e3:.3f} kN r.m.s. (front / rear).",
        "",
        "### The curve at the passive truck's r.m.s. travel",
        "",
        "| force budget (x passive) | force front / rear [kN] | limit DLC front | limit DLC "
        "rear | travel front / rear [mm] | LQR model's DLC front / rear |",
        "|---|---|---|---|---|---|",
    ]
    curve = a["surface"][a["travel_multiples"].index(1.0)]  # at the passive travel
    for m, pt in zip(a["force_multiples"], curve):
        f, md = pt["figures"], pt["model_figures"]
        if not pt["reached"]:
            lines.append(f"| {m:g} | {f['force'][0] / 1e3:.3f} / {f['force'][1] / 1e3:.3f} | "
                         f"not reachable | - | {f['travel'][0] * 1e3:.3f} / "
                         f"{f['travel'][1] * 1e3:.3f} (over the budget) | - |")
            continue
        lines.append(f"| {m:g} | {f['force'][0] / 1e3:.3f} / {f['force'][1] / 1e3:.3f} | "
                     f"{f['dlc'][0]:.4f} | {f['dlc'][1]:.4f} | {f['travel'][0] * 1e3:.3f} / "
                     f"{f['travel'][1] * 1e3:.3f} | {md['dlc'][0]:.4f} / {md['dlc'][1]:.4f} |")
    unreached = [m for m, pt in zip(a["force_multiples"], curve) if not pt["reached"]]
    if unreached:
        lines += ["", "Not reachable: with " + ", ".join(f"{m:g}" for m in unreached)
                  + " x the passive force no linear controller keeps the passive travel (the "
                  "dual's multipliers ran to their bound with the travel still over its "
                  "budget)."]
    lines += [
        "",
        "### The surface over travel and force",
        "",
        "The limit's combined DLC, sqrt((DLC_f^2 + DLC_r^2) / 2), at each budget of r.m.s. "
        "travel (rows) and force (columns), both as multiples of the passive truck's; '-' "
        "where no linear controller meets both. The passive truck's own combined DLC is "
        f"{combined_dlc(pas['dlc']):.4f}.",
        "",
        "| travel, force | " + " | ".join(f"{m:g} x" for m in a["force_multiples"]) + " |",
        "|---|" + "---|" * len(a["force_multiples"]),
    ]
    for t, row in zip(a["travel_multiples"], a["surface"]):
        lines.append(f"| {t:g} x | " + " | ".join(
            (f"{combined_dlc(pt['figures']['dlc']):.4f}" + (" (c)" if pt.get("carried") else ""))
            if pt["reached"] else "-" for pt in row) + " |")
    if any(pt.get("carried") for row in a["surface"] for pt in row):
        lines += ["", "(c): the search did not reach this budget, and the controller of the "
                  "largest smaller force budget it reached meets it: a bound on the limit, "
                  "carried."]
    lines += [
        "",
        "### Where the trucks lie",
        "",
        "Each truck against the limit at its own r.m.s. travel and damper force (the "
        "semi-active trucks' from the design point's fresh realisations). The limit minimises "
        "the axles' DLCs together; their r.m.s., sqrt((DLC_f^2 + DLC_r^2) / 2), is the "
        "figure the share is taken on.",
        "",
        "| truck | DLC front / rear | combined | limit at its travel and force, front / rear "
        "| limit, combined | its share of the limit's reduction from passive |",
        "|---|---|---|---|---|---|",
    ]
    base = combined_dlc(pas["dlc"])
    for name, label in (("passive", "passive"), ("semiactive", "semi-active"),
                        ("fair", "semi-active, fair travel")):
        if name not in a["points"]:
            continue
        point = a["points"][name]
        limit = point["figures"]["dlc"]
        dlc = pas["dlc"] if name == "passive" else a["simulated"][name]["dlc"]
        room = base - combined_dlc(limit)
        share = (f"{100 * (base - combined_dlc(dlc)) / room:.0f} %"
                 if room > 0 and point["reached"] else "-")
        lines.append(f"| {label} | {dlc[0]:.4f} / {dlc[1]:.4f} | {combined_dlc(dlc):.4f} | "
                     f"{limit[0]:.4f} / {limit[1]:.4f} | {combined_dlc(limit):.4f} | {share} |")
    lines += ["", "![active limit](active_limit.png)", ""]
    return lines


def _seed_section(result) -> list[str]:
    lines = ["## GA seeds: the spread of the gains and of the gain", "",
             "Each seed's GA optimised the gains on its training roads; each seed's gains then "
             "drove the same fresh roads at the design speed.", "",
             "| optimisation | seed | gains | feasible in training | DLC change front | DLC "
             "change rear | road-stress change rear | travel change front / rear |",
             "|---|---|---|---|---|---|---|---|"]
    for label, runs in (("free", result.seeds), ("fair travel", result.fair["runs"])):
        for r in runs:
            c = r["change"]
            lines.append(f"| {label} | {r['seed']} | {_gains(r['gains'])} | "
                         f"{'yes' if r['feasible'] else 'no'} | "
                         f"{_change(c['dlc_f'])} | {_change(c['dlc_r'])} | "
                         f"{_change(c['road_stress_r'])} | {_pct(c['travel_rms_f']['change'])} / "
                         f"{_pct(c['travel_rms_r']['change'])} |")
    for label, runs in (("free", result.seeds), ("fair-travel", result.fair["runs"])):
        f = [r["change"]["dlc_f"]["change"] for r in runs]
        r_ = [r["change"]["dlc_r"]["change"] for r in runs]
        lines.append("")
        lines.append(f"Spread of the {label} gain over {len(runs)} seeds: DLC front "
                     f"{_pct(min(f))} to {_pct(max(f))}, rear {_pct(min(r_))} to "
                     f"{_pct(max(r_))}.")
    lines.append("")
    return lines


def _lag_section(result) -> list[str]:
    row = result.lags["row"]
    lines = ["## The valve's lag", "",
             f"The chosen gains (seed {result.semiactive['seed']}, optimised at a "
             f"{result.semiactive['damper_lag'] * 1e3:g} ms lag) at each lag, on the same fresh "
             "roads at the design speed:", "",
             "| lag [ms] | DLC change front | DLC change rear | road-stress change rear | "
             "a_w change |", "|---|---|---|---|---|"]
    for ms in result.lags["ms"]:
        c = row["change"][f"lag_{ms:g}"]
        lines.append(f"| {ms:g} | {_change(c['dlc_f'])} | {_change(c['dlc_r'])} | "
                     f"{_change(c['road_stress_r'])} | {_change(c['ride_rms_w'])} |")
    lines.append("")
    return lines


def _map_section(result) -> list[str]:
    lines = ["## Off the design point", "",
             f"The design's gains on every road, speed and load, each corner on "
             f"{result.settings['map_realizations']} fresh realisations: the paired DLC change "
             "front / rear with its 95 % interval. Marked (*) where the gain falls short (an "
             "interval that does not exclude no change, or under "
             f"{result.settings['kept_share'] * 100:g} % of the design point's reduction on "
             "either axle).", ""]
    speeds = sorted({c["speed_kmh"] for c in result.map})
    for load in dict.fromkeys(c["load"] for c in result.map):
        lines += [f"### {load}", "",
                  "| road | " + " | ".join(f"{v:g} km/h" for v in speeds) + " |",
                  "|---|" + "---|" * len(speeds)]
        for road in dict.fromkeys(c["road"] for c in result.map):
            cells = []
            for v in speeds:
                c = next(x for x in result.map
                         if x["road"] == road and x["load"] == load and x["speed_kmh"] == v)
                mark = " (*)" if c["short"] else ""
                cells.append(f"{_change(c['change']['dlc_f'])} / "
                             f"{_change(c['change']['dlc_r'])}{mark}")
            lines.append(f"| {road} | " + " | ".join(cells) + " |")
        lines.append("")
    if result.reoptimized:
        lines += ["### Re-optimised where it mattered", "",
                  "The GA again at each load and speed that fell short (at its worst class), "
                  "the new gains judged there on the same fresh roads as the design's.", "",
                  "| corner | re-optimised gains | DLC change, design gains | DLC change, "
                  "re-optimised | road-stress change rear, design / re-optimised |",
                  "|---|---|---|---|---|"]
        for r in result.reoptimized:
            d, n = r["change"]["semiactive"], r["change"]["reoptimized"]
            lines.append(f"| {r['road']} {r['speed_kmh']:g} km/h {r['load']} | "
                         f"{_gains(r['gains'])} | {_change(d['dlc_f'])} / {_change(d['dlc_r'])}"
                         f" | {_change(n['dlc_f'])} / {_change(n['dlc_r'])} | "
                         f"{_change(d['road_stress_r'])} / {_change(n['road_stress_r'])} |")
        lines.append("")
    elif any(c["short"] for c in result.map):
        lines += ["Corners fell short, and none was re-optimised (--reoptimize 0).", ""]
    else:
        lines += ["No corner fell short: no re-optimisation was needed.", ""]
    lines += _homogeneity(result)
    return lines


def _homogeneity(result) -> list[str]:
    """How far the classes' changes differ at each load and speed: the law's coefficient is a
    ratio of velocities, so a rougher class (the same realisations scaled) scales the whole
    response until the force limit or lift-off binds."""
    spread = {}
    for c in result.map:
        key = (c["load"], c["speed_kmh"])
        for f in ("dlc_f", "dlc_r"):
            v = c["change"][f]["change"]
            lo, hi = spread.get(key, (v, v))
            spread[key] = (min(lo, v), max(hi, v))
    roads = {c["road"] for c in result.map}
    if len(roads) < 2:
        return []
    worst = max(spread.items(), key=lambda kv: kv[1][1] - kv[1][0])
    (load, kmh), (lo, hi) = worst
    return [f"Across the {len(roads)} classes the changes differ by at most "
            f"{100 * (hi - lo):.2f} percentage points at one load and speed ({load}, "
            f"{kmh:g} km/h): the law's coefficient is a ratio of velocities and the springs are "
            f"linear, so a rougher class, the same realisations scaled, scales the whole "
            f"response; only the dampers' force limit and lift-off break that.", ""]


def _annex_limits(result) -> str:
    """Annex II's three limits as the record's verdicts hold them."""
    c = result.failsafe[0]["checks"]
    ratio = c["dampers_removed"]["limit"] / c["damping"]["value"] if c["damping"]["value"] else 0
    return (f"the mean damping ratio D above {c['damping']['limit']:g}, D with the dampers "
            f"removed at most {100 * ratio:.0f} % of D, and the body frequency over the driving "
            f"axle at most {c['frequency']['limit_hz']:g} Hz")


def _measured(value, fmt: str = ".3f") -> str:
    """An Annex II figure, or "not measured" where no test could measure it."""
    return "not measured" if value is None else format(value, fmt)


def _failsafe_section(result) -> list[str]:
    if not result.failsafe:
        return []
    lines = ["## Fail-safe: Directive 96/53/EC Annex II", "",
             f"The Annex's conditions, read as written: {_annex_limits(result)}.", "",
             "| truck | frequency [Hz] | D | D, dampers removed | verdict | measured from |",
             "|---|---|---|---|---|---|"]
    for f in result.failsafe:
        lines.append(f"| {f['truck']} | {_measured(f['frequency_hz'])} | "
                     f"{_measured(f['damping_mean'])} | {_measured(f['damping_removed'])} | "
                     f"{verdict_label(f)} {verdict_why(f)} | {f.get('measurement', '-')} |")
    lines.append("")
    return lines


def _published_section(result) -> list[str]:
    row = _design_row(result)
    c = row["change"]["semiactive"]
    cf = row["change"]["fair"]
    a = result.active
    lag0 = result.lags["row"]["change"].get("lag_0")
    lines = ["## Against the published figures", "",
             "- **Dynamic tyre force, Valasek et al. (1997, *Vehicle System Dynamics* 27, "
             "289-303)**: heavy-vehicle simulations with ground-hook control lower the dynamic "
             "tyre force by up to about 20 %, read as a DLC reduction between 15 % and 25 %. "
             "This run, per speed and axle:"]
    for r in result.speeds:
        for f, axle in (("dlc_f", "front"), ("dlc_r", "rear")):
            key = f"{r['speed_kmh']:g} km/h {f}"
            lines.append(f"  - {r['speed_kmh']:g} km/h, {axle}: "
                         f"{_change(r['change']['semiactive'][f])}: {result.published[key]}.")
    close = [abs(cf[f]["change"]) <= CLOSE_BAND for f in ("dlc_f", "dlc_r")]

    def predicted(axle):
        from halftruck.model.spectral import gaussian_figures  # the formula's one home

        def factor(truck):
            dlc = [row["figures"][truck][f"dlc_{a}"]["mean"] for a in "fr"]
            return gaussian_figures(dlc, (0.0, 0.0), (1.0, 1.0), 1.0)[f"road_stress_{axle}"]
        return factor("semiactive") / factor("passive") - 1.0

    lines += [
        f"- **At equal travel, Yi, Wargelin and Hedrick (1992, rig tests)**: semi-active tyre "
        f"forces \"close to that of the best passive suspension\", read as a DLC change within "
        f"+-{CLOSE_BAND * 100:g} %. With the passive truck's r.m.s. travel as a limit the DLC "
        f"changes by {_change(cf['dlc_f'])} front and {_change(cf['dlc_r'])} rear at "
        f"{row['speed_kmh']:g} km/h: "
        + ("close, as published" if all(close) else "not close: a real reduction remains"
           if all(cf[f]["ci95"][1] < -CLOSE_BAND for f in ("dlc_f", "dlc_r"))
           else "close on one axle only") + ".",
        f"- **The road's view, Cebon (1999, *Handbook of Vehicle-Road Interaction*)**: for "
        f"Gaussian loads the fourth-power law gives the road-stress factor 1 + 6 DLC^2 + 3 "
        f"DLC^4; from the pooled DLCs it predicts {_pct(predicted('f'))} front and "
        f"{_pct(predicted('r'))} rear. Simulated: "
        f"{_change(c['road_stress_f'])} front and {_change(c['road_stress_r'])} rear, while the "
        f"study's road damage index (the tyre spring force to the fourth, not the load on the "
        f"road) changes by {_change(c['road_damage'])}.",
    ]
    semi_pt = a["points"].get("semiactive")
    if semi_pt is not None:
        limit = semi_pt["figures"]["dlc"]
        sim = a["simulated"]["semiactive"]["dlc"]
        lines.append(
            f"- **Against the active limit, Hrovat (1997, *Automatica* 33, 1781-1817)**: at the "
            f"semi-active truck's own r.m.s. travel and damper force an ideal linear actuator "
            f"reaches DLC {limit[0]:.4f} front and {limit[1]:.4f} rear, against the semi-active "
            f"truck's {sim[0]:.4f} and {sim[1]:.4f} and the passive optimum's "
            f"{a['passive']['dlc'][0]:.4f} and {a['passive']['dlc'][1]:.4f}.")
    if lag0 is not None and "lag_15" in result.lags["row"]["change"]:
        l15 = result.lags["row"]["change"]["lag_15"]
        kept = [l15[f]["change"] / lag0[f]["change"] if lag0[f]["change"] else None
                for f in ("dlc_f", "dlc_r")]
        lines.append(
            f"- **A real damper**: semi-active valves respond in 10-30 ms (the reading of "
            f"published dampers this study takes). With no lag the chosen gains change the DLC "
            f"by {_change(lag0['dlc_f'])} front and {_change(lag0['dlc_r'])} rear, with 15 ms "
            f"by {_change(l15['dlc_f'])} and {_change(l15['dlc_r'])}: "
            + " and ".join(f"{100 * k:.0f} %" if k is not None else "-" for k in kept)
            + " of the reduction kept.")
    counts: dict = {}
    for corner in result.map:
        for word in corner["published"].values():
            counts[word] = counts.get(word, 0) + 1
    if counts:
        lines.append(
            f"- **Off the design point, against Valasek et al.'s 15-25 %**: of "
            f"{sum(counts.values())} axle-corners of the map ({len(result.map)} corners, two "
            f"axles), " + ", ".join(f"{n} {w}" for w, n in sorted(counts.items())) + ".")
    verdicts = {f["truck"]: f for f in result.failsafe}
    if verdicts:
        lines.append(
            f"- **Fail-safe, against Annex II's own limits** ({_annex_limits(result)}): "
            + "; ".join(
                f"{name}: {verdict_label(v)} (D {_measured(v['damping_mean'])}, "
                f"{_measured(v['frequency_hz'], '.2f')} Hz)" for name, v in verdicts.items())
            + ".")
    lines.append("")
    return lines


def report_text(result) -> str:
    st = result.settings
    p = result.passive["params"]
    lo, hi = result.semiactive["limits"]
    row = _design_row(result)
    c = row["change"]["semiactive"]
    lines = [
        "# Semi-active dampers against the best passive design and the active limit",
        "",
        f"Road {st['road']}, static deflection limit s = {st['s']:g} m, design speed "
        f"{st['design_speed']:g} km/h, the loaded truck as the base parameters give it.",
        "",
        "## What the road sees",
        "",
        f"At {row['speed_kmh']:g} km/h the semi-active truck changes the fourth-power "
        f"road-stress factor by {_change(c['road_stress_f'])} front and "
        f"{_change(c['road_stress_r'])} rear. The study's road damage index changes by "
        f"{_change(c['road_damage'])}; the DLC by {_change(c['dlc_f'])} front and "
        f"{_change(c['dlc_r'])} rear; a_w by {_change(c['ride_rms_w'])}; the r.m.s. travel by "
        f"{_change(c['travel_rms_f'])} front and {_change(c['travel_rms_r'])} rear; lift-off "
        f"rear by {_change(c['liftoff_r'])}.",
        "",
        "## The trucks",
        "",
        f"**Passive** (the exact stationary optimum of road damage, linear springs and dampers): "
        f"k_sf = {p['k1']:.4g} N/m, k_sr = {p['k3']:.4g} N/m, c_sf = {p['c_sf']:.4g} N s/m, "
        f"c_sr = {p['c_sr']:.4g} N s/m; exact road damage "
        f"{result.passive['road_damage_exact']:.4e} N^4 at the design speed.",
        "",
        f"**Semi-active**: the same springs, dampers whose coefficient the hybrid law sets "
        f"within [{lo:g}, {hi:g}] N s/m (the passive problem's own damper bounds) behind the "
        f"valve's first-order lag, gains optimised by the GA on road damage from seeds "
        f"{st['seeds']}; seed {result.semiactive['seed']}'s (the least optimised objective of "
        f"those feasible in training) are judged: {_gains(result.semiactive['gains'])}.",
        "",
        f"**Semi-active, fair travel**: the GA with the passive truck's exact r.m.s. travel "
        f"({result.fair['travel_rms_limit'][0] * 1e3:.3f} mm front, "
        f"{result.fair['travel_rms_limit'][1] * 1e3:.3f} mm rear) as a limit; seed "
        f"{result.fair['seed']}'s gains: {_gains(result.fair['gains'])}.",
        "",
        "## The trucks on the design road",
        "",
    ]
    lines += _speed_tables(result)
    lines += _active_section(result)
    lines += _seed_section(result)
    lines += _lag_section(result)
    lines += _map_section(result)
    lines += _failsafe_section(result)
    lines += _published_section(result)
    return "\n".join(lines)


def active_limit_figure(result):
    """The active limit's curves (DLC against r.m.s. force per axle, one per travel budget of
    the surface) with the passive and semi-active trucks marked."""
    from matplotlib.figure import Figure
    a = result.active
    fig = Figure(figsize=(9, 4), layout="constrained")
    for j, axle in enumerate(("front", "rear")):
        ax = fig.add_subplot(1, 2, j + 1)
        for t, row in zip(a["travel_multiples"], a["surface"]):
            reached = [pt for pt in row if pt["reached"]]
            ax.plot([pt["figures"]["force"][j] / 1e3 for pt in reached],
                    [pt["figures"]["dlc"][j] for pt in reached], marker=".",
                    lw=2.0 if t == 1.0 else 1.0, label=f"limit, {t:g} x passive travel")
        ax.plot(a["passive"]["force"][j] / 1e3, a["passive"]["dlc"][j], "ks", label="passive")
        for name, marker, label in (("semiactive", "r^", "semi-active"),
                                    ("fair", "gv", "semi-active, fair travel")):
            if name in a["simulated"]:
                sim = a["simulated"][name]
                ax.plot(sim["force"][j] / 1e3, sim["dlc"][j], marker, label=label)
        ax.set_xlabel(f"r.m.s. actuator / damper force, {axle} [kN]")
        ax.set_ylabel(f"DLC {axle}")
        ax.grid(True, alpha=0.3)
        if j == 0:
            ax.legend(fontsize=8)
    return fig


def write_semiactive(out_dir: Path, result) -> None:
    write_json(Path(out_dir) / "semiactive.json", result.to_dict())
    atomic_write(Path(out_dir) / "report.md", report_text(result))
    save_figure(active_limit_figure(result), Path(out_dir) / "active_limit.png")


def summary_text(result, out_dir: Path) -> str:
    c = _design_row(result)["change"]["semiactive"]
    return (f"semi-active vs passive at {_design_row(result)['speed_kmh']:g} km/h: road stress "
            f"rear {_change(c['road_stress_r'])}, DLC front {_change(c['dlc_f'])}, rear "
            f"{_change(c['dlc_r'])}, a_w {_change(c['ride_rms_w'])}; wrote "
            f"{Path(out_dir) / 'report.md'}")
