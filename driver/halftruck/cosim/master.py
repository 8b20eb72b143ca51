"""The project's Python co-simulation master on fmpy: fixed communication step, Jacobi or
Gauss-Seidel, with or without input derivatives.

At every communication point ``t`` (step ``h``):

* **Jacobi** -- every element's outputs at ``t`` are read, every connected input is set from
  them, then every element steps ``t -> t + h``. An input sees its source as it was at ``t``.
* **Gauss-Seidel** -- elements step one after another in the system's order, the truck first:
  each sets its inputs from the latest outputs of their sources (already at ``t + h`` for an
  element that stepped before it) and steps. The controller, after the truck, thus commands
  from the truck's state at ``t + h`` for the truck's next step (no step of delay); the road,
  which reads nothing, steps last, so the truck's step starts from the road at its own start.
* **Input derivatives** (``derivatives=True``) -- where the receiving FMU declares
  ``canInterpolateInputs`` and the source ``maxOutputDerivativeOrder >= 1``, the source's
  first output derivative is set as the input's (``fmi2SetRealInputDerivatives``, order 1),
  so the receiver extrapolates the input linearly over the step instead of holding it.

Parameters are set in initialization mode from the system's values (the SSD's bindings: not
fmpy's ``simulate_ssp``, which ignores them), connected inputs get their sources' values
before the first step, and the truck's outputs are recorded at every communication point once
its inputs there are set (so a recorded road row is the one the truck holds over the next
step).
"""

from __future__ import annotations

import math
from ctypes import c_char_p, c_int
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from fmpy.fmi2 import fmi2Integer, fmi2Real, fmi2ValueReference

from halftruck_phys.model import INDEX_NAMES

from halftruck.core.errors import SimulationFailure, UsageError
from halftruck.cosim.system import TRUCK, System, stepping_order
from halftruck.fmu.runner import _Instance, check_fmu, extract_cached

METHODS = ("jacobi", "gauss-seidel")
#: Largest number of communication steps one run takes (a day at 1 ms).
MAX_STEPS = 86_400_000


class CosimError(SimulationFailure, RuntimeError):
    """A co-simulation call failed; the message names the element, the call and the reason."""


@dataclass
class CosimSettings:
    """How the master runs the system.

    Attributes
    ----------
    stop : float
        Stop time [s] (the start is 0).
    step : float
        Communication step [s].
    method : str
        ``jacobi`` or ``gauss-seidel``.
    derivatives : bool
        Pass the sources' output derivatives as input derivatives where both sides allow it.
    record_every : int
        Record the truck's outputs at every n-th communication point.
    """

    stop: float = 5.0
    step: float = 1e-3
    method: str = "jacobi"
    derivatives: bool = False
    record_every: int = 1

    def check(self) -> None:
        if self.method not in METHODS:
            raise UsageError(f"method {self.method!r} is not one of {', '.join(METHODS)}")
        if not (math.isfinite(self.step) and 1e-6 <= self.step <= 1.0):
            raise UsageError(f"step = {self.step!r} s must be in [1e-06, 1] s")
        if not (math.isfinite(self.stop) and self.stop > 0.0):
            raise UsageError(f"stop = {self.stop!r} s must be a finite time > 0 s")
        if self.stop / self.step > MAX_STEPS:
            raise UsageError(f"{self.stop:g} s at {self.step:g} s is more than {MAX_STEPS} "
                             f"communication steps")
        if int(self.record_every) < 1:
            raise UsageError(f"record_every = {self.record_every!r} must be an integer >= 1")


@dataclass
class CosimResult:
    """One co-simulation: the truck's recorded outputs and its indices at the stop time.

    Attributes
    ----------
    time : numpy.ndarray
        Communication points recorded [s].
    outputs : dict
        Truck output name -> values at ``time`` (units as in docs/fmu.md).
    indices : dict
        The truck's running indices (:data:`INDEX_NAMES`) at the stop time.
    host : str
        Which master ran it.
    settings : dict
        The :class:`CosimSettings` it ran with.
    """

    time: np.ndarray
    outputs: dict
    indices: dict
    host: str = "python"
    settings: dict = field(default_factory=dict)


class _Element:
    """One instantiated FMU of the system with its variables."""

    def __init__(self, name: str, fmu_path: Path):
        self.name = name
        md = check_fmu(fmu_path)
        self.md = md
        self.variables = {v.name: v for v in md.modelVariables}
        self.inst = _Instance(md, extract_cached(fmu_path), name)
        self.fmu = self.inst.fmu
        self.fn = self.fmu._functions
        self.interpolates = bool(md.coSimulation.canInterpolateInputs)
        self.derivative_order = int(md.coSimulation.maxOutputDerivativeOrder or 0)

    def vr(self, name: str) -> int:
        try:
            return self.variables[name].valueReference
        except KeyError:
            raise CosimError(f"{self.name} has no variable {name!r}") from None

    def call(self, function: str, *args) -> None:
        status = self.fn[function](self.fmu.component, *args)
        if status > 1:
            bad = [m for label, m in self.inst.messages if label in ("ERROR", "FATAL")]
            raise CosimError(f"{self.name}: {function} failed (status {status}): "
                             f"{'; '.join(bad[-3:]) or 'no reason logged'}")

    def set_parameters(self, values: dict) -> None:
        for name, value in values.items():
            var = self.variables.get(name)
            if var is None or var.causality not in ("parameter", "input"):
                raise CosimError(f"{self.name} has no parameter {name!r}")
            ref = (fmi2ValueReference * 1)(var.valueReference)
            if var.type == "Real":
                self.call("fmi2SetReal", ref, 1, (fmi2Real * 1)(float(value)))
            elif var.type == "Integer":
                self.call("fmi2SetInteger", ref, 1, (fmi2Integer * 1)(int(value)))
            elif var.type == "Boolean":
                self.call("fmi2SetBoolean", ref, 1, (c_int * 1)(1 if value else 0))
            else:  # the same status check as every other call (fmpy's setString raises)
                text = (c_char_p * 1)(str(value).encode("utf-8"))
                self.call("fmi2SetString", ref, 1, text)

    def free(self) -> None:
        try:
            self.inst.free()
        except Exception:  # noqa: BLE001 - freeing after a failure must not hide it
            pass


