"""A vehicle as data: its units, hitches and axles, read from a TOML table and checked.

A vehicle in the pitch plane is

* **units**: rigid bodies (a rigid truck's body, a tractor, a semitrailer), each with its tare
  mass, its pitch inertia about its own centre of gravity, the CG's position, and the payload
  it carries when laden (a uniform load of a mass and a length, at a position);
* **hitches**: a fifth wheel joining a towed unit's kingpin to a position on the unit ahead.
  It carries vertical (and longitudinal) force; the two units pitch freely about it;
* **axles**: each on one unit, at a position, with its unsprung mass, its tyres (stiffness and
  damping of all the axle's tyres together, and how many there are) and its suspension (a
  steel spring ``k e + k3 e^3`` or a levelled air spring, with a damper).

**Positions.** Every unit has its own axis ``x`` [m], pointing rearward, with its origin where
the description puts it (the front axle, the kingpin): each position of a unit (CG, payload,
axles, hitch points, the seat) is on that axis. Pitch is nose-up positive, so a point ``x``
of a unit that pitches by ``theta`` rises by ``-x theta`` about the origin.

**Load cases.** At load fraction ``phi`` each unit carries ``phi`` times its payload, spread over
the same length at the same place (the rule of :mod:`halftruck_phys.loading`, per unit): its
mass is ``m_e + phi m_p``, its CG the two's centre, its inertia by parallel axes.

Units are SI throughout. This module is data and checks only; the equations are assembled from
it in :mod:`halftruck_phys.assembly`.
"""

from __future__ import annotations

import math
from dataclasses import MISSING, dataclass, field, fields, replace

SPRINGS = ("steel", "air")


class VehicleError(ValueError):
    """A vehicle description that is incomplete or out of range; the message names the field."""


# -- the records ----------------------------------------------------------------------------

@dataclass(frozen=True)
class Payload:
    """The load a unit carries when laden.

    Parameters
    ----------
    mass : float
        Full payload [kg].
    length : float
        Length [m] it is spread over, uniformly (its own inertia ``mass length^2 / 12``).
    x : float
        Position [m] of its centre on the unit's axis.
    """

    mass: float = 0.0
    length: float = 0.0
    x: float = 0.0


@dataclass(frozen=True)
class Unit:
    """A rigid body of the vehicle (tare values: without its payload).

    Parameters
    ----------
    name : str
        Its name (``"body"``, ``"tractor"``, ``"semitrailer"``).
    mass : float
        Tare sprung mass [kg].
    inertia : float
        Tare pitch moment of inertia about its own CG [kg m^2].
    x_cg : float
        Position [m] of the tare CG on the unit's axis.
    payload : Payload
        What it carries when laden.
    """

    name: str
    mass: float
    inertia: float
    x_cg: float
    payload: Payload = field(default_factory=Payload)


@dataclass(frozen=True)
class Hitch:
    """A fifth wheel: the towed unit's kingpin on the towing unit.

    Parameters
    ----------
    name : str
        Its name.
    front : str
        The towing unit.
    x_front : float
        The fifth wheel's position [m] on the towing unit's axis.
    rear : str
        The towed unit.
    x_rear : float
        The kingpin's position [m] on the towed unit's axis.
    """

    name: str
    front: str
    x_front: float
    rear: str
    x_rear: float


@dataclass(frozen=True)
class Suspension:
    """One axle's suspension: all its springs and dampers together.

    Parameters
    ----------
    spring : str
        ``"steel"``: force ``k e + k3 e^3`` at compression ``e`` from its unloaded length;
        ``"air"``: a levelled air spring (at its design height at rest, whatever its load),
        with the parameters of :mod:`halftruck_phys.air_spring`.
    k : float
        Steel: linear stiffness [N/m].
    k3 : float
        Steel: cubic stiffness [N/m^3].
    damping : float
        Viscous damper coefficient [N s/m].
    air_area, air_area_slope, air_volume, air_reservoir, air_pipe_diameter, air_pipe_length
        Air: effective area [m^2], its change per metre of compression [m^2/m], bellows
        volume [m^3], reservoir volume [m^3] (0: none), the pipe's inner diameter and length
        [m].
    """

    spring: str = "steel"
    k: float = 0.0
    k3: float = 0.0
    damping: float = 0.0
    air_area: float = 0.09
    air_area_slope: float = 0.0
    air_volume: float = 0.04
    air_reservoir: float = 0.0
    air_pipe_diameter: float = 0.01
    air_pipe_length: float = 1.0


