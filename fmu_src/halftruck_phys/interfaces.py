"""The FMUs' variables: one table per FMU, from which the slave declares them and the build
writes their units (``UnitDefinitions``) into ``modelDescription.xml``.

Each catalogue vehicle but the study's has an FMU of its own (:mod:`.vehicle_fmu`). Three FMUs
make the co-simulated truck: ``HalfTruck`` (the vehicle, :mod:`.model`), ``Road``
(its road as a signal source, :class:`.components.RoadModel`) and ``Controller`` (the
semi-active damper law, :class:`.components.ControllerModel`). Every unit comes from its one
home: the parameter table (:data:`.parameters.PARAMETERS`), the truck's
:data:`.model.OUTPUTS` and :data:`.model.INPUTS`, and the components' tables.
"""

from __future__ import annotations

from dataclasses import dataclass

#: A value reference this far above a variable's stands for its first time derivative between
#: the FMU's status shim and its slave (fmi2SetRealInputDerivatives, fmi2GetRealOutputDerivatives
#: pass through pythonfmu as fmi2SetReal and fmi2GetReal of these).
DERIVATIVE_VR_OFFSET = 1 << 24


#: Every unit symbol a variable uses -> its SI base-unit exponents (FMI 2.0 ``BaseUnit``:
#: kg, m, s, A, K, mol, cd, rad). Cycles are counts ("1/m" is cycles per metre). The ISO 2631-1
#: dose value's m/s^1.75 has no integer exponents, which ``BaseUnit`` requires: it is declared
#: without one (``None``).
BASE_UNITS: dict[str, dict[str, int] | None] = {
    "1": {},
    "1/m": {"m": -1},
    "Hz": {"s": -1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.s/m": {"kg": 1, "s": -1},
    "N/m": {"kg": 1, "s": -2},
    "N/m3": {"kg": 1, "m": -2, "s": -2},
    "N4": {"kg": 4, "m": 4, "s": -8},
    "Pa": {"kg": 1, "m": -1, "s": -2},
    "kg": {"kg": 1},
    "kg.m2": {"kg": 1, "m": 2},
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s1.75": None,
    "m/s2": {"m": 1, "s": -2},
    "m2": {"m": 2},
    "m2/m": {"m": 1},
    "m3": {"m": 3},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "s": {"s": 1},
}
#: Display units: unit -> {display unit: factor} (display value = factor x value).
DISPLAY_UNITS: dict[str, dict[str, float]] = {"m/s": {"km/h": 3.6}, "Pa": {"bar": 1e-5}}
#: The variables shown in a display unit by default: name -> display unit.
VARIABLE_DISPLAY_UNITS: dict[str, str] = {"V": "km/h"}


@dataclass(frozen=True)
class Variable:
    """One FMI scalar variable.

    Parameters
    ----------
    name : str
        FMI name (also the model's parameter, input or output name).
    causality : str
        ``parameter``, ``input`` or ``output``.
    kind : str
        ``real``, ``integer``, ``boolean`` or ``string``.
    unit : str
        Unit symbol (empty for non-Real variables).
    description : str
        What it is, with its allowed range for a parameter.
    variability : str
        ``fixed`` (parameters), ``continuous`` or ``discrete``.
    derivative : bool
        An input whose first time derivative the FMU honours (fmi2SetRealInputDerivatives),
        or an output whose first derivative it gives (fmi2GetRealOutputDerivatives).
    """

    name: str
    causality: str
    kind: str
    unit: str
    description: str
    variability: str
    derivative: bool = False


@dataclass(frozen=True)
class Interface:
    """One FMU: its model identifier, description, model class and variables in declaration
    order (value reference = position; ``error_code`` follows them)."""

    name: str
    description: str
    model: str
    variables: tuple

    @property
    def takes_input_derivatives(self) -> bool:
        return any(v.derivative for v in self.variables if v.causality == "input")

    @property
    def gives_output_derivatives(self) -> bool:
        return any(v.derivative for v in self.variables if v.causality == "output")


def _parameters(names=None, specs=None) -> list[Variable]:
    from .parameters import PARAM_BY_NAME, PARAMETERS

    if specs is None:
        specs = PARAMETERS if names is None else [PARAM_BY_NAME[n] for n in names]
    return [Variable(s.name, "parameter", s.kind, s.unit if s.kind == "real" else "",
                     f"{s.description}{f' [{s.unit}]' if s.unit else ''}; allowed {s.allowed()}",
                     "fixed") for s in specs]


def _outputs(table: dict, derivative: bool = False) -> list[Variable]:
    return [Variable(name, "output", "real", unit, f"{text} [{unit}]", "continuous", derivative)
            for name, (unit, text) in table.items()]


def _build() -> dict[str, Interface]:
    from . import components as C
    from . import model as M

    truck_inputs = [Variable(name, "input", "real", unit, f"{text} [{unit}]",
                             "continuous" if name in M.ROAD_INPUTS else "discrete",
                             name in M.ROAD_INPUTS)
                    for name, (unit, text, _start) in M.INPUTS.items()]
    controller_inputs = [Variable(name, "input", "real", unit, f"{text} [{unit}]", "continuous")
                         for name, (unit, text, _start) in C.CONTROLLER_INPUTS.items()]
    return {
        "HalfTruck": Interface(
            "HalfTruck",
            "4-DOF half truck (bounce, pitch, two unsprung masses) with cubic nonlinear "
            "suspension springs, passive or semi-active dampers and linear damped tyres, on a "
            "sine, bump, random, ISO 8608, measured or external road; running road-damage, "
            "ISO 2631-1 weighted comfort, dynamic-load and fourth-power road-stress indices.",
            "HalfTruckModel",
            tuple(_parameters() + _outputs(M.OUTPUTS) + truck_inputs)),
        "Road": Interface(
            "Road",
            "The half truck's road as a signal: elevation and vertical velocity under the "
            "front wheel and, a wheelbase later, under the rear (sine, bump, random, ISO 8608 "
            "with its seed, or a measured profile).",
            "RoadModel",
            tuple(_parameters(C.ROAD_PARAMETERS) + _outputs(C.ROAD_OUTPUTS, derivative=True))),
        "Controller": Interface(
            "Controller",
            "Semi-active damper controller: the hybrid sky-hook/ground-hook law c = "
            "clip((G_sky v_s - G_gnd v_u) / (v_s - v_u), c_min, c_max) per axle.",
            "ControllerModel",
            tuple(_parameters(C.CONTROLLER_PARAMETERS) + controller_inputs
                  + _outputs(C.CONTROLLER_OUTPUTS))),
        **{ident: _vehicle_interface(ident) for ident in _vehicle_fmus()},
    }


def _vehicle_fmus() -> dict:
    from .vehicle_fmu import VEHICLE_FMUS

    return VEHICLE_FMUS


def _vehicle_interface(ident: str) -> Interface:
    """A catalogue vehicle's FMU (:mod:`.vehicle_fmu`): per-axle outputs, its seat's."""
    from . import vehicle_fmu as F
    from .catalogue import vehicle

    v = vehicle(F.VEHICLE_FMUS[ident])
    return Interface(
        ident,
        f"{v.title}: its {len(v.axles)} axles' wheel loads and indices and its seat's comfort, "
        f"on a bump or an ISO 8608 road (halftruck_phys.vehicle_model).",
        f"{ident}Model",
        tuple(_parameters(specs=F.parameter_specs())
              + _outputs(F.output_table(F.VEHICLE_FMUS[ident]))))


_interfaces: dict | None = None


def interfaces() -> dict[str, Interface]:
    """Every FMU's :class:`Interface` by model identifier (built once)."""
    global _interfaces
    if _interfaces is None:
        _interfaces = _build()
    return _interfaces


def interface(name: str) -> Interface:
    return interfaces()[name]
