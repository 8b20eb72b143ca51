"""A vehicle of the catalogue or a user's file, its linearised modes and its summary.

The equations come from the physics' one assembly (:mod:`halftruck_phys.assembly`); this
module only names the vehicle the user asked for, solves the eigenproblem of its linearised
equations and gathers what ``halftruck vehicle`` prints.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from halftruck_phys import catalogue
from halftruck_phys.assembly import (LinearVehicle, StaticsError, linear_vehicle,
                                     loaded_units)
from halftruck_phys.parameters import G
from halftruck_phys.vehicle import Vehicle, VehicleError, variant

from halftruck.core.errors import UsageError
from halftruck.records.vehicle import AxleLoad, LoadCase, Mode, VehicleSummary


class VehicleInputError(UsageError):
    """A vehicle name, file or description the user can fix (one line naming the field)."""


def resolve_vehicle(text: str, params: dict | None = None) -> Vehicle:
    """The vehicle ``text`` names: a catalogue name or a TOML file's path (``params`` apply to
    ``study``).

    Raises
    ------
    VehicleInputError
        Naming the file and field that are wrong, and the allowed range.
    """
    try:
        return catalogue.vehicle(text, params)
    except VehicleError as e:
        raise VehicleInputError(str(e)) from None  # it names the file or the vehicle


def linearised(v: Vehicle, load: float = 1.0) -> LinearVehicle:
    """:func:`halftruck_phys.assembly.linear_vehicle`, its refusals as input errors."""
    try:
        return linear_vehicle(v, load)
    except (StaticsError, ValueError) as e:
        raise VehicleInputError(str(e)) from None


def modes(lin: LinearVehicle) -> list[Mode]:
    """The modes of ``M q'' + C q' + K q = 0`` (one per complex pair, or per real root of an
    overdamped one), slowest first."""
    m = np.asarray(lin.mass)
    c = np.asarray(lin.damping)
    k = np.asarray(lin.stiffness)
    n = len(m)
    a = np.zeros((2 * n, 2 * n))
    a[:n, n:] = np.eye(n)
    a[n:, :n] = -np.linalg.solve(m, k)
    a[n:, n:] = -np.linalg.solve(m, c)
    values, vectors = np.linalg.eig(a)
    out = []
    for lam, vec in zip(values, vectors.T):
        if lam.imag < 0.0:  # one of each complex pair; an overdamped pair's two real roots both
            continue
        shape = vec[:n]
        energy = np.real(np.conj(shape) * (m @ shape))
        total = energy.sum()
        j = int(np.argmax(energy))
        out.append(Mode(frequency_hz=float(abs(lam) / (2.0 * np.pi)),
                        damping_ratio=float(-lam.real / abs(lam)) if abs(lam) > 0 else 0.0,
                        dominant=lin.names[j],
                        energy_share=float(energy[j] / total) if total > 0 else 0.0))
    return sorted(out, key=lambda mode: mode.frequency_hz)


def load_case(v: Vehicle, variant_name: str, load: float) -> LoadCase:
    """Static loads and modes of ``v``'s variant ``variant_name`` at load fraction ``load``."""
    vv = variant(v, variant_name)
    lin = linearised(vv, load)
    s = lin.statics
    axles = tuple(AxleLoad(axle=a.name, unit=a.unit, position_m=x,
                           wheel_load_n=w, suspension_load_n=ws,
                           spring_compression_m=e, suspension_stiffness_n_per_m=k)
                  for a, x, w, ws, e, k in zip(vv.axles, vv.axle_positions(), s.wheel_loads,
                                               s.suspension_loads, s.spring_compressions,
                                               lin.suspension_stiffness))
    mass = sum(u.mass for u in loaded_units(vv, load)) + sum(a.unsprung_mass for a in vv.axles)
    return LoadCase(variant=variant_name, load=load, gross_mass_kg=mass, axles=axles,
                    hitch_loads_n=tuple(s.hitch_loads), modes=tuple(modes(lin)))