@dataclass(frozen=True)
class Axle:
    """An axle: its wheels, tyres and suspension.

    Parameters
    ----------
    name : str
        Its name (``"steer"``, ``"drive 1"``).
    unit : str
        The unit it carries.
    x : float
        Its position [m] on that unit's axis.
    unsprung_mass : float
        Axle, wheels and the unsprung share of the suspension [kg].
    tyre_stiffness : float
        Vertical stiffness of all its tyres together [N/m].
    tyre_damping : float
        Their damping [N s/m].
    tyres : int
        How many tyres it has (2 single, 4 dual).
    suspension : Suspension
        Its springs and dampers.
    drive : bool
        Whether it is the (or a) drive axle: the Annex II verdict names it.
    air_suspension : Suspension or None
        Its suspension in the vehicle's ``air`` variant (:func:`variant`).
    valve : str
        Its air spring's levelling valve: the air axles of a unit that name the same valve
        share one (a tandem's or a tridem's bellows: one pressure at rest, their mean height
        held at design height); empty, a valve of its own (the axle at design height).
    """

    name: str
    unit: str
    x: float
    unsprung_mass: float
    tyre_stiffness: float
    tyre_damping: float
    tyres: int
    suspension: Suspension
    drive: bool = False
    #: The axle's suspension in the vehicle's air variant (None: the same as ``suspension``,
    #: as a steer axle that keeps its leaf springs when the drive axles get air).
    air_suspension: Suspension | None = None
    #: The levelling valve of its air spring: air axles of one unit that name the same valve
    #: share it (one pressure at rest, their mean height held); empty: a valve of its own.
    valve: str = ""


@dataclass(frozen=True)
class Seat:
    """Where the driver sits: a position on a unit (the ISO 2631-1 comfort figures' point).

    Parameters
    ----------
    unit : str
        The unit.
    x : float
        The seat's position [m] on the unit's axis.
    at_cg : bool
        Instead, the unit's centre of gravity at each load case (the study's comfort point:
        its sprung mass's CG, which moves with the load).
    """

    unit: str
    x: float = 0.0
    at_cg: bool = False

    def position(self, x_cg: float) -> float:
        """The seat's position [m] on its unit's axis, the unit's CG being at ``x_cg``."""
        return x_cg if self.at_cg else self.x


@dataclass(frozen=True)
class Vehicle:
    """A whole vehicle (see the module).

    Parameters
    ----------
    name : str
        Its catalogue name or file stem.
    title : str
        One line saying what it is.
    units : tuple of Unit
        The towing unit first, each towed unit after the one that tows it.
    hitches : tuple of Hitch
        One per towed unit.
    axles : tuple of Axle
        Front to rear.
    seat : Seat
        The driver's seat.
    sources : dict
        Where each value comes from: a field's path (``"axles.tyre_stiffness"``) to its source.
    """

    name: str
    title: str
    units: tuple
    hitches: tuple
    axles: tuple
    seat: Seat
    sources: dict = field(default_factory=dict)

    def unit(self, name: str) -> Unit:
        for u in self.units:
            if u.name == name:
                return u
        raise KeyError(name)

    @property
    def variants(self) -> tuple:
        """The suspension variants it has: ``("steel",)``, or ``("steel", "air")`` when an
        axle has an air suspension."""
        return ("steel", "air") if any(a.air_suspension for a in self.axles) else ("steel",)

    def axle_positions(self) -> tuple:
        """Each axle's distance [m] behind the first axle along the road (the vehicle level,
        unpitched): what delays each axle's road."""
        origin = {self.units[0].name: 0.0}  # each unit's origin, on the first unit's axis
        for h in self.hitches:
            origin[h.rear] = origin[h.front] + h.x_front - h.x_rear
        xs = [origin[a.unit] + a.x for a in self.axles]
        return tuple(x - xs[0] for x in xs)


