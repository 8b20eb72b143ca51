"""Parameter table of the half-truck model: names, SI units, defaults and allowed ranges.

This module is data only. It is shipped inside the FMU (the FMU declares its variables from it)
and imported by the driver, so that both sides agree on names, units and defaults.

Defaults: vehicle from Table 1 of the study, suspension from its Table 4 (nonlinear validation
set), road from its Table 3. See ``docs/paper-deviations.md`` for every reading we chose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: Standard gravity [m/s^2] (ISO 80000-3).
G = 9.80665

ROAD_SINE = 1
ROAD_BUMP = 2
ROAD_RANDOM = 3
ROAD_ISO = 4
ROAD_PROFILE = 5
#: The road comes from outside: the inputs y_rf_in, v_rf_in, y_rr_in, v_rr_in (a road FMU, a
#: measured or generated signal in the host).
ROAD_EXTERNAL = 6
ROAD_NAMES = {ROAD_SINE: "sine", ROAD_BUMP: "bump", ROAD_RANDOM: "random", ROAD_ISO: "iso",
              ROAD_PROFILE: "profile", ROAD_EXTERNAL: "external"}
#: Roads sampled on a spatial grid and interpolated (C1 Catmull-Rom) under both wheels.
SAMPLED_ROADS = (ROAD_RANDOM, ROAD_ISO, ROAD_PROFILE)
#: Road name -> the ``road`` parameter's code (the inverse of :data:`ROAD_NAMES`).
ROAD_CODE = {name: code for code, name in ROAD_NAMES.items()}
#: Simulated time per road [s], as in the study (10 s sine, 5 s bump); random like the sine.
ROAD_DURATION = {"sine": 10.0, "bump": 5.0, "random": 10.0, "iso": 10.0, "profile": 10.0,
                 "external": 10.0}

#: The ``damping`` parameter: passive dampers c_sf, c_sr (the study's); the coefficients
#: from the inputs c_sf_in, c_sr_in (a semi-active damper driven by a controller outside);
#: the coefficients from the control law of :mod:`halftruck_phys.control` inside the model.
DAMPING_PASSIVE = 0
DAMPING_EXTERNAL = 1
DAMPING_CONTROLLED = 2
DAMPING_NAMES = {DAMPING_PASSIVE: "passive", DAMPING_EXTERNAL: "external",
                 DAMPING_CONTROLLED: "controlled"}
DAMPING_CODE = {name: code for code, name in DAMPING_NAMES.items()}

#: The ``spring_f`` / ``spring_r`` parameters: the study's steel spring ``k d + k' d^3`` (k1, k2
#: front; k3, k4 rear) or a levelled air spring (:mod:`halftruck_phys.air_spring`).
SPRING_STEEL = 0
SPRING_AIR = 1
SPRING_NAMES = {SPRING_STEEL: "steel", SPRING_AIR: "air"}
SPRING_CODE = {name: code for code, name in SPRING_NAMES.items()}
#: Parameters whose integer codes have names, and those names.
NAMED_CODES = {"road": ROAD_NAMES, "damping": DAMPING_NAMES, "spring_f": SPRING_NAMES,
               "spring_r": SPRING_NAMES}

#: ISO 8608:2016 Table 1: geometric mean of the displacement PSD Gd(n0) at n0 = 0.1 cycle/m
#: per road class, A (1) to H (8) [m^3].
ISO_CLASSES = "ABCDEFGH"
ISO_GD_N0 = {i + 1: 16e-6 * 4.0**i for i in range(8)}


def iso_gd_n0(p: dict) -> float:
    """Gd(n0) [m^3] of the parameters: ``road_gd_n0`` when > 0, else the class's."""
    return p["road_gd_n0"] if p["road_gd_n0"] > 0.0 else ISO_GD_N0[int(p["iso_class"])]
#: ISO 8608 reference spatial frequency n0 [cycle/m].
ISO_N0 = 0.1

