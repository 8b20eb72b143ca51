"""The vehicle catalogue: the study's half truck and real trucks, each with its sources.

* ``study``: the seed study's two-axle half truck, built from the parameter table
  (:mod:`halftruck_phys.parameters`, the one home of its values), so ``--set`` changes it as
  it changes the FMU;
* ``rigid2``, ``rigid3``, ``artic5``: TOML files in ``halftruck_phys/vehicles/``, in the form a
  user's own vehicle file takes (docs/vehicles.md), each value with its source.

A name that is not in the catalogue is read as the path of a TOML file.
"""

from __future__ import annotations

import json
import os

from .loading import tare_body
from .parameters import SPRING_AIR, defaults
from .vehicle import (Axle, Payload, Seat, Suspension, Unit, Vehicle, VehicleError,
                      vehicle_from_table)

FOLDER = os.path.join(os.path.dirname(os.path.abspath(__file__)), "vehicles")
#: The catalogue's names, the study's first.
NAMES = ("study", "rigid2", "rigid3", "artic5")


#: The catalogue's tables as JSON, which the FMU build writes beside the TOML files: a host's
#: Python may lack tomllib (3.10), and JSON every Python reads.
CATALOGUE_JSON = "catalogue.json"


def catalogue_tables() -> dict:
    """The catalogue files' tables (name -> the TOML file's table), from the TOML files."""
    import tomllib

    tables = {}
    for name in NAMES[1:]:
        with open(os.path.join(FOLDER, f"{name}.toml"), "rb") as f:
            tables[name] = tomllib.load(f)
    return tables


def _read_catalogue() -> dict:
    """The catalogue's tables, read once when this module is imported: an FMU's resource
    folder, where the package lives, can be gone by the time a later instance in the same
    process asks for a vehicle (the package stays imported from the first one's folder).
    Inside an FMU from its JSON copy, else from the TOML files."""
    path = os.path.join(FOLDER, CATALOGUE_JSON)
    if os.path.isfile(path):
        with open(path, encoding="utf-8") as f:
            return json.load(f)
    return catalogue_tables()


_TABLES = _read_catalogue()


def study_vehicle(p: dict | None = None) -> Vehicle:
    """The study's half truck for the parameters ``p`` (the defaults where missing).

    The parameters give the laden body (``m_s``, ``I_s``, ``a1``, ``a2``) and the payload in
    it; the unit's tare values follow by the rule of :mod:`halftruck_phys.loading`, so the
    vehicle at full load is the parameters' body. The unit's axis has its origin at the laden
    CG (the front axle at ``-a1``, the rear at ``a2``).
    """
    p = {**defaults(), **(p or {})}
    m_p, x_p, length = float(p["payload"]), float(p["payload_x"]), float(p["payload_length"])
    m_e, x_e, i_e = tare_body(p)

    def suspension(axle: str, k: str, k3: str, c: str) -> Suspension:
        air = int(p[f"spring_{axle}"]) == SPRING_AIR
        return Suspension(spring="air" if air else "steel", k=float(p[k]), k3=float(p[k3]),
                          damping=float(p[c]), air_area=float(p[f"air_area_{axle}"]),
                          air_area_slope=float(p[f"air_area_slope_{axle}"]),
                          air_volume=float(p[f"air_volume_{axle}"]),
                          air_reservoir=float(p[f"air_reservoir_{axle}"]),
                          air_pipe_diameter=float(p[f"air_pipe_diameter_{axle}"]),
                          air_pipe_length=float(p[f"air_pipe_length_{axle}"]))

    axles = (Axle("front", "body", -float(p["a1"]), float(p["m_uf"]), float(p["k_tf"]),
                  float(p["c_tf"]), 2, suspension("f", "k1", "k2", "c_sf")),
             Axle("rear", "body", float(p["a2"]), float(p["m_ur"]), float(p["k_tr"]),
                  float(p["c_tr"]), 4, suspension("r", "k3", "k4", "c_sr"), drive=True))
    return Vehicle(
        name="study", title="the seed study's two-axle half truck (its Tables 1, 3 and 4)",
        units=(Unit("body", m_e, i_e, x_e, Payload(m_p, length, x_p)),), hitches=(),
        axles=axles, seat=Seat("body", at_cg=True),
        sources={"units": "the study's Table 1 (laden body) and the payload parameters",
                 "axles": "the study's Tables 1 and 4",
                 "seat": "the study's comfort point: the sprung mass's CG (at each load case)"})


def read_vehicle_file(path: str, name: str | None = None) -> Vehicle:
    """The vehicle of TOML file ``path``.

    Raises
    ------
    VehicleError
        When the file cannot be read, is not TOML, or describes no valid vehicle (the message
        names the file and the field).
    """
    import tomllib

    name = name or os.path.splitext(os.path.basename(path))[0]
    try:
        with open(path, "rb") as f:
            table = tomllib.load(f)
    except OSError as e:
        raise VehicleError(f"vehicle file {path}: {e.strerror or e}") from None
    except tomllib.TOMLDecodeError as e:
        raise VehicleError(f"vehicle file {path} is not TOML: {e}") from None
    return vehicle_from_table(table, name, where=f"vehicle file {path}")


def vehicle(name_or_path: str, p: dict | None = None) -> Vehicle:
    """The catalogue's vehicle ``name_or_path``, or the vehicle of that TOML file; ``p`` (the
    parameter table's values) applies to ``study`` only."""
    if name_or_path == "study":
        return study_vehicle(p)
    if name_or_path in NAMES:
        return vehicle_from_table(_TABLES[name_or_path], name_or_path,
                                  where=f"catalogue vehicle {name_or_path}")
    if not os.path.isfile(name_or_path):
        raise VehicleError(f"vehicle {name_or_path!r} is neither a catalogue vehicle "
                           f"({', '.join(NAMES)}) nor a file")
    return read_vehicle_file(name_or_path)