def variant(v: Vehicle, name: str) -> Vehicle:
    """``v`` with the suspensions of its variant ``name``: ``"steel"`` (as described) or
    ``"air"`` (each axle's ``air_suspension`` where it has one).

    Raises
    ------
    VehicleError
        When ``v`` has no such variant.
    """
    if name not in v.variants:
        raise VehicleError(f"vehicle {v.name!r} has no {name!r} variant; it has "
                           f"{' and '.join(v.variants)}")
    if name == "steel":
        return v
    axles = tuple(replace(a, suspension=a.air_suspension or a.suspension, air_suspension=None)
                  for a in v.axles)
    return replace(v, axles=axles)


# -- ranges ---------------------------------------------------------------------------------

#: Field -> (lower, upper, lower_open, unit, why). The bounds are wide of any road vehicle and
#: keep the arithmetic finite (as the parameter table's, halftruck_phys.parameters).
RANGES = {
    "units.mass": (0.0, 1e6, True, "kg", ""),
    "units.inertia": (0.0, 1e8, True, "kg.m2", ""),
    "units.x_cg": (-50.0, 50.0, False, "m", ""),
    "units.payload.mass": (0.0, 1e6, False, "kg", ""),
    "units.payload.length": (0.0, 50.0, False, "m", ""),
    "units.payload.x": (-50.0, 50.0, False, "m", ""),
    "hitches.x_front": (-50.0, 50.0, False, "m", ""),
    "hitches.x_rear": (-50.0, 50.0, False, "m", ""),
    "axles.x": (-50.0, 50.0, False, "m", ""),
    "axles.unsprung_mass": (1.0, 1e5, False, "kg", ""),
    "axles.tyre_stiffness": (0.0, 1e9, True, "N/m", ""),
    "axles.tyre_damping": (0.0, 1e7, False, "N.s/m", ""),
    "axles.tyres": (1, 16, False, "", ""),
    "axles.suspension.k": (0.0, 1e9, False, "N/m", ""),
    "axles.suspension.k3": (0.0, 1e20, False, "N/m3", ""),
    "axles.suspension.damping": (0.0, 1e7, False, "N.s/m", ""),
    "axles.suspension.air_area": (1e-3, 1.0, False, "m2", ""),
    "axles.suspension.air_area_slope": (-1.0, 1.0, False, "m2/m", ""),
    "axles.suspension.air_volume": (1e-3, 1.0, False, "m3", ""),
    "axles.suspension.air_reservoir": (0.0, 1.0, False, "m3", ""),
    "axles.suspension.air_pipe_diameter": (1e-3, 0.1, False, "m", ""),
    "axles.suspension.air_pipe_length": (0.01, 20.0, False, "m", ""),
    "seat.x": (-50.0, 50.0, False, "m", ""),
}


def allowed(key: str) -> str:
    """The allowed range of field ``key`` (a :data:`RANGES` key), e.g. ``(0, 1e+09] N/m``."""
    lo, hi, lo_open, unit, _ = RANGES[key]
    return f"{'(' if lo_open else '['}{lo:g}, {hi:g}] {unit}".rstrip()


def _range_problem(path: str, key: str, value) -> str | None:
    lo, hi, lo_open, unit, why = RANGES[key]
    integer = isinstance(lo, int) and isinstance(hi, int)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or (
            integer and not isinstance(value, int)):
        return (f"{path} = {value!r} is not {'an integer' if integer else 'a number'}; "
                f"allowed {allowed(key)}")
    v = float(value)
    if not math.isfinite(v) or v < lo or v > hi or (lo_open and v == lo):
        return f"{path} = {value!r} is outside its range; allowed {allowed(key)}" + (
            f": {why}" if why else "")
    return None


# -- reading a table ------------------------------------------------------------------------

