"""The SSP file in libcosim (Open Simulation Platform), through libcosimpy.

``CosimExecution.from_ssp_file`` reads the ``.ssp`` zip itself: its elements, connections and
each element's first parameter binding (ours has one per element); it ignores units (ours are
SI on both sides of every connection, so none needs converting). libcosim's fixed-step
algorithm steps every element, then moves each output to its connected inputs: Jacobi, without
input derivatives.
"""

from __future__ import annotations

import math
from pathlib import Path

from halftruck_phys.model import INDEX_NAMES

from halftruck.cosim.master import CosimError, CosimResult, CosimSettings
from halftruck.cosim.system import TRUCK

#: libcosim counts time in nanoseconds.
NS_PER_S = 1_000_000_000


def available() -> bool:
    try:
        import libcosimpy  # noqa: F401
    except ImportError:
        return False
    return True


def run_ssp(ssp: Path, stop: float, step: float = 1e-3) -> CosimResult:
    """Run the SSP file ``ssp`` in libcosim from 0 to ``stop`` [s] with communication step
    ``step`` [s]; return the truck's indices at the stop time (no series)."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    settings = CosimSettings(stop=stop, step=step)
    settings.check()
    step_ns = int(round(step * NS_PER_S))
    stop_ns = int(round(stop * NS_PER_S))
    if stop_ns % step_ns:
        raise CosimError(f"stop = {stop:g} s is not a whole number of steps of {step:g} s")
    log_output_level(CosimLogLevel.ERROR)
    try:
        execution = CosimExecution.from_ssp_file(str(Path(ssp).resolve()), step_size=step_ns)
    except AssertionError:
        from libcosimpy._internal import get_last_error_message

        raise CosimError(f"libcosim cannot load {ssp}: {get_last_error_message()}") from None
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    index = execution.slave_index_from_instance_name(TRUCK)
    refs = {v.name.decode() if isinstance(v.name, bytes) else v.name: v.reference
            for v in execution.slave_variables(index)}
    if not execution.simulate_until(target_time=stop_ns):
        raise CosimError(f"libcosim stopped before {stop:g} s running {ssp}")
    values = observer.last_real_values(index, [refs[n] for n in INDEX_NAMES])
    indices = dict(zip(INDEX_NAMES, map(float, values)))
    if not all(math.isfinite(v) for v in indices.values()):
        raise CosimError(f"libcosim's run of {ssp} gave non-finite indices")
    return CosimResult(None, {}, indices, "libcosim", dict(vars(settings)))
