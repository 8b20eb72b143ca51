"""One co-simulated system in each host, beside the truck alone on its own road.

:func:`run_in_host` runs an SSP file (or a system and its FMUs) in the Python master, the C
master or libcosim; :func:`internal_reference` runs the same set-up in HalfTruck.fmu alone
(its internal road, its control law inside); :func:`coupling_error` is the relative
difference of their indices, the co-simulation's coupling error.
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

from halftruck.cosim import c_master, libcosim_host, master
from halftruck.cosim.master import CosimError, CosimResult, CosimSettings
from halftruck.cosim.ssp import read_ssp, write_ssp
from halftruck.cosim.system import System, internal_equivalent
from halftruck.fmu.runner import FmuRunner

HOSTS = ("python", "c", "libcosim")
#: The indices a coupling error is reported on.
COMPARED = ("road_damage", "dlc_f", "dlc_r", "road_stress_f", "road_stress_r", "ride_rms_w",
            "travel_rms_f", "travel_rms_r")


def run_in_host(host: str, system: System, fmus: dict, settings: CosimSettings,
                ssp: Path | None = None, record: tuple | None = None) -> CosimResult:
    """Co-simulate ``system`` (its FMUs ``fmus``) in ``host``; libcosim reads the SSP file
    ``ssp`` (written to a temporary file when not given) and takes no derivatives."""
    if host == "python":
        return master.run_system(system, fmus, settings, record=record)
    if host == "c":
        return c_master.run_system(system, fmus, settings)
    if host == "libcosim":
        if settings.method != "jacobi" or settings.derivatives:
            raise CosimError("libcosim's fixed-step algorithm is Jacobi without input "
                             "derivatives")
        if not libcosim_host.available():
            raise CosimError("libcosimpy is not installed (pip install libcosimpy)")
        if ssp is not None:
            return libcosim_host.run_ssp(ssp, settings.stop, settings.step)
        with tempfile.TemporaryDirectory(prefix="halftruck_ssp_") as tmp:
            path = write_ssp(system, fmus, Path(tmp) / "system.ssp", settings.stop)
            return libcosim_host.run_ssp(path, settings.stop, settings.step)
    raise CosimError(f"unknown host {host!r}; hosts: {', '.join(HOSTS)}")


def run_ssp_in_host(host: str, ssp: Path, settings: CosimSettings,
                    record: tuple | None = None) -> CosimResult:
    """:func:`run_in_host` of the system an SSP file describes (every binding applied)."""
    with tempfile.TemporaryDirectory(prefix="halftruck_ssp_") as tmp:
        system, fmus, _ = read_ssp(ssp, Path(tmp))
        return run_in_host(host, system, fmus, settings, ssp=ssp, record=record)


def internal_reference(system: System, truck_fmu: Path, stop: float) -> dict:
    """The truck's indices at ``stop`` when HalfTruck.fmu runs the system alone."""
    with FmuRunner(truck_fmu) as runner:
        run = runner.run(internal_equivalent(system), stop_time=stop)
    return dict(run.indices)


def coupling_error(indices: dict, reference: dict, names=COMPARED) -> dict:
    """Index -> relative difference of the co-simulated ``indices`` from the truck alone's:
    0 where both are 0, infinite where only the reference is (no index is left out, or a
    system whose reference is at rest would look coupled to within its other indices)."""
    out = {}
    for n in names:
        if reference[n]:
            out[n] = indices[n] / reference[n] - 1.0
        else:
            out[n] = 0.0 if indices[n] == 0 else math.copysign(math.inf, indices[n])
    return out