def summary(v: Vehicle, loads=(1.0, 0.0), variants=None) -> VehicleSummary:
    """:class:`~halftruck.records.vehicle.VehicleSummary` of ``v``: every variant (or those
    given) laden and unladen (or at ``loads``)."""
    try:
        chosen = tuple(variants or v.variants)
        for name in chosen:
            variant(v, name)
    except VehicleError as e:
        raise VehicleInputError(str(e)) from None
    cases = tuple(load_case(v, name, load) for name in chosen for load in loads)
    description = {"units": [dataclasses.asdict(u) for u in v.units],
                   "hitches": [dataclasses.asdict(h) for h in v.hitches],
                   "axles": [dataclasses.asdict(a) for a in v.axles],
                   "seat": dataclasses.asdict(v.seat)}
    return VehicleSummary(name=v.name, title=v.title, description=description,
                          axle_spacing_m=v.axle_positions(), cases=cases, sources=v.sources)


def summary_text(s: VehicleSummary) -> str:
    """The summary as the terminal shows it (kN and tonnes, Hz and per cent)."""
    lines = [f"{s.name}: {s.title}", ""]
    d = s.description
    for u in d["units"]:
        p = u["payload"]
        lines.append(f"unit {u['name']}: tare {u['mass']:.0f} kg, {u['inertia']:.0f} kg.m2, "
                     f"CG at x = {u['x_cg']:g} m; payload {p['mass']:.0f} kg over "
                     f"{p['length']:g} m at x = {p['x']:g} m")
    for h in d["hitches"]:
        lines.append(f"hitch {h['name']}: {h['rear']} (x = {h['x_rear']:g} m) on "
                     f"{h['front']} (x = {h['x_front']:g} m)")
    for a, x in zip(d["axles"], s.axle_spacing_m):
        sus = a["suspension"]
        spring = (f"steel k {sus['k'] / 1e3:g} kN/m" + (f", k3 {sus['k3']:g} N/m3"
                                                         if sus["k3"] else "")
                  if sus["spring"] == "steel" else f"air A {sus['air_area']:g} m2, "
                  f"V {sus['air_volume'] * 1e3:g} L")
        air = a.get("air_suspension")
        alt = (f"; air variant: A {air['air_area']:g} m2, V {air['air_volume'] * 1e3:g} L, "
               f"c {air['damping'] / 1e3:g} kN.s/m" if air else "")
        lines.append(f"axle {a['name']} ({a['unit']}, x = {a['x']:g} m, {x:.3f} m behind the "
                     f"first): {a['tyres']} tyres {a['tyre_stiffness'] / 1e6:g} MN/m, unsprung "
                     f"{a['unsprung_mass']:g} kg, {spring}, c {sus['damping'] / 1e3:g} kN.s/m"
                     f"{alt}{', drive' if a['drive'] else ''}")
    for case in s.cases:
        lines += ["", f"{case.variant}, load {case.load:g}: {case.gross_mass_kg / 1e3:.2f} t"]
        lines.append("  axle            wheel load   suspension   spring     stiffness")
        for a in case.axles:
            lines.append(f"  {a.axle:14s} {a.wheel_load_n / 1e3:7.2f} kN  "
                         f"{a.wheel_load_n / G / 1e3:5.2f} t  "
                         f"{a.suspension_load_n / 1e3:7.2f} kN  "
                         f"{round(a.spring_compression_m * 1e3, 3) + 0.0:6.1f} mm  "
                         f"{a.suspension_stiffness_n_per_m / 1e3:7.1f} kN/m")
        for name, h in zip([h["name"] for h in d["hitches"]], case.hitch_loads_n):
            lines.append(f"  hitch {name}: {h / 1e3:.2f} kN ({h / G / 1e3:.2f} t)")
        lines.append("  modes: " + ", ".join(
            f"{m.frequency_hz:.2f} Hz ({100 * m.damping_ratio:.0f} %, {m.dominant})"
            for m in case.modes))
    return "\n".join(lines)