#: Longest text a string parameter (a file path) takes.
MAX_STRING = 4096
#: Largest solver step [s]: half of where RK4 leaves the stability region of the Wk filter's
#: 100-Hz poles (the figures converge up to here, tests/test_hardening_round3.py).
MAX_SOLVER_STEP = 2e-3

_TRUE_WORDS = ("1", "true", "yes", "on")
_FALSE_WORDS = ("0", "false", "no", "off")


class ParameterError(ValueError):
    """A parameter value of the wrong type or outside its range; the message names it."""


@dataclass(frozen=True)
class ParamSpec:
    """One model parameter.

    Parameters
    ----------
    name : str
        FMI variable name.
    default : float or int or bool
        Start value.
    unit : str
        SI unit, as printed in the FMU description.
    description : str
        What it is.
    kind : str
        ``"real"``, ``"integer"`` or ``"boolean"``.
    lower, upper : float
        Allowed closed or open interval (see ``lower_open``/``upper_open``).
    """

    name: str
    default: float | int | bool
    unit: str
    description: str
    kind: str = "real"
    lower: float = -math.inf
    upper: float = math.inf
    lower_open: bool = False
    upper_open: bool = False
    #: Why the range is what it is, where the bound is not obvious (said when it is passed).
    why: str = ""

    def allowed(self) -> str:
        """Human-readable allowed range, e.g. ``(0, inf) kg``."""
        if self.kind == "boolean":
            return "true or false"
        if self.kind == "string":
            return f"a path of at most {MAX_STRING} characters (empty: none)"
        named = NAMED_CODES.get(self.name)
        if named:
            codes = [f"{c} ({n})" for c, n in named.items()]
            return ", ".join(codes[:-1]) + " or " + codes[-1]
        lo = "(" if self.lower_open or math.isinf(self.lower) else "["
        hi = ")" if self.upper_open or math.isinf(self.upper) else "]"

        def fmt(v: float) -> str:
            if math.isinf(v):
                return "inf" if v > 0 else "-inf"
            return f"{int(v)}" if self.kind == "integer" else f"{v:g}"

        text = f"{lo}{fmt(self.lower)}, {fmt(self.upper)}{hi}"
        return f"{text} {self.unit}".rstrip()

    def expected_type(self) -> str:
        return {"real": "a number", "integer": "an integer", "boolean": "true or false",
                "string": "text"}[self.kind]

    def coerce(self, value):
        """``value`` as this parameter's Python type, checked against its range.

        Text (a command-line ``NAME=VALUE``) is parsed by kind; typed values (TOML, FMI
        setters) must already be of the kind: a boolean is not a number, ``1.5`` is not an
        integer. The parameters of :data:`NAMED_CODES` also take their names.

        Raises
        ------
        ParameterError
            Naming the parameter, the expected type and the allowed range.
        """
        def wrong():  # formatted only when raised: a host sets parameters at every run
            return ParameterError(f"{self.name} = {value!r} is not {self.expected_type()}; "
                                  f"allowed {self.allowed()}")

        if self.kind == "string":
            if not isinstance(value, str):
                raise wrong()
        elif isinstance(value, str):
            text = value.strip().lower()
            if self.kind == "boolean":
                if text not in _TRUE_WORDS + _FALSE_WORDS:
                    raise wrong()
                value = text in _TRUE_WORDS
            elif self.name in NAMED_CODES and text in NAMED_CODES[self.name].values():
                value = {n: c for c, n in NAMED_CODES[self.name].items()}[text]
            else:
                try:
                    value = int(text) if self.kind == "integer" else float(text)
                except ValueError:
                    raise wrong() from None
        elif self.kind == "boolean":
            if not isinstance(value, bool):
                raise wrong()
        elif isinstance(value, bool):
            raise wrong()
        elif self.kind == "integer":
            if not isinstance(value, int):
                raise wrong()
        elif isinstance(value, (int, float)):
            value = float(value)
        else:
            raise wrong()
        problem = self.check(value)
        if problem:
            raise ParameterError(problem)
        return value

    def check(self, value) -> str | None:
        """Return ``None`` when ``value`` is allowed, else a message naming this parameter."""
        if self.kind == "boolean":
            return None
        if self.kind == "string":
            if len(value) > MAX_STRING or "\0" in value:
                return f"{self.name} is {len(value)} characters long; allowed {self.allowed()}"
            return None
        v = float(value)
        bad = not math.isfinite(v)
        if not bad:
            bad = v < self.lower or (self.lower_open and v == self.lower)
            bad = bad or v > self.upper or (self.upper_open and v == self.upper)
        if self.kind == "integer" and not bad and v != int(v):
            bad = True
        if bad:
            return (f"{self.name} = {value!r} is outside the allowed range {self.allowed()}"
                    + (f": {self.why}" if self.why else ""))
        return None


