"""The other parts of a co-simulated truck: the road under its wheels and a damper controller.

:class:`RoadModel` is the truck's own road (:mod:`halftruck_phys.roads`, the same code, no
copy) as a signal source: the elevation and vertical velocity under the front wheel and, a
wheelbase ``(a1 + a2) / V`` later, under the rear. :class:`ControllerModel` is the hybrid
sky-hook/ground-hook law of :mod:`halftruck_phys.control` as a block: body and unsprung
velocities in, damper coefficients out. Both follow the protocol the FMU slave drives
(``set``, ``set_input``, ``initialize``, ``advance``, ``output_values``, snapshots), like
:class:`halftruck_phys.model.HalfTruckModel`.
"""

from __future__ import annotations

import math

from . import _jit
from .control import hybrid_coefficient
from .model import ModelError, set_parameter
from .parameters import (PARAM_BY_NAME, ROAD_EXTERNAL, ROAD_NAMES, ROAD_PROFILE, SAMPLED_ROADS,
                         defaults, validate)
from .profile_file import load_profile
from .roads import grown_samples, input_breakpoints, road_param_vector, road_table

#: The road FMU's parameters: the truck's road parameters, and the lever arms whose sum is the
#: wheelbase (the rear wheel's delay).
ROAD_PARAMETERS = ("road", "y_r", "omega", "V", "bump_height", "bump_length", "bump_start",
                   "road_sigma", "road_alpha", "road_seed", "road_dx", "iso_class",
                   "road_gd_n0", "road_waviness", "road_n_min", "road_n_max", "road_file",
                   "a1", "a2")
#: The road FMU's outputs: name -> (unit, description); each has a first time derivative.
ROAD_OUTPUTS: dict[str, tuple[str, str]] = {
    "y_rf": ("m", "road elevation under the front wheel"),
    "v_rf": ("m/s", "vertical velocity of the road under the front wheel"),
    "y_rr": ("m", "road elevation under the rear wheel: the front track (a1 + a2) / V later"),
    "v_rr": ("m/s", "vertical velocity of the road under the rear wheel"),
}
#: Half-width [s] of the central difference behind the velocities' time derivatives: far
#: below any road wave a truck meets at speed, far above rounding.
ACCELERATION_STEP = 1e-5

#: The controller FMU's parameters (the same specs as the truck's ``damping = 2``).
CONTROLLER_PARAMETERS = ("G_sky_f", "G_sky_r", "G_gnd_f", "G_gnd_r", "c_min", "c_max",
                         "damper_lag")
#: The controller's inputs: name -> (unit, description, start); the truck's outputs.
CONTROLLER_INPUTS: dict[str, tuple[str, str, float]] = {
    "v_sf": ("m/s", "vertical velocity of the body above the front axle", 0.0),
    "v_sr": ("m/s", "vertical velocity of the body above the rear axle", 0.0),
    "v_uf": ("m/s", "front unsprung-mass vertical velocity", 0.0),
    "v_ur": ("m/s", "rear unsprung-mass vertical velocity", 0.0),
}
#: The controller's outputs: name -> (unit, description).
CONTROLLER_OUTPUTS: dict[str, tuple[str, str]] = {
    "c_sf": ("N.s/m", "front damper coefficient: the command clip((G_sky_f v_sf - G_gnd_f "
                      "v_uf) / (v_sf - v_uf), c_min, c_max) through the valve's first-order "
                      "lag damper_lag (the command held over each communication step)"),
    "c_sr": ("N.s/m", "rear damper coefficient: the command clip((G_sky_r v_sr - G_gnd_r "
                      "v_ur) / (v_sr - v_ur), c_min, c_max) through the lag (as c_sf)"),
}


class _Component:
    """Parameters, inputs, a clock and snapshots: what a road and a controller share."""

    PARAMETER_NAMES: tuple = ()
    INPUTS: dict = {}

    def __init__(self):
        self.params = {name: PARAM_BY_NAME[name].default for name in self.PARAMETER_NAMES}
        self.inputs = {name: spec[2] for name, spec in self.INPUTS.items()}
        self.time = self.start_time = 0.0
        self.stop_time = None
        self.initialized = False

    def set(self, name: str, value) -> None:
        """Set parameter ``name``; :class:`ModelError` naming it when unknown or out of range."""
        if name not in self.params:
            raise ModelError(f"unknown parameter {name!r} of this component; known: "
                             f"{', '.join(self.params)}")
        set_parameter(self.params, name, value, self.initialized)

    def update(self, values: dict) -> None:
        for name, value in values.items():
            self.set(name, value)

    def set_input(self, name: str, value) -> None:
        if name not in self.inputs:
            raise ModelError(f"unknown input {name!r}; inputs: {', '.join(self.inputs) or 'none'}")
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not math.isfinite(value):
            raise ModelError(f"input {name} = {value!r} is not a finite number "
                             f"[{self.INPUTS[name][0]}]")
        self.inputs[name] = float(value)

    def set_input_derivative(self, name: str, value) -> None:
        raise ModelError(f"{name} takes no derivative: this component interpolates no input")

    def initialize(self, start_time: float = 0.0, stop_time: float | None = None) -> None:
        self.start_time = self.time = float(start_time)
        self.stop_time = None if stop_time is None else float(stop_time)
        self._prepare()
        self.initialized = True

    def _prepare(self) -> None:
        """Check the parameters and make what the run needs (:class:`ModelError`)."""

    def advance(self, t_end: float) -> None:
        if not self.initialized:
            raise ModelError("advance() before initialize()")
        if not (math.isfinite(t_end) and t_end >= self.time):
            raise ModelError(f"cannot step from t = {self.time!r} to t = {t_end!r}")
        self._reach(t_end)
        self.time = float(t_end)

    def _reach(self, t_end: float) -> None:
        """Whatever the component needs before its clock moves to ``t_end``."""

    def output(self, name: str) -> float:
        return self.output_values((name,))[0]

    def output_derivative(self, name: str) -> float:
        raise ModelError(f"{name} has no time derivative: this component gives none")

    def get_snapshot(self) -> dict:
        return {"params": dict(self.params), "inputs": dict(self.inputs), "time": self.time,
                "start_time": self.start_time, "stop_time": self.stop_time,
                "initialized": self.initialized}

    def set_snapshot(self, snap: dict) -> None:
        self.initialized = False
        self.params = dict(snap["params"])
        if snap["initialized"]:
            self.initialize(snap["start_time"], snap["stop_time"])
            self._reach(float(snap["time"]))
        self.inputs = dict(snap["inputs"])
        self.time = float(snap["time"])


