"""The parameters of the suspension actually fitted: per axle the steel spring's or the air
spring's, and the dampers. The one home for what a record or a report lists as "the design"."""

from __future__ import annotations

from halftruck_phys.parameters import PARAM_BY_NAME
from halftruck_phys.statics import is_air

#: Per axle: the steel spring's parameters (``spring_* = 0``) and the damper's.
_STEEL = {"f": ("k1", "k2"), "r": ("k3", "k4")}
_DAMPER = {"f": "c_sf", "r": "c_sr"}
#: An air axle's parameters (``spring_* = 1``), suffixed with the axle.
_AIR = ("air_area", "air_area_slope", "air_volume", "air_reservoir", "air_pipe_diameter",
        "air_pipe_length")


def fitted_suspension(params: dict) -> dict:
    """Name -> value [SI] of the suspension ``params`` fits: for each axle its spring type
    (``spring_f``/``spring_r``, only when air), the steel spring's k's or the air spring's
    ``air_*`` parameters, and its damper; ``air_n`` when either axle has air. Parameters
    missing from ``params`` take their defaults."""
    def value(name):
        return params.get(name, PARAM_BY_NAME[name].default)

    out: dict = {}
    for axle in ("f", "r"):
        if is_air(params, axle):
            out[f"spring_{axle}"] = value(f"spring_{axle}")
            out.update({f"{n}_{axle}": value(f"{n}_{axle}") for n in _AIR})
        else:
            out.update({n: value(n) for n in _STEEL[axle]})
        out[_DAMPER[axle]] = value(_DAMPER[axle])
    if is_air(params, "f") or is_air(params, "r"):
        out["air_n"] = value("air_n")
    return out


def suspension_text(params: dict) -> str:
    """``"k1 = 6.68e+04, ..."``: :func:`fitted_suspension` as one line (SI)."""
    return ", ".join(f"{k} = {v:g}" for k, v in fitted_suspension(params).items())