def _record(cls, table, path: str, problems: list, nested=None, key_prefix=""):
    """``cls(**table)`` with each field checked (unknown keys, missing keys, types, ranges);
    problems are appended to ``problems`` and None returned when there is any."""
    nested = nested or {}
    if not isinstance(table, dict):
        problems.append(f"{path} is not a table")
        return None
    names = [f.name for f in fields(cls)]
    required = [f.name for f in fields(cls)
                if f.default is MISSING and f.default_factory is MISSING]
    before = len(problems)
    values = {}
    for key in names:  # in the fields' order, so the first problem is the first field's
        if key not in table:
            if key in required:
                problems.append(f"{path}.{key} is missing")
            continue
        value = table[key]
        sub = f"{path}.{key}"
        if key in nested:
            cls_, sub_nested, prefix = nested[key]
            value = _record(cls_, value, sub, problems, sub_nested, prefix)
        elif f"{key_prefix}{key}" in RANGES:
            problem = _range_problem(sub, f"{key_prefix}{key}", value)
            if problem:
                problems.append(problem)
            elif isinstance(RANGES[f"{key_prefix}{key}"][0], float):
                value = float(value)  # TOML's 4500 is an int: the records hold floats
        elif key == "valve":
            if not isinstance(value, str):
                problems.append(f"{sub} = {value!r} is not text (a valve's name)")
        elif key in ("name", "unit", "front", "rear", "title", "spring"):
            if not isinstance(value, str) or not value.strip():
                problems.append(f"{sub} = {value!r} is not a name (non-empty text)")
        elif key in ("drive", "at_cg"):
            if not isinstance(value, bool):
                problems.append(f"{sub} = {value!r} is not true or false")
        values[key] = value
    for key in table:
        if key not in names:
            problems.append(f"{path}.{key} is not a field of {path.split('[')[0]}; known: "
                            f"{', '.join(names)}")
    if len(problems) > before:
        return None
    return cls(**values)


def vehicle_from_table(table: dict, name: str, where: str | None = None) -> Vehicle:
    """The :class:`Vehicle` a TOML table describes (the catalogue's form, docs/vehicles.md).

    Raises
    ------
    VehicleError
        Naming the first field that is missing, unknown or out of range, and its allowed range
        (after ``where``, the file's path, when given; else the vehicle's name).
    """
    where = where or f"vehicle {name!r}"
    problems: list[str] = []
    if not isinstance(table, dict):
        raise VehicleError(f"{where} is not a table")
    known = ("title", "units", "hitches", "axles", "seat", "sources")
    for key in table:
        if key not in known:
            problems.append(f"{key} is not a field of a vehicle; known: {', '.join(known)}")
    title = table.get("title", name)
    units, hitches, axles = [], [], []
    for i, t in enumerate(_list(table, "units", problems)):
        units.append(_record(Unit, t, f"units[{i}]", problems, {"payload": (Payload, None, "units.payload.")},
                             "units."))
    for i, t in enumerate(_list(table, "hitches", problems, required=False)):
        hitches.append(_record(Hitch, t, f"hitches[{i}]", problems, key_prefix="hitches."))
    for i, t in enumerate(_list(table, "axles", problems)):
        axles.append(_record(Axle, t, f"axles[{i}]", problems,
                             {"suspension": (Suspension, None, "axles.suspension."),
                              "air_suspension": (Suspension, None, "axles.suspension.")},
                             "axles."))
    seat = None
    if "seat" not in table:
        problems.append("seat is missing (a table with unit and x)")
    else:
        seat = _record(Seat, table["seat"], "seat", problems, key_prefix="seat.")
    sources = table.get("sources", {})
    if not isinstance(sources, dict) or not all(isinstance(v, str) for v in sources.values()):
        problems.append("sources is not a table of texts")
    if problems:
        raise VehicleError(f"{where}: {problems[0]}" + (
            f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""))
    vehicle = Vehicle(name=name, title=str(title), units=tuple(units), hitches=tuple(hitches),
                      axles=tuple(axles), seat=seat, sources=dict(sources))
    problems = vehicle_problems(vehicle)
    if problems:
        raise VehicleError(f"{where}: {problems[0]}" + (
            f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""))
    return vehicle


