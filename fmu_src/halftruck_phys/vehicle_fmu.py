"""The FMU of a catalogue vehicle: its variables, named per axle, and the model the slave runs.

Each catalogue vehicle but the study's (whose FMU is ``HalfTruck``) is one FMI 2.0
co-simulation FMU, its model identifier the vehicle's name capitalised (``Rigid2``,
``Rigid3``, ``Artic5``). It runs :class:`~halftruck_phys.vehicle_model.VehicleModel`. The
variables are:

* **parameters**: the load case (``load``), the suspension variant (``air_variant``), the speed
  and the road (the parameter table's ``road``: 2 bump or 4 ISO 8608, with their fields), the
  analysed window's ``lead_in``, ``air_n`` and ``solver_step``;
* **outputs per axle** ``<axle>`` (its name, spaces as underscores):
  - ``P_<axle>``: the wheel load on the road;
  - ``F_w_<axle>``: its dynamic part;
  - ``W_<axle>``: the static load;
  - ``dlc_<axle>``, ``road_stress_<axle>``, ``time_in_air_<axle>``, ``max_travel_<axle>``:
    the running indices over the analysed window;
  - ``travel_<axle>``: the suspension's extension from rest;
  - ``damper_force_<axle>``;
* **outputs at the seat**: ``a_seat``, ``a_w`` and their r.m.s. ``ride_rms``, ``ride_rms_w``.

Every Real has its SI unit (:mod:`halftruck_phys.interfaces`).
"""

from __future__ import annotations

from .catalogue import NAMES, vehicle as catalogue_vehicle
from .components import _Component
from .model import ModelError
from .parameters import PARAM_BY_NAME, ParameterError, ParamSpec
from .vehicle import variant
from .vehicle_model import VehicleModel, VehicleModelError

#: The catalogue vehicles with an FMU of this module: model identifier -> vehicle name.
VEHICLE_FMUS = {name.capitalize(): name for name in NAMES if name != "study"}

#: The parameter table's parameters a vehicle FMU takes.
TABLE_PARAMETERS = ("load", "V", "road", "bump_height", "bump_length", "bump_start",
                    "iso_class", "road_gd_n0", "road_waviness", "road_n_min", "road_n_max",
                    "road_seed", "road_dx", "lead_in", "air_n", "solver_step")
#: Its own: the suspension variant.
AIR_VARIANT = ParamSpec("air_variant", False, "", "the vehicle's air variant (the air "
                        "springs of its file's air_suspension tables) instead of its steel "
                        "springs", kind="boolean")
#: The roads it drives: the parameter table's road code -> the model's road.
ROADS = {2: "bump", 4: "iso"}


def axle_slug(name: str) -> str:
    """An axle's name as it appears in variable names: spaces as underscores."""
    return "_".join(name.split())


#: Per axle: output stem -> (unit, description).
AXLE_OUTPUTS = {
    "P": ("N", "wheel load on the road (contact force of the axle's tyres, 0 in the air)"),
    "F_w": ("N", "dynamic wheel load P - W"),
    "W": ("N", "static wheel load at the load case"),
    "dlc": ("1", "dynamic load coefficient: std of P over the analysed window / W"),
    "road_stress": ("1", "fourth-power law: mean (P / W)^4 over the analysed window"),
    "time_in_air": ("s", "time the axle's tyres were off the road in the analysed window"),
    "travel": ("m", "suspension extension from its static position"),
    "max_travel": ("m", "largest |travel| over the analysed window"),
    "damper_force": ("N", "damper force, pushing body and axle apart when positive"),
}
SEAT_OUTPUTS = {
    "a_seat": ("m/s2", "vertical acceleration at the driver's seat (from rest)"),
    "a_w": ("m/s2", "ISO 2631-1 Wk-weighted seat acceleration"),
    "ride_rms": ("m/s2", "r.m.s. of a_seat over the analysed window"),
    "ride_rms_w": ("m/s2", "r.m.s. of a_w over the analysed window"),
}


def output_table(vehicle_name: str) -> dict:
    """The FMU's outputs: name -> (unit, description), per axle then at the seat."""
    v = catalogue_vehicle(vehicle_name)
    out = {}
    for a in v.axles:
        for stem, (unit, text) in AXLE_OUTPUTS.items():
            out[f"{stem}_{axle_slug(a.name)}"] = (unit, f"axle {a.name}: {text}")
    out.update(SEAT_OUTPUTS)
    return out


