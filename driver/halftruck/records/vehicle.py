"""What ``halftruck vehicle`` tells about a vehicle: its description, static axle loads and
modes per variant and load case, as typed records that serialise to JSON in SI units."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from halftruck.records.serial import jsonable


@dataclass(frozen=True)
class Mode:
    """One mode of the linearised vehicle.

    Attributes
    ----------
    frequency_hz : float
        Undamped natural frequency |lambda| / 2 pi [Hz].
    damping_ratio : float
        -Re(lambda) / |lambda| [1].
    dominant : str
        The coordinate whose motion, weighted by its mass (kinetic energy share), dominates.
    energy_share : float
        That coordinate's share of the mode's kinetic energy [1].
    """

    frequency_hz: float
    damping_ratio: float
    dominant: str
    energy_share: float


@dataclass(frozen=True)
class AxleLoad:
    """One axle's static figures at a load case (SI: N, m, N/m)."""

    axle: str
    unit: str
    position_m: float
    wheel_load_n: float
    suspension_load_n: float
    spring_compression_m: float
    suspension_stiffness_n_per_m: float


@dataclass(frozen=True)
class LoadCase:
    """A variant of the vehicle at a load fraction: its static loads and modes."""

    variant: str
    load: float
    gross_mass_kg: float
    axles: tuple
    hitch_loads_n: tuple
    modes: tuple


@dataclass(frozen=True)
class VehicleSummary:
    """The vehicle's description (as read, SI) and its load cases."""

    name: str
    title: str
    description: dict
    axle_spacing_m: tuple
    cases: tuple
    sources: dict

    def to_dict(self) -> dict:
        return jsonable(dataclasses.asdict(self))