class RoadModel(_Component):
    """The road under both wheels as outputs (:data:`ROAD_OUTPUTS`) at the current time."""

    PARAMETER_NAMES = ROAD_PARAMETERS

    def _prepare(self) -> None:
        p = self.params
        self._kind = int(p["road"])
        if self._kind == ROAD_EXTERNAL:
            raise ModelError(f"road = {ROAD_EXTERNAL} (external) is the truck's input; this "
                             f"road makes roads 1 to 5: "
                             + ", ".join(f"{c} ({n})" for c, n in ROAD_NAMES.items()
                                         if c != ROAD_EXTERNAL))
        problems = validate({**defaults(), **p}, ranges=False)  # the truck's own road checks
        if problems:
            raise ModelError("; ".join(problems))
        self._rp = road_param_vector(p)
        self._samples = _jit.zeros(4)
        self._profile = None
        try:
            if self._kind == ROAD_PROFILE:
                self._profile = load_profile(p["road_file"])
            self._reach(self.stop_time if self.stop_time is not None else self.start_time + 10.0)
        except ValueError as exc:
            raise ModelError(str(exc)) from None

    def _reach(self, t_end: float) -> None:
        if self._kind in SAMPLED_ROADS:
            # One sample of margin past the end: the velocity's derivative looks ahead.
            try:
                self._samples = grown_samples(self.params, self._samples,
                                              t_end + 2 * ACCELERATION_STEP, self._profile)
            except ValueError as exc:
                raise ModelError(str(exc)) from None

    def _table(self, times):
        return _jit.tolist(road_table(self._kind, self._rp, self._samples, times))

    def output_values(self, names) -> list[float]:
        row = dict(zip(ROAD_OUTPUTS, self._table([self.time])))
        return [row[n] for n in names]

    def output_derivative(self, name: str) -> float:
        """The first time derivative of output ``name``: a velocity for an elevation (exact),
        a central difference of the road's own velocity over ``2 ACCELERATION_STEP`` for a
        velocity (one-sided where the road starts or the rear wheel meets the sine)."""
        column = list(ROAD_OUTPUTS).index(name)
        t = self.time
        if column in (0, 2):
            return self._table([t])[column + 1]
        lo = max(t - ACCELERATION_STEP, self.start_time, 0.0)
        for b in input_breakpoints(self._kind, self._rp):
            if lo < b <= t:
                lo = b
        hi = t + ACCELERATION_STEP
        before, after = self._table([lo]), self._table([hi])
        return (after[column] - before[column]) / (hi - lo)


class ControllerModel(_Component):
    """The hybrid law's damper coefficients (:data:`CONTROLLER_OUTPUTS`) for its inputs.

    A sampled controller: the law's command from the inputs at a communication point is held
    over the step, and the valve's coefficient follows it through the first-order lag
    ``damper_lag``, exactly (``c <- c_cmd + (c - c_cmd) exp(-h / lag)``); the outputs are the
    valve's coefficients. At the start the valve has the command of the start's inputs."""

    PARAMETER_NAMES = CONTROLLER_PARAMETERS
    INPUTS = CONTROLLER_INPUTS

    def _prepare(self) -> None:
        p = self.params
        if not p["c_min"] <= p["c_max"]:
            raise ModelError(f"c_min = {p['c_min']:g} N.s/m must not exceed c_max = "
                             f"{p['c_max']:g} N.s/m")
        self.valves = None  # set from the inputs at the first read or step

    def _commands(self) -> tuple[float, float]:
        p, u = self.params, self.inputs
        return (hybrid_coefficient(p["G_sky_f"], p["G_gnd_f"], u["v_sf"], u["v_uf"],
                                   p["c_min"], p["c_max"]),
                hybrid_coefficient(p["G_sky_r"], p["G_gnd_r"], u["v_sr"], u["v_ur"],
                                   p["c_min"], p["c_max"]))

    def _valves(self) -> tuple[float, float]:
        if self.valves is None or self.params["damper_lag"] == 0.0:
            self.valves = self._commands()
        return self.valves

    def _reach(self, t_end: float) -> None:
        lag = self.params["damper_lag"]
        held = self._valves()
        if lag > 0.0 and t_end > self.time:
            keep = math.exp(-(t_end - self.time) / lag)
            self.valves = tuple(c + (v - c) * keep for v, c in zip(held, self._commands()))

    def output_values(self, names) -> list[float]:
        c = dict(zip(("c_sf", "c_sr"), self._valves()))
        return [float(c[n]) for n in names]

    def get_snapshot(self) -> dict:
        return {**super().get_snapshot(), "valves": self.valves}

    def set_snapshot(self, snap: dict) -> None:
        super().set_snapshot(snap)
        valves = snap.get("valves")
        self.valves = None if valves is None else tuple(map(float, valves))