def _pos(name, default, unit, description, upper=math.inf):
    return ParamSpec(name, default, unit, description, lower=0.0, lower_open=True, upper=upper)


def _nonneg(name, default, unit, description, upper=math.inf):
    return ParamSpec(name, default, unit, description, lower=0.0, upper=upper)


PARAMETERS: tuple[ParamSpec, ...] = (
    # Vehicle: Table 1
    # Bounds wide of any road vehicle, where the arithmetic stays finite: a larger mass's
    # weight, a lighter one's reciprocal or a longer lever arm's moment overflows.
    _pos("m_s", 9000.0, "kg", "sprung mass", upper=1e7),
    _pos("I_s", 20439.0, "kg.m2", "pitch moment of inertia of the sprung mass about its CG"),
    ParamSpec("m_uf", 450.0, "kg", "front unsprung mass", lower=1.0, upper=1e6),
    ParamSpec("m_ur", 550.0, "kg", "rear unsprung mass", lower=1.0, upper=1e6),
    _pos("a1", 2.340, "m", "distance from CG to the front suspension", upper=100.0),
    _pos("a2", 2.885, "m", "distance from CG to the rear suspension", upper=100.0),
    _pos("k_tf", 101115.0, "N/m", "front tyre stiffness"),
    _pos("k_tr", 101115.0, "N/m", "rear tyre stiffness"),
    _nonneg("c_tf", 700.0, "N.s/m", "front tyre damping"),
    _nonneg("c_tr", 700.0, "N.s/m", "rear tyre damping"),
    # Suspension: Table 4 (nonlinear validation set); linear is k2 = k4 = 0
    _nonneg("k1", 66824.4, "N/m", "front suspension linear stiffness (k_sf when linear)"),
    # Cubic stiffness up to 1e20 N/m3 (a spring locked solid within 0.1 mm under any
    # truck's load); beyond it 3 k2 d0^2 and the cube in the kernel overflow.
    _nonneg("k2", 3098210.0, "N/m3", "front suspension cubic stiffness", upper=1e20),
    _nonneg("k3", 66824.4, "N/m", "rear suspension linear stiffness (k_sr when linear)"),
    _nonneg("k4", 2098120.0, "N/m3", "rear suspension cubic stiffness", upper=1e20),
    _nonneg("c_sf", 1190.0, "N.s/m", "front suspension damping"),
    _nonneg("c_sr", 1000.0, "N.s/m", "rear suspension damping"),
    # Air springs (spring_f / spring_r = 1; halftruck_phys.air_spring), per axle: the axle's
    # bellows together (a half truck's axle carries both sides' springs)
    ParamSpec("spring_f", SPRING_STEEL, "", "front spring: 0 steel (k1, k2), 1 air (the "
              "air_*_f parameters, levelled at the static equilibrium; preloaded mode only)",
              kind="integer", lower=0, upper=1),
    ParamSpec("spring_r", SPRING_STEEL, "", "rear spring: 0 steel (k3, k4), 1 air (the "
              "air_*_r parameters)", kind="integer", lower=0, upper=1),
    *(spec for axle, where in (("f", "front"), ("r", "rear")) for spec in (
        ParamSpec(f"air_area_{axle}", 0.09, "m2", f"{where} air spring: effective area A_e "
                  f"at the design ride height (all the axle's bellows)", lower=1e-3, upper=1.0,
                  why="from a 36-mm bellows to a square metre (a smaller area needs more "
                      "pressure than any air system fills, and its levelled pressure W / A "
                      "overflows)"),
        ParamSpec(f"air_area_slope_{axle}", 0.0, "m2/m", f"{where} air spring: change of the "
                  f"effective area per metre of compression (a widening piston: > 0)",
                  lower=-1.0, upper=1.0),
        ParamSpec(f"air_volume_{axle}", 0.04, "m3", f"{where} air spring: bellows volume V_0 "
                  f"at the design ride height", lower=1e-3, upper=1.0,
                  why="from a litre (a truck's bellows hold several) to a cubic metre: with "
                      "less, its stiffness n p0 A^2 / V0 overflows and its stroke V0 / A0 "
                      "vanishes"),
        _nonneg(f"air_reservoir_{axle}", 0.0, "m3", f"{where} air spring: volume V_r of the "
                f"auxiliary reservoir behind the pipe; 0: none", upper=1.0),
        ParamSpec(f"air_pipe_diameter_{axle}", 0.01, "m", f"{where} air spring: inner "
                  f"diameter of the pipe between bellows and reservoir", lower=1e-3, upper=0.1,
                  why="a pipe from 1 mm (a damping orifice; narrower, the reservoir is shut "
                      "off and its laminar resistance, ~ 1 / d^4, leaves floating point) to "
                      "100 mm"),
        ParamSpec(f"air_pipe_length_{axle}", 1.0, "m", f"{where} air spring: length of the "
                  f"pipe between bellows and reservoir", lower=0.01, upper=20.0,
                  why="the pipe's laminar friction is what keeps the flow law's slope at "
                      "zero flow finite"),
    )),
    ParamSpec("air_n", 1.4, "1", "polytropic exponent of the air springs' gas, p / rho^n "
              "constant: 1 isothermal, 1.4 adiabatic", lower=1.0, upper=1.4),
    # Load case (halftruck_phys.loading): m_s, I_s, a1, a2 above are the laden truck's; the
    # payload is the part of it that a lighter load takes away
    ParamSpec("load", 1.0, "1", "payload carried, as a fraction of the full payload: 1 laden "
              "(the vehicle above), 0 unladen", lower=0.0, upper=1.0),
    _nonneg("payload", 5000.0, "kg", "full payload: the part of the laden m_s that is load"),
    ParamSpec("payload_x", 0.5, "m", "the payload's centre of gravity behind the laden CG",
              lower=-10.0, upper=10.0),
    _nonneg("payload_length", 5.0, "m", "length of the payload along the body, uniformly "
            "spread (its own pitch inertia payload * length^2 / 12)", upper=20.0),
    # Semi-active dampers (damping = 1 or 2): each damper's coefficient within [c_min, c_max]
    ParamSpec("damping", DAMPING_PASSIVE, "", "dampers: 0 passive (c_sf, c_sr); 1 external, "
              "the coefficients from the inputs c_sf_in, c_sr_in, clipped to [c_min, c_max]; 2 "
              "controlled, the sky-hook/ground-hook law c = clip((G_sky v_s - G_gnd v_u) / "
              "(v_s - v_u), c_min, c_max) per axle inside the model", kind="integer", lower=0,
              upper=2),
    _nonneg("c_min", 300.0, "N.s/m", "smallest coefficient of a semi-active damper"),
    _nonneg("c_max", 20000.0, "N.s/m", "largest coefficient of a semi-active damper"),
    _nonneg("G_sky_f", 0.0, "N.s/m", "front sky-hook gain of the control law (body velocity "
            "above the front axle)", upper=1e7),
    _nonneg("G_sky_r", 0.0, "N.s/m", "rear sky-hook gain of the control law", upper=1e7),
    _nonneg("G_gnd_f", 0.0, "N.s/m", "front ground-hook gain of the control law (front "
            "unsprung velocity)", upper=1e7),
    _nonneg("G_gnd_r", 0.0, "N.s/m", "rear ground-hook gain of the control law", upper=1e7),
    # A real semi-active damper: its valve follows the commanded coefficient with a first-order
    # lag (10-30 ms in published rigs), and its force saturates.
    _nonneg("damper_lag", 0.015, "s", "time constant of the first-order lag between the control "
            "law's commanded coefficient and the damper's (damping = 2; 0: none; a lag under two "
            "solver steps is refused)", upper=0.05),
    _pos("F_damper_max", 40e3, "N", "largest force of a semi-active damper per axle (damping = "
         "1 or 2): its force c v_rel is clipped to +-F_damper_max", upper=1e7),
    # Indices
    _nonneg("rho", 1.0, "1", "weight of the rear tyre in the road-damage index", upper=100.0),
    # Mode
    ParamSpec("gravity", False, "", "false: paper mode, the study's model (no gravity, all "
              "states start at zero, a linear tyre that may pull on the road); true: preloaded "
              "mode, the loaded truck (gravity, start at the static equilibrium, outputs are "
              "deviations from it, tyres leave the road instead of pulling)", kind="boolean"),
    # Road
    ParamSpec("road", ROAD_SINE, "", "road profile: 1 sine, 2 bump, 3 random (eq. 8-9), "
              "4 ISO 8608 random, 5 measured profile (road_file), 6 external (the inputs "
              "y_rf_in, v_rf_in, y_rr_in, v_rr_in)", kind="integer", lower=1, upper=6),
    _nonneg("y_r", 0.0198, "m", "sine road amplitude", upper=1.0),
    _nonneg("omega", 41.20, "rad/s", "sine road angular frequency (temporal)", upper=1000.0),
    # Walking pace to well above any truck's top speed: outside it the rear wheel's delay
    # a/V overflows or vanishes and every index comes out 0.
    ParamSpec("V", 50.0 / 3.6, "m/s", "forward speed", lower=0.5, upper=70.0),
    ParamSpec("bump_height", 0.08, "m", "height of the 1-cos hump (negative: a dip)",
              lower=-1.0, upper=1.0),
    _pos("bump_length", 3.7, "m", "length of the 1-cos hump along the road", upper=1000.0),
    _nonneg("bump_start", 7.0, "m", "distance from the front wheel to the start of the hump at t = 0"),
    _nonneg("road_sigma", 0.005, "m", "standard deviation of the random road", upper=1.0),
    _pos("road_alpha", 0.15, "1/m", "shape coefficient of the random road PSD (eq. 8)"),
    ParamSpec("road_seed", 1, "", "seed of the random road realisation", kind="integer",
              lower=0, upper=2**31 - 1),
    # From 5 mm (finer than any tyre contact patch resolves) to 1 m; below it a realisation
    # of a long run would not fit in memory.
    ParamSpec("road_dx", 0.05, "m", "spatial grid of the random road realisation",
              lower=0.005, upper=1.0),
    # ISO 8608 road (road = 4): Gd(n) = Gd(n0) (n / n0)^-w on [road_n_min, road_n_max]
    ParamSpec("iso_class", 3, "", "ISO 8608 road class 1..8 = A..H (Gd(n0) 16e-6 x 4^(class-1) "
              "m3), used when road_gd_n0 = 0", kind="integer", lower=1, upper=8),
    _nonneg("road_gd_n0", 0.0, "m3", "ISO 8608 Gd(n0) at n0 = 0.1 cycle/m; 0: from iso_class",
            upper=1.0),
    ParamSpec("road_waviness", 2.0, "1", "ISO 8608 waviness w (PSD slope -w)", lower=0.5,
              upper=4.0),
    # ISO 8608's classification band: 90 m to 0.35 m wavelengths, the band its Table 1 and
    # its class limits are defined on.
    _pos("road_n_min", 0.011, "1/m", "lowest spatial frequency of the ISO 8608 road "
         "[cycle/m]", upper=10.0),
    _pos("road_n_max", 2.83, "1/m", "highest spatial frequency of the ISO 8608 road "
         "[cycle/m]", upper=10.0),
    # Measured profile (road = 5)
    ParamSpec("road_file", "", "", "CSV file of distance [m], elevation [m] (road = 5); "
              "absolute, or relative to the host's working directory", kind="string"),
    # Initial deviations from the start/equilibrium position (zero velocities)
    ParamSpec("y_s0", 0.0, "m", "initial sprung-mass CG bounce", lower=-1.0, upper=1.0),
    ParamSpec("theta0", 0.0, "rad", "initial pitch", lower=-0.5, upper=0.5),
    ParamSpec("y_uf0", 0.0, "m", "initial front unsprung displacement", lower=-1.0, upper=1.0),
    ParamSpec("y_ur0", 0.0, "m", "initial rear unsprung displacement", lower=-1.0, upper=1.0),
    # Annex II free-decay trace (halftruck_phys.decay): recorded in the kernel as the run
    # advances, analysed when the decay_* outputs are read
    ParamSpec("decay_interval", 0.0, "s", "sampling interval of the free-decay trace (the body "
              "above the rear axle, y_s - a2*theta - decay_level) behind the decay_* outputs; "
              "a whole multiple of solver_step; 0: no trace", lower=0.0, upper=1.0),
    ParamSpec("decay_start", 0.0, "s", "start of the analysed part of the free-decay trace",
              lower=0.0, upper=1e6),
    ParamSpec("decay_level", 0.0, "m", "final static level of the body above the rear axle, "
              "about which the free-decay trace oscillates", lower=-1.0, upper=1.0),
    # Analysis window: a random road's response from rest is not its stationary response (the
    # body modes' decay times reach tens of seconds), so the indices can start after a lead-in
    ParamSpec("lead_in", 0.0, "m", "road driven before the analysed stretch: every running "
              "index (road damage, comfort, DLC, road stress, lift-off, maxima, VDV, travel) "
              "counts only from t = start + lead_in / V, the truck arriving there in the state "
              "driving gave it; 0: from the start", lower=0.0, upper=1e6),
    # The linear twin (halftruck_phys.twin): the design linearised about its equilibrium on the
    # same road, whose figures a driver uses as control variates, and a stationary start
    ParamSpec("twin", False, "", "also run the linear twin (the springs' tangent stiffness at "
              "the static deflection, passive dampers, linear tyres) on the same road and "
              "window: its figures are the twin_* outputs (sampled roads only)", kind="boolean"),
    ParamSpec("twin_lead_in", 0.0, "m", "road the linear twin alone drives from the start, "
              "exactly and cheaply, before the full model takes its state over (a stationary "
              "start); at most lead_in; sampled roads only; 0: none", lower=0.0, upper=1e6),
    # Solver
    ParamSpec("solver_step", 1e-3, "s", "largest internal fixed step of the RK4 integrator",
              lower=1e-6, upper=MAX_SOLVER_STEP,
              why="the ISO 2631-1 Wk filter's band-limiting poles (|s| = 2 pi 100 Hz) leave "
                  "RK4's stability region above about 4 ms; up to 2 ms every mean figure is "
                  "within 1e-4 and every peak within 1e-3 of a 0.1-ms step's (tested)"),
)