def _list(table: dict, key: str, problems: list, required: bool = True) -> list:
    value = table.get(key, None)
    if value is None:
        if required:
            problems.append(f"{key} is missing (an array of tables, [[{key}]])")
        return []
    if not isinstance(value, list):
        problems.append(f"{key} is not an array of tables ([[{key}]])")
        return []
    return value


# -- the rules a whole vehicle keeps ----------------------------------------------------------

def vehicle_problems(v: Vehicle) -> list[str]:
    """Why ``v`` is not a vehicle the equations can be assembled for (empty when it is)."""
    problems = []
    names = [u.name for u in v.units]
    if not names:
        return ["units is empty: a vehicle has at least one unit"]
    if len(set(names)) != len(names):
        problems.append(f"units: two units share a name ({', '.join(names)})")
    axle_names = [a.name for a in v.axles]
    if len(set(axle_names)) != len(axle_names):
        problems.append(f"axles: two axles share a name ({', '.join(axle_names)})")
    towed = {}
    for i, h in enumerate(v.hitches):
        for end in ("front", "rear"):
            if getattr(h, end) not in names:
                problems.append(f"hitches[{i}].{end} = {getattr(h, end)!r} is not a unit; "
                                f"units: {', '.join(names)}")
        if h.rear in towed:
            problems.append(f"hitches[{i}].rear = {h.rear!r}: the unit is towed by two hitches")
        towed[h.rear] = h.front
    if names[0] in towed:
        problems.append(f"units[0] = {names[0]!r} is towed (hitches): the first unit is the "
                        f"towing one")
    for i, name in enumerate(names[1:], 1):
        if name not in towed:
            problems.append(f"units[{i}] = {name!r} has no hitch: every unit after the first "
                            f"is towed by one ([[hitches]] with rear = {name!r})")
        elif towed[name] in names and names.index(towed[name]) >= i:
            problems.append(f"units[{i}] = {name!r} is towed by {towed[name]!r}, which is "
                            f"listed after it: list each towing unit before the units it tows")
    if problems:
        return problems
    for i, a in enumerate(v.axles):
        if a.unit not in names:
            problems.append(f"axles[{i}].unit = {a.unit!r} is not a unit; units: "
                            f"{', '.join(names)}")
        for key in ("suspension", "air_suspension"):
            s = getattr(a, key)
            if s is None:
                continue
            if s.spring not in SPRINGS:
                problems.append(f"axles[{i}].{key}.spring = {s.spring!r}; allowed: "
                                f"{' or '.join(SPRINGS)}")
            elif s.spring == "steel" and s.k == 0.0 and s.k3 == 0.0:
                problems.append(f"axles[{i}].{key}: a steel spring needs k > 0 or k3 > 0 "
                                f"(both are 0: the axle carries nothing)")
    if v.seat.unit not in names:
        problems.append(f"seat.unit = {v.seat.unit!r} is not a unit; units: {', '.join(names)}")
    for u in v.units:
        p = u.payload
        if p.mass > 0.0 and not u.inertia > 0.0:
            problems.append(f"units {u.name!r}: inertia must be > 0")
    if not v.axles:
        problems.append("axles is empty: a vehicle stands on at least two axles")
    if problems:
        return problems
    # Every unit must stand: a unit with fewer than two supports (its axles and kingpin) at
    # distinct positions can sink or pitch freely unless the units it tows prop it up; the
    # assembly's statics say which (a singular stiffness), here the common case is named.
    supports = {u.name: set() for u in v.units}
    for a in v.axles:
        supports[a.unit].add(a.x)
    for h in v.hitches:
        supports[h.rear].add(h.x_rear)
    lone = [u.name for u in v.units if len(supports[u.name]) == 0]
    if lone:
        problems.append(f"unit {lone[0]!r} has no axle and no kingpin: nothing carries it")
    return problems
