"""Pure physics of the half-truck suspension model (no FMI import).

Shipped inside ``HalfTruck.fmu`` under a content-hashed package name (so that two FMU builds,
or this source tree, never share cached modules in one process) and importable by the driver
as ``halftruck_phys`` for shared data (parameter table, road profiles).
"""

import importlib

# The vehicle catalogue's files are read now, while this package's folder certainly exists
# (inside an FMU it is a resource folder the host may delete once that instance is freed).
from . import catalogue as _catalogue  # noqa: F401,E402

#: Where each top-level name lives. They load on first use (PEP 562), so reading the parameter
#: table (``halftruck_phys.parameters``) does not import numba and compile nothing: the driver's
#: ``--help`` and argument errors stay fast. The slave's first ``_phys.HalfTruckModel`` loads it.
_LAZY = {"BACKEND": "_jit", "INDEX_NAMES": "model", "DECAY_NAMES": "model", "OUTPUTS": "model", "INPUTS": "model",
         "HalfTruckModel": "model", "RoadModel": "components", "ControllerModel": "components",
         "interface": "interfaces",
         "ModelError": "model", "DivergenceError": "model", "PARAMETERS": "parameters", "PARAM_BY_NAME": "parameters",
         "defaults": "parameters",
         "Rigid2Model": "vehicle_fmu", "Rigid3Model": "vehicle_fmu", "Artic5Model": "vehicle_fmu"}

__all__ = ["BACKEND", "HalfTruckModel", "RoadModel", "ControllerModel", "INPUTS", "interface", "ModelError", "DivergenceError", "OUTPUTS", "INDEX_NAMES", "DECAY_NAMES", "PARAMETERS",
           "PARAM_BY_NAME", "defaults"]


_SUBMODULES = ("_jit", "comfort", "components", "control", "decay", "files", "interfaces", "kernel", "model",
               "parameters", "profile_file", "roads", "statics", "twin", "twin_names", "vehicle", "assembly",
               "catalogue", "vehicle_model", "vehicle_fmu")


def __getattr__(name):
    if name in _LAZY:
        value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
        globals()[name] = value
        return value
    if name in _SUBMODULES:  # ``phys._jit`` works as it did when __init__ imported it
        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted([*globals(), *_LAZY])