class _Links:
    """The connections into one element, grouped by source, as ctypes buffers."""

    def __init__(self, element: _Element, sources: list, derivatives: bool):
        self.element = element
        self.groups = []  # (source, source refs, target refs, k, values, orders, slopes, slopes?)
        self.n = 0
        for source, pairs in sources:
            k = len(pairs)
            self.n += k
            passes = derivatives and element.interpolates and source.derivative_order >= 1
            self.groups.append((source, (fmi2ValueReference * k)(*[s for s, _ in pairs]),
                                (fmi2ValueReference * k)(*[t for _, t in pairs]), k,
                                (fmi2Real * k)(), (fmi2Integer * k)(*([1] * k)),
                                (fmi2Real * k)(), passes))

    def read(self) -> None:
        """The sources' values (and first derivatives) now."""
        for source, src, _, k, values, orders, slopes, passes in self.groups:
            source.call("fmi2GetReal", src, k, values)
            if passes:
                source.call("fmi2GetRealOutputDerivatives", src, k, orders, slopes)

    def write(self) -> None:
        """The values (and derivatives) read last into this element's inputs."""
        for _, _, dst, k, values, orders, slopes, passes in self.groups:
            self.element.call("fmi2SetReal", dst, k, values)
            if passes:
                self.element.call("fmi2SetRealInputDerivatives", dst, k, orders, slopes)

    def transfer(self) -> None:
        self.read()
        self.write()


def run_system(system: System, fmus: dict, settings: CosimSettings,
               record: tuple | None = None) -> CosimResult:
    """Co-simulate ``system`` from 0 to ``settings.stop``.

    Parameters
    ----------
    system : System
        Elements, their parameter values and connections (:func:`~halftruck.cosim.system.truck_system`
        or :func:`~halftruck.cosim.ssp.read_ssp`).
    fmus : dict
        Element name -> its ``.fmu`` file.
    settings : CosimSettings
        Step, method, derivatives, recording.
    record : tuple of str, optional
        Truck outputs to record (default: every output).
    """
    settings.check()
    elements = {}
    try:
        for name in system.elements:
            elements[name] = _Element(name, Path(fmus[name]))
        truck = elements[TRUCK]
        names = record or tuple(v.name for v in truck.md.modelVariables
                                if v.causality == "output")
        n_steps = int(round(settings.stop / settings.step))
        if abs(n_steps * settings.step - settings.stop) > 1e-9 * settings.stop:
            raise UsageError(f"stop = {settings.stop:g} s is not a whole number of steps of "
                             f"{settings.step:g} s")
        for e in elements.values():
            e.call("fmi2SetupExperiment", 0, 0.0, 0.0, 1, settings.stop)
            e.call("fmi2EnterInitializationMode")
            e.set_parameters(system.parameters[e.name])
        for e in elements.values():
            e.call("fmi2ExitInitializationMode")
        links = {}
        for name, e in elements.items():
            by_source: dict = {}
            for c in system.inputs_of(name):
                src = elements[c.start_element]
                by_source.setdefault(c.start_element, (src, []))[1].append(
                    (src.vr(c.start_connector), e.vr(c.end_connector)))
            links[name] = _Links(e, list(by_source.values()), settings.derivatives)
        order = stepping_order(system, settings.method)
        rec_refs = (fmi2ValueReference * len(names))(*[truck.vr(n) for n in names])
        rec_buf = (fmi2Real * len(names))()
        every = int(settings.record_every)
        rows = []
        times = []
        for name in order:  # connected inputs start from their sources' start values
            links[name].transfer()
        for k in range(n_steps + 1):
            t = k * settings.step
            if k:  # the communication point's exchange (Gauss-Seidel: the truck's inputs)
                if settings.method == "jacobi":
                    _jacobi_exchange(links, order)
                else:
                    links[order[0]].transfer()
            if k % every == 0 or k == n_steps:
                truck.call("fmi2GetReal", rec_refs, len(names), rec_buf)
                rows.append(list(rec_buf))
                times.append(t)
            if k == n_steps:
                break
            for i, name in enumerate(order):
                if settings.method == "gauss-seidel" and i and k:
                    links[name].transfer()
                elements[name].call("fmi2DoStep", t, settings.step, 1)
        index_refs = (fmi2ValueReference * len(INDEX_NAMES))(*[truck.vr(n) for n in INDEX_NAMES])
        index_buf = (fmi2Real * len(INDEX_NAMES))()
        truck.call("fmi2GetReal", index_refs, len(INDEX_NAMES), index_buf)
        data = np.array(rows)
        for e in elements.values():
            e.call("fmi2Terminate")
        return CosimResult(np.array(times), {n: data[:, i] for i, n in enumerate(names)},
                           dict(zip(INDEX_NAMES, map(float, index_buf))), "python",
                           dict(vars(settings)))
    finally:
        for e in elements.values():
            e.free()


def _jacobi_exchange(links: dict, order: list) -> None:
    """Read every source at the communication point first, then set every input."""
    for name in order:
        links[name].read()
    for name in order:
        links[name].write()