PARAM_BY_NAME: dict[str, ParamSpec] = {p.name: p for p in PARAMETERS}

def coerce_parameter(name: str, value):
    """``value`` for parameter ``name`` by :meth:`ParamSpec.coerce`; an unknown name is a
    :class:`ParameterError` too."""
    spec = PARAM_BY_NAME.get(name)
    if spec is None:
        raise ParameterError(f"unknown parameter {name!r}; known: {', '.join(PARAM_BY_NAME)}")
    return spec.coerce(value)


#: The suspension's parameters, which a design sets (the rest is vehicle, road and mode).
SUSPENSION_NAMES = ("k1", "k2", "k3", "k4", "c_sf", "c_sr")


def defaults() -> dict[str, float | int | bool]:
    """Return a fresh dict of every parameter's default value."""
    return dict(_DEFAULTS)


_DEFAULTS = {p.name: p.default for p in PARAMETERS}  # copied, never handed out


#: The study's Table 3: linear half HGV validation set (tyre damping zero there).
TABLE3_LINEAR = {
    "k1": 66824.4, "k2": 0.0, "k3": 66824.4, "k4": 0.0,
    "c_sf": 1190.0, "c_sr": 1000.0, "c_tf": 0.0, "c_tr": 0.0,
    "k_tf": 101115.0, "k_tr": 101115.0, "y_r": 0.0198, "omega": 41.20, "V": 50.0 / 3.6,
}

