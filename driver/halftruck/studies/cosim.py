"""``halftruck cosim SSP``: an SSP file in the project's Python master, beside the truck alone.

The truck's outputs at every communication point and its indices at the stop time, and the
same set-up run by HalfTruck.fmu alone (its internal road, its control law inside): their
relative difference is the co-simulation's coupling error. Writing the files is
:mod:`halftruck.reports.cosim`.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path

from halftruck.cosim import hosts
from halftruck.cosim.master import CosimResult, CosimSettings
from halftruck.cosim.ssp import SspError, read_ssp
from halftruck.cosim.system import TRUCK


@dataclass
class CosimRun:
    """A co-simulated run and its reference.

    Attributes
    ----------
    ssp : str
        The SSP file.
    result : CosimResult
        The Python master's run.
    internal : dict
        The truck's indices when HalfTruck.fmu runs the same set-up alone.
    coupling_error : dict
        Index -> relative difference of the co-simulated from the internal value.
    parameters : dict
        Element -> the parameter values its bindings set.
    """

    ssp: str
    result: CosimResult
    internal: dict
    coupling_error: dict
    parameters: dict

    def to_dict(self) -> dict:
        return {"ssp": self.ssp, "host": self.result.host, "settings": self.result.settings,
                "indices": self.result.indices, "internal": self.internal,
                "coupling_error": self.coupling_error, "parameters": self.parameters}


def cosimulate(ssp: Path, *, step: float = 1e-3, stop: float | None = None,
               method: str = "jacobi", derivatives: bool = False) -> CosimRun:
    """Run ``ssp`` in the Python master (see :class:`CosimSettings`); ``stop`` defaults to
    the SSD's DefaultExperiment."""
    ssp = Path(ssp)
    if not ssp.is_file():
        raise SspError(f"{ssp}: not a regular file (a folder, FIFO or device is not an SSP)"
                       if ssp.exists() else f"{ssp}: no such file")
    with tempfile.TemporaryDirectory(prefix="halftruck_cosim_") as tmp:
        system, fmus, default_stop = read_ssp(ssp, Path(tmp))  # the truck's system, checked
        stop = stop or default_stop
        if stop is None:
            raise SspError(f"{ssp}: no DefaultExperiment stopTime; give --stop")
        settings = CosimSettings(stop=stop, step=step, method=method, derivatives=derivatives)
        result = hosts.run_in_host("python", system, fmus, settings)
        internal = hosts.internal_reference(system, fmus[TRUCK], stop)
    return CosimRun(str(ssp), result, internal, hosts.coupling_error(result.indices, internal),
                    system.parameters)
