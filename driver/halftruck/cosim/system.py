"""The co-simulated truck: its components, their parameters and their connections.

One home for the system's wiring: the SSP writer, the Python master, the C master's plan and
the libcosim host all take it from :func:`truck_system`. The road FMU gives the elevation and
vertical velocity under each wheel to the truck's external-road inputs (``road = 6``); with a
controller, the truck gives it the body and unsprung velocities and takes its damper
coefficients (``damping = 1``)::

    Road.y_rf, v_rf, y_rr, v_rr  ->  HalfTruck.y_rf_in, v_rf_in, y_rr_in, v_rr_in
    HalfTruck.v_sf, v_sr, v_uf, v_ur  ->  Controller.v_sf, v_sr, v_uf, v_ur
    Controller.c_sf, c_sr  ->  HalfTruck.c_sf_in, c_sr_in
"""

from __future__ import annotations

from dataclasses import dataclass, field

from halftruck_phys.components import CONTROLLER_PARAMETERS, ROAD_PARAMETERS
from halftruck_phys.parameters import (DAMPING_EXTERNAL, PARAM_BY_NAME, ROAD_EXTERNAL,
                                       TABLE4_NONLINEAR)

from halftruck.core.errors import HalftruckError

#: Element names of the system (SSP ``Component`` names), each the FMU of its model identifier.
TRUCK, ROAD, CONTROLLER = "HalfTruck", "Road", "Controller"

#: Road outputs -> truck inputs.
ROAD_CONNECTIONS = (("y_rf", "y_rf_in"), ("v_rf", "v_rf_in"), ("y_rr", "y_rr_in"),
                    ("v_rr", "v_rr_in"))
#: Truck outputs -> controller inputs, and controller outputs -> truck inputs.
SENSOR_CONNECTIONS = (("v_sf", "v_sf"), ("v_sr", "v_sr"), ("v_uf", "v_uf"), ("v_ur", "v_ur"))
COMMAND_CONNECTIONS = (("c_sf", "c_sf_in"), ("c_sr", "c_sr_in"))


@dataclass(frozen=True)
class Connection:
    """``start_element.start_connector -> end_element.end_connector`` (an output to an input)."""

    start_element: str
    start_connector: str
    end_element: str
    end_connector: str


@dataclass
class System:
    """Components (element name -> parameter values) and connections, in stepping order."""

    parameters: dict = field(default_factory=dict)
    connections: list = field(default_factory=list)
    name: str = "HalfTruckOnRoad"

    @property
    def elements(self) -> list[str]:
        return list(self.parameters)

    def inputs_of(self, element: str) -> list[Connection]:
        return [c for c in self.connections if c.end_element == element]


def truck_system(truck: dict | None = None, road: dict | None = None,
                 controller: dict | None = None) -> System:
    """The truck on its road FMU, with the controller FMU when ``controller`` is given.

    Parameters
    ----------
    truck : dict
        The truck's parameters over the study's Table 4 set-up (default: Table 4). Its road
        parameters (``road``, ``V``, ...) describe the road FMU's road; the truck itself is
        set to ``road = 6`` (external) and, with a controller, ``damping = 1`` (external).
    road : dict
        Further parameters of the road FMU only.
    controller : dict
        The controller's gains and limits (:data:`CONTROLLER_PARAMETERS`); ``None``: no
        controller (the truck's own dampers).
    """
    values = {**TABLE4_NONLINEAR, **(truck or {})}
    for name in values:
        if name not in PARAM_BY_NAME:
            raise HalftruckError(f"unknown truck parameter {name!r}")
    road_values = {name: values[name] for name in ROAD_PARAMETERS if name in values}
    road_values.update(road or {})
    if road_values.get("road", PARAM_BY_NAME["road"].default) == ROAD_EXTERNAL:
        raise HalftruckError("the road FMU makes roads 1 to 5; road = 6 (external) is the "
                             "truck's side of the connection")
    truck_values = {k: v for k, v in values.items() if k not in ROAD_PARAMETERS
                    or k in ("V", "a1", "a2")}
    truck_values["road"] = ROAD_EXTERNAL
    parameters = {ROAD: road_values, TRUCK: truck_values}
    connections = [Connection(ROAD, a, TRUCK, b) for a, b in ROAD_CONNECTIONS]
    if controller is not None:
        unknown = [k for k in controller if k not in CONTROLLER_PARAMETERS]
        if unknown:
            raise HalftruckError(f"unknown controller parameter {unknown[0]!r}; known: "
                                 f"{', '.join(CONTROLLER_PARAMETERS)}")
        c_min = controller.get("c_min", PARAM_BY_NAME["c_min"].default)
        c_max = controller.get("c_max", PARAM_BY_NAME["c_max"].default)
        if not c_min <= c_max:
            raise HalftruckError(f"the controller's c_min = {c_min:g} N.s/m must not exceed its "
                                 f"c_max = {c_max:g} N.s/m")
        truck_values["damping"] = DAMPING_EXTERNAL
        for name in ("c_min", "c_max"):  # the truck clips to the controller's own limits
            if name in controller:
                truck_values[name] = controller[name]
        parameters = {ROAD: road_values, CONTROLLER: dict(controller), TRUCK: truck_values}
        connections += [Connection(TRUCK, a, CONTROLLER, b) for a, b in SENSOR_CONNECTIONS]
        connections += [Connection(CONTROLLER, a, TRUCK, b) for a, b in COMMAND_CONNECTIONS]
    return System(parameters, connections)