#: The study's Table 4: nonlinear half HGV validation set.
TABLE4_NONLINEAR = {
    "k1": 66824.4, "k2": 3098210.0, "k3": 66824.4, "k4": 2098120.0,
    "c_sf": 1190.0, "c_sr": 1000.0, "c_tf": 700.0, "c_tr": 700.0,
    "k_tf": 101115.0, "k_tr": 101115.0, "y_r": 0.0198, "omega": 41.20, "V": 50.0 / 3.6,
}


#: A lag integrated by RK4 needs this many solver steps per time constant (RK4 is stable to
#: h / tau = 2.79; at two steps per tau a step's decay is within 4e-4 of the exponential's).
MIN_STEPS_PER_LAG = 2.0


def lag_problems(lag: float, step: float) -> list[str]:
    """Why a damper lag of ``lag`` [s] cannot be integrated at solver step ``step`` [s]."""
    if 0.0 < lag < MIN_STEPS_PER_LAG * step:
        return [f"damper_lag = {lag:g} s is under {MIN_STEPS_PER_LAG:g} solver steps "
                f"({step:g} s): use 0 (no lag), a lag of at least "
                f"{MIN_STEPS_PER_LAG * step:g} s, or a smaller solver_step"]
    return []


def validate(values: dict, ranges: bool = True) -> list[str]:
    """Check a full parameter dict; return one message per problem (empty when valid).

    Checks every value against its range (unless ``ranges`` is False: every value was
    checked on its way in), then the cross-parameter conditions, e.g. that preloaded mode
    needs a static equilibrium (some stiffness on each axle).
    """
    problems = []
    for name, value in (values.items() if ranges else ()):
        spec = PARAM_BY_NAME.get(name)
        if spec is None:
            problems.append(f"unknown parameter {name!r}")
            continue
        msg = spec.check(value)
        if msg:
            problems.append(msg)
    road = values.get("road")
    if road == ROAD_ISO:
        n_min, n_max = values.get("road_n_min", 0.011), values.get("road_n_max", 2.83)
        if not n_min < n_max:
            problems.append(f"road_n_min = {n_min:g} must be below road_n_max = {n_max:g} "
                            f"cycle/m")
        elif values.get("road_dx", 0.05) > 0.25 / n_max:
            # Four samples per shortest wavelength keep the interpolated profile within a few
            # per cent of the sampled one at n_max.
            problems.append(f"road_dx = {values.get('road_dx'):g} m is too coarse for "
                            f"road_n_max = {n_max:g} cycle/m; need road_dx <= "
                            f"{0.25 / n_max:.4g} m (four samples per shortest wavelength)")
    if road == ROAD_PROFILE and not str(values.get("road_file", "")).strip():
        problems.append("road = 5 (profile) needs road_file, the CSV of distance [m], "
                        "elevation [m]")
    if values.get("damping", DAMPING_PASSIVE) != DAMPING_PASSIVE:
        c_min, c_max = values.get("c_min", 300.0), values.get("c_max", 20000.0)
        if not c_min <= c_max:
            problems.append(f"c_min = {c_min:g} N.s/m must not exceed c_max = {c_max:g} N.s/m")
    if values.get("damping", DAMPING_PASSIVE) == DAMPING_CONTROLLED:
        problems += lag_problems(values.get("damper_lag", PARAM_BY_NAME["damper_lag"].default),
                                 values.get("solver_step", 1e-3))
    interval = values.get("decay_interval", 0.0)
    if interval:
        steps = interval / values.get("solver_step", 1e-3)
        if round(steps) < 1 or abs(steps - round(steps)) > 1e-9 * steps:
            problems.append(f"decay_interval = {interval:g} s must be a whole multiple of "
                            f"solver_step = {values.get('solver_step', 1e-3):g} s (the trace is "
                            f"sampled at step ends)")
    if values.get("twin") or values.get("twin_lead_in", 0.0) > 0.0:
        if values.get("road", ROAD_SINE) not in SAMPLED_ROADS:
            problems.append(f"twin and twin_lead_in need a sampled road (road = 3 random, 4 "
                            f"iso or 5 profile), not road = {values.get('road')}")
        if values.get("twin_lead_in", 0.0) > values.get("lead_in", 0.0):
            problems.append(f"twin_lead_in = {values.get('twin_lead_in'):g} m must not exceed "
                            f"lead_in = {values.get('lead_in', 0.0):g} m (the analysed window "
                            f"is the full model's)")
    problems += design_problems(values)
    if values.get("gravity"):
        for k_lin, k_cub, axle in (("k1", "k2", "front"), ("k3", "k4", "rear")):
            if values.get(f"spring_{axle[0]}") == SPRING_AIR:
                continue
            if values.get(k_lin, 1.0) == 0.0 and values.get(k_cub, 1.0) == 0.0:
                problems.append(f"{k_lin} and {k_cub} are both 0: the {axle} suspension has no "
                                f"static equilibrium under gravity; need {k_lin} > 0 or {k_cub} > 0")
    return problems