def parameter_specs() -> list:
    return [PARAM_BY_NAME[n] for n in TABLE_PARAMETERS] + [AIR_VARIANT]


class VehicleFmuModel(_Component):
    """A catalogue vehicle's FMU model (:data:`VEHICLE`), in the slave's protocol."""

    VEHICLE = ""
    PARAMETER_NAMES = TABLE_PARAMETERS

    def __init__(self):
        super().__init__()
        self.params["air_variant"] = AIR_VARIANT.default
        self.params["road"] = 2  # the bump: this FMU drives no sine
        self.model = None

    def set(self, name: str, value) -> None:
        if name == "air_variant":
            if self.initialized:
                raise ModelError("air_variant is a fixed parameter: set it before the end of "
                                 "initialization (or after a reset), not during the run")
            try:
                self.params[name] = AIR_VARIANT.coerce(value)
            except ParameterError as exc:
                raise ModelError(str(exc)) from None
            return
        super().set(name, value)

    def _prepare(self) -> None:
        p = self.params
        road = int(p["road"])
        if road not in ROADS:
            raise ModelError(f"road = {road}: a vehicle FMU drives 2 (bump) or 4 (ISO 8608)")
        try:
            v = variant(catalogue_vehicle(self.VEHICLE), "air" if p["air_variant"] else "steel")
            self.model = VehicleModel(v, float(p["load"]), ROADS[road], dict(p),
                                      float(p["solver_step"]))
            span = (self.stop_time - self.start_time) if self.stop_time is not None else 10.0
            self.model.reset(analyse_from=float(p["lead_in"]) / float(p["V"]), duration=span)
        except (VehicleModelError, ValueError) as exc:
            raise ModelError(str(exc)) from None
        self._slugs = [axle_slug(a.name) for a in v.axles]

    def _reach(self, t_end: float) -> None:
        try:
            self.model.advance(t_end - self.start_time)
        except VehicleModelError as exc:
            raise ModelError(str(exc)) from None

    def output_values(self, names) -> list[float]:
        sig = self.model.signals
        idx = self.model.running_indices()
        table = {}
        for i, slug in enumerate(self._slugs):
            table[f"P_{slug}"] = sig["P"][i]
            table[f"F_w_{slug}"] = sig["F_w"][i]
            table[f"W_{slug}"] = self.model.statics.wheel_loads[i]
            table[f"dlc_{slug}"] = idx["dlc"][i]
            table[f"road_stress_{slug}"] = idx["road_stress"][i]
            table[f"time_in_air_{slug}"] = idx["time_in_air_s"][i]
            table[f"travel_{slug}"] = sig["travel"][i]
            table[f"max_travel_{slug}"] = idx["max_travel_m"][i]
            table[f"damper_force_{slug}"] = sig["damper"][i]
        table.update(a_seat=sig["a_seat"], a_w=sig["a_w"], ride_rms=idx["ride_rms"],
                     ride_rms_w=idx["ride_rms_w"])
        try:
            return [float(table[n]) for n in names]
        except KeyError as exc:
            raise ModelError(f"unknown output {exc.args[0]!r}") from None

    def get_snapshot(self) -> dict:
        snap = super().get_snapshot()
        if self.model is not None and self.initialized:
            snap["state"] = (list(self.model.x), self.model.t,
                             {k: (list(v) if isinstance(v, list) else v)
                              for k, v in self.model.sums.items()})
        return snap

    def set_snapshot(self, snap: dict) -> None:
        self.initialized = False
        self.params = dict(snap["params"])
        self.inputs = dict(snap["inputs"])
        if snap["initialized"]:
            self.start_time = float(snap["start_time"])
            self.stop_time = snap["stop_time"]
            self._prepare()
            self.initialized = True
            x, t, sums = snap["state"]
            self.model.x, self.model.t = list(x), float(t)
            self.model.sums = {k: (list(v) if isinstance(v, list) else v)
                               for k, v in sums.items()}
            self.model.signals = self.model._signals()
        self.time = float(snap["time"])


def _model_class(identifier: str):
    return type(f"{identifier}Model", (VehicleFmuModel,),
                {"VEHICLE": VEHICLE_FMUS[identifier], "__module__": __name__})


#: The model classes, by the name the FMU's interface gives (``Rigid2Model``, ...).
MODEL_CLASSES = {f"{ident}Model": _model_class(ident) for ident in VEHICLE_FMUS}
globals().update(MODEL_CLASSES)
