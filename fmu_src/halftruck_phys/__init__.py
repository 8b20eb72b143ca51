"""Pure physics of the half-truck suspension model (no FMI import).

Shipped inside ``HalfTruck.fmu`` under a content-hashed package name (so that two FMU builds,
or this source tree, never share cached modules in one process) and importable by the driver
as ``halftruck_phys`` for shared data (parameter table, road profiles).
"""

import importlib

#: Where each top-level name lives. They load on first use (PEP 562), so reading the parameter
#: table (``halftruck_phys.parameters``) does not import numba and compile nothing: the driver's
#: ``--help`` and argument errors stay fast. The slave's first ``_phys.HalfTruckModel`` loads it.
_LAZY = {"BACKEND": "_jit", "INDEX_NAMES": "model", "DECAY_NAMES": "model", "OUTPUTS": "model", "INPUTS": "model",
         "HalfTruckModel": "model", "RoadModel": "components", "ControllerModel": "components",
         "interface": "interfaces",
         "ModelError": "model", "DivergenceError": "model", "PARAMETERS": "parameters", "PARAM_BY_NAME": "parameters",
         "defaults": "parameters"}

__all__ = ["BACKEND", "HalfTruckModel", "RoadModel", "ControllerModel", "INPUTS", "interface", "ModelError", "DivergenceError", "OUTPUTS", "INDEX_NAMES", "DECAY_NAMES", "PARAMETERS",
           "PARAM_BY_NAME", "defaults"]


_SUBMODULES = ("_jit", "comfort", "components", "control", "decay", "files", "interfaces", "kernel", "model",
               "parameters", "profile_file", "roads", "statics", "twin", "twin_names")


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