def design_problems(values: dict) -> list[str]:
    """The conditions between the design's own parameters, whatever the road: an air spring
    needs the preloaded mode, the payload must fit the laden body
    (:func:`halftruck_phys.loading.load_case_problems`), and each air spring levelled at the
    load case must be a spring a truck can have
    (:func:`halftruck_phys.air_spring.spring_problems`: a positive quasi-static stiffness, a
    pressure its air system can fill). A command checks them before it runs anything;
    :func:`validate` includes them."""
    from .air_spring import AXLE_NAMES, spring_problems  # the rules' own modules
    from .loading import load_case_problems
    from .statics import air_springs

    problems = []
    air = [name for name in ("spring_f", "spring_r") if values.get(name) == SPRING_AIR]
    if air and not values.get("gravity"):
        problems.append(f"{air[0]} = {SPRING_AIR} (air) needs gravity = true (preloaded mode): "
                        f"an air spring is levelled to carry its axle's static load, which "
                        f"paper mode leaves out")
    full = {**_DEFAULTS, **values}
    load_problems = load_case_problems(full)
    if air and values.get("gravity") and not load_problems:
        # Levelled only from values in their ranges (a value outside is reported already).
        names = ("m_s", "I_s", "a1", "a2", "air_n", "load", "payload", "payload_x",
                 "payload_length", *(n for axle in "fr" for n in AXLE_NAMES[axle]))
        if not any(PARAM_BY_NAME[n].check(full[n]) for n in names):
            load = float(full["load"])
            case = {1.0: "laden, load = 1", 0.0: "unladen, load = 0"}.get(load,
                                                                        f"load = {load:g}")
            for spring, axle in zip(air_springs(full), "fr"):
                if spring is not None:
                    problems += spring_problems(spring, axle, case)
    return problems + load_problems