def wiring(controller: bool) -> list[Connection]:
    """The connections of the truck's system (with the controller's when ``controller``)."""
    out = [Connection(ROAD, a, TRUCK, b) for a, b in ROAD_CONNECTIONS]
    if controller:
        out += [Connection(TRUCK, a, CONTROLLER, b) for a, b in SENSOR_CONNECTIONS]
        out += [Connection(CONTROLLER, a, TRUCK, b) for a, b in COMMAND_CONNECTIONS]
    return out


def _text(c: Connection) -> str:
    return f"{c.start_element}.{c.start_connector} -> {c.end_element}.{c.end_connector}"


def check_truck_system(system: System, defaults: dict) -> None:
    """Refuse ``system`` unless it is the truck's (what :func:`truck_system` makes): its
    elements, every input connected once to its source and nothing else, the road's geometry
    the truck's, the truck reading its road (and, with the controller, its dampers) from its
    inputs. ``defaults``: element -> its FMU's parameter start values, for what no binding sets.
    A system of another shape would run, but the truck alone could not reproduce it, so its
    coupling error would compare two different set-ups."""
    names = system.elements
    for needed, why in ((TRUCK, "this command runs the truck's systems"),
                        (ROAD, "it drives the truck's road inputs")):
        if needed not in names:
            raise HalftruckError(f"no element named {needed} ({why})")
    extra = [n for n in names if n not in (TRUCK, ROAD, CONTROLLER)]
    if extra:
        raise HalftruckError(f"element {extra[0]!r} is not one of the truck's system "
                             f"({TRUCK}, {ROAD}, {CONTROLLER})")
    expected = wiring(CONTROLLER in names)
    into: dict = {}
    for c in system.connections:
        into.setdefault((c.end_element, c.end_connector), []).append(c)
    for (element, connector), sources in into.items():
        if len(sources) > 1:
            raise HalftruckError(f"{element}.{connector} is connected {len(sources)} times ("
                                 f"{'; '.join(map(_text, sources))}): an input takes one "
                                 f"source")
    for c in system.connections:
        if c not in expected:
            raise HalftruckError(f"connection {_text(c)} is not one of the truck's system; it "
                                 f"connects {'; '.join(map(_text, expected))}")
    for c in expected:
        if c not in system.connections:
            raise HalftruckError(f"{c.end_element}.{c.end_connector} is not connected (the "
                                 f"truck's system connects {_text(c)})")

    def value(element: str, name: str) -> float:
        return float(system.parameters[element].get(name, defaults[element].get(name)))

    for name in ("V", "a1", "a2"):
        road, truck = value(ROAD, name), value(TRUCK, name)
        if abs(road - truck) > 1e-12 * max(abs(road), abs(truck)):  # a converted unit rounds
            unit = PARAM_BY_NAME[name].unit
            raise HalftruckError(f"{ROAD}.{name} = {road:.10g} {unit} but {TRUCK}.{name} = "
                                 f"{truck:.10g} {unit}: the road under the wheels and the "
                                 f"truck must agree")
    if int(value(TRUCK, "road")) != ROAD_EXTERNAL:
        raise HalftruckError(f"{TRUCK}.road = {int(value(TRUCK, 'road'))}: the truck reads "
                             f"{ROAD}.fmu's road only with road = {ROAD_EXTERNAL} (external)")
    if int(value(ROAD, "road")) == ROAD_EXTERNAL:
        raise HalftruckError(f"{ROAD}.road = {ROAD_EXTERNAL}: the road FMU makes roads 1 to 5")
    damping = int(value(TRUCK, "damping"))
    if CONTROLLER in names and damping != DAMPING_EXTERNAL:
        raise HalftruckError(f"{TRUCK}.damping = {damping}: with a {CONTROLLER} the truck "
                             f"takes its damper coefficients from it (damping = "
                             f"{DAMPING_EXTERNAL})")
    if CONTROLLER not in names and damping == DAMPING_EXTERNAL:
        raise HalftruckError(f"{TRUCK}.damping = {DAMPING_EXTERNAL} (external) but the system "
                             f"has no {CONTROLLER} to give the coefficients")


def stepping_order(system: System, method: str) -> list[str]:
    """The order the elements step in: the system's for Jacobi (where it changes nothing);
    for Gauss-Seidel the truck first, then the elements that read inputs, then those that
    read none (the road), so that the truck's step starts from the road at its own start and
    the controller commands from the truck's state at the step's end."""
    if method != "gauss-seidel":
        return list(system.elements)
    rest = [n for n in system.elements if n != TRUCK]
    return ([TRUCK] + [n for n in rest if system.inputs_of(n)]
            + [n for n in rest if not system.inputs_of(n)])


def internal_equivalent(system: System) -> dict:
    """The truck's parameters that make one HalfTruck.fmu run the same system alone: its own
    road (the road FMU's) and, with a controller, the control law inside (``damping = 2``)."""
    p = {k: v for k, v in system.parameters[TRUCK].items()}
    p.update(system.parameters[ROAD])
    if CONTROLLER in system.parameters:
        p.update(system.parameters[CONTROLLER])
        p["damping"] = 2
    return p
