"""Pure physics of the half-truck suspension model (no FMI import).

Shipped inside ``HalfTruck.fmu`` under a content-hashed package name (so that two FMU builds,
or this source tree, never share cached modules in one process) and importable by the driver
as ``halftruck_phys`` for shared data (parameter table, road profiles).
"""

from ._jit import BACKEND
from .model import INDEX_NAMES, OUTPUTS, HalfTruckModel, ModelError
from .parameters import PARAMETERS, PARAM_BY_NAME, defaults

__all__ = ["BACKEND", "HalfTruckModel", "ModelError", "OUTPUTS", "INDEX_NAMES", "PARAMETERS",
           "PARAM_BY_NAME", "defaults"]
