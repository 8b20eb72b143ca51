"""FMI 2.0 co-simulation slaves of the half truck, its road and its damper controller
(pythonfmu).

Thin by design: one class, :class:`PhysicsSlave`, declares an FMU's variables from its table in
:mod:`halftruck_phys.interfaces` and forwards to that FMU's model in the pure physics package,
whose import name the build (``halftruck.fmu.build``) replaces with a content-hashed one (see
``PHYSICS_PACKAGE``). ``HalfTruck``, ``Road`` and ``Controller`` are the co-simulated truck's
FMUs, ``Rigid2``, ``Rigid3`` and ``Artic5`` the catalogue vehicles'; each FMU ships this module
and runs the one class its model identifier names.

The slave never lets an exception escape into pythonfmu (which would turn it into fmi2Fatal and
free this object). A failure is logged with its reason and recorded in ``error_code``; the
FMU's status shim turns a non-zero ``error_code`` into fmi2Error for the call that caused it.
"""

import importlib
import math
import sys
import uuid
from collections import OrderedDict

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status

#: Import name of the physics package. halftruck.fmu.build rewrites this line.
PHYSICS_PACKAGE = "halftruck_phys"
_phys = importlib.import_module(PHYSICS_PACKAGE)

ERROR_OK = 0
ERROR_PARAMETER = 1
ERROR_STEP = 2
ERROR_INTERNAL = 3
# 4: the state diverged (_phys.DivergenceError.error_code, where the driver reads it too)

#: Relative slack when comparing the host's communication time with the model's own.
_TIME_SLACK = 1e-9

_announced = False  # the backend is logged once per process, not at every fmi2Reset
#: The slave object's GUID attribute (read only when pythonfmu writes modelDescription.xml at
#: build time; an instance is identified by the build's GUID): drawn once per process.
_GUID = uuid.uuid1()


def _drop_repeated_path(resources):
    """pythonfmu puts the resources folder on sys.path at every fmi2Instantiate; keep one."""
    if resources and sys.path.count(resources) > 1:
        first = sys.path.index(resources)
        sys.path[first + 1:] = [p for p in sys.path[first + 1:] if p != resources]


_PARAMETER, _OUTPUT, _ERROR_CODE, _INPUT = range(4)
_ROLES = {"parameter": _PARAMETER, "output": _OUTPUT, "input": _INPUT}
_KINDS = {"real": Real, "integer": Integer, "boolean": Boolean, "string": String}
_CAUSALITY = {"parameter": Fmi2Causality.parameter, "output": Fmi2Causality.output,
              "input": Fmi2Causality.input}
_VARIABILITY = {"fixed": Fmi2Variability.fixed, "continuous": Fmi2Variability.continuous,
                "discrete": Fmi2Variability.discrete}
#: A value reference this far above a variable's is its first time derivative: the status
#: shim hands fmi2SetRealInputDerivatives and fmi2GetRealOutputDerivatives to the slave as
#: fmi2SetReal and fmi2GetReal of these (pythonfmu 0.7 has no path of its own for them).
DERIVATIVE_VR_OFFSET = _phys.interfaces.DERIVATIVE_VR_OFFSET
#: Per FMU (model identifier): value reference -> (role, name, kind), and the declared
#: variables; built once per process.
_tables: dict = {}


def _unused(*_):
    raise RuntimeError("the slave reads its variables through its value-reference tables")


def _build_variables(model: str):
    """The FMU ``model``'s variables in declaration order (value reference = position)."""
    table, variables = [], []
    for v in _phys.interface(model).variables:
        variables.append(_KINDS[v.kind](
            v.name, causality=_CAUSALITY[v.causality], variability=_VARIABILITY[v.variability],
            description=v.description, getter=_unused,
            setter=None if v.causality == "output" else _unused))
        table.append((_ROLES[v.causality], v.name, v.kind))
    variables.append(Integer(
        "error_code", causality=Fmi2Causality.local, variability=Fmi2Variability.discrete,
        description="0 ok; 1 invalid parameter or input; 2 failed step; 3 internal error; 4 "
                    "the state diverged (the parameters make the model unstable); the reason "
                    "is logged", getter=_unused, setter=None))
    table.append((_ERROR_CODE, "error_code", "integer"))
    declared = OrderedDict()
    for vr, var in enumerate(variables):
        var.value_reference = vr
        declared[vr] = var
    _tables[model] = (table, declared)
    return _tables[model]


def _variables(model: str):
    return (_tables.get(model) or _build_variables(model))[1]


def _table(model: str):
    return (_tables.get(model) or _build_variables(model))[0]


#: (model, value references a host read together) -> their output names (() when one is no
#: output).
_output_reads: dict = {}


def _output_names(table, vrs: tuple) -> tuple:
    """The output names of ``vrs``, or () when one of them is not a Real output."""
    names = []
    for vr in vrs:
        entry = table[vr] if isinstance(vr, int) and 0 <= vr < len(table) else None
        if entry is None or entry[0] != _OUTPUT:
            return ()
        names.append(entry[1])
    if len(_output_reads) > 1024:  # a host reading ever new combinations: keep it bounded
        _output_reads.clear()
    return tuple(names)


def _lookup(table, vr, kind):
    """(role, name) of value reference ``vr``; TypeError when it is not a ``kind`` variable."""
    try:
        role, name, declared = table[vr]
    except (IndexError, TypeError):
        raise KeyError(f"no variable with valueReference={vr}") from None
    if declared != kind:
        raise TypeError(f"Variable with valueReference={vr} is not of type {kind.capitalize()}!")
    return role, name


class PhysicsSlave(Fmi2Slave):
    """The slave of one FMU of :mod:`halftruck_phys.interfaces`: a subclass names it by
    ``MODEL``, its model identifier (and class name)."""

    MODEL = ""
    author = "halftruck project"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=1e-3)

    def __init__(self, **kwargs):
        global _announced
        # Fmi2Slave.__init__ of pythonfmu 0.7, less its uuid1() (8 us at every fmi2Reset, which
        # re-creates this object); tests/test_slave.py checks the attributes match.
        self.vars = OrderedDict()
        self.instance_name = kwargs["instance_name"]
        self.resources = kwargs.get("resources", None)
        self.visible = kwargs.get("visible", False)
        self.log_queue = []
        self.guid = _GUID
        self.author = self.license = self.version = self.copyright = None
        self.modelName = self.MODEL
        self.description = self.default_experiment = None  # the class's are what the XML uses
        _drop_repeated_path(kwargs.get("resources"))
        if not _announced:
            _announced = True
            self.log(f"physics backend: {_phys.BACKEND} (Python {sys.version.split()[0]})",
                     Fmi2Status.ok, category="logAll")
        # pythonfmu re-creates the slave at every fmi2Reset, so this constructor stays cheap:
        # the variables are declared once per process (_variables) and every value is read and
        # written through the value-reference tables below, not through per-instance closures.
        self.model = getattr(_phys, _phys.interface(self.MODEL).model)()
        self.error_code = ERROR_OK
        self._start_time = 0.0
        self._stop_time = None
        self.vars = _variables(self.MODEL)
        self._vr_table = _table(self.MODEL)

    # -- variables: one table per process --------------------------------------------------------
    def _read(self, vr, kind):
        if kind == "real" and isinstance(vr, int) and vr >= DERIVATIVE_VR_OFFSET:
            return self._read_derivative(vr - DERIVATIVE_VR_OFFSET)
        role, name = _lookup(self._vr_table, vr, kind)
        if role == _OUTPUT:
            # Zeros until initialization: real outputs here would JIT-compile the kernel at
            # fmi2Instantiate and at every fmi2Reset.
            return self.model.output(name) if self.model.initialized else 0.0
        if role == _PARAMETER:
            return self.model.params[name]
        if role == _INPUT:
            return self.model.inputs[name]
        return self.error_code

    def _read_derivative(self, vr):
        """An output's first time derivative (the shim's fmi2GetRealOutputDerivatives)."""
        role, name = _lookup(self._vr_table, vr, "real")
        if role != _OUTPUT:
            raise TypeError(f"variable with valueReference={vr} ({name}) is no output")
        if not self.model.initialized:
            return 0.0
        found = []
        if self._guard(ERROR_STEP, lambda: found.append(self.model.output_derivative(name))):
            return found[0]
        return 0.0

    def _write(self, vr, kind, value):
        if kind == "real" and isinstance(vr, int) and vr >= DERIVATIVE_VR_OFFSET:
            role, name = _lookup(self._vr_table, vr - DERIVATIVE_VR_OFFSET, kind)
            if role != _INPUT:
                raise TypeError(f"variable with valueReference={vr - DERIVATIVE_VR_OFFSET} "
                                f"({name}) is no input")
            self._guard(ERROR_PARAMETER, self.model.set_input_derivative, name, value)
            return
        role, name = _lookup(self._vr_table, vr, kind)
        if role == _PARAMETER:
            self._guard(ERROR_PARAMETER, self.model.set, name, value)
        elif role == _INPUT:
            self._guard(ERROR_PARAMETER, self.model.set_input, name, value)
        else:
            raise TypeError(f"variable with valueReference={vr} ({name}) cannot be set")

    def get_real(self, vrs):
        # A host reads the same outputs after every run (or every step): their names are
        # looked up once per list of value references.
        key = (self.MODEL, tuple(vrs))
        names = _output_reads.get(key)
        if names is None:
            names = _output_reads.setdefault(key, _output_names(self._vr_table, key[1]))
        if names and self.model.initialized:
            values = [float(v) for v in self.model.output_values(names)]
        else:
            values = [float(self._read(vr, "real")) for vr in vrs]
        warnings = getattr(self.model, "warnings", None)
        while warnings:  # e.g. indices read before the analysed window (NaN)
            self.log(warnings.pop(0), Fmi2Status.warning, category="logStatusWarning")
        return values

    def get_integer(self, vrs):
        return [int(self._read(vr, "integer")) for vr in vrs]

    def get_boolean(self, vrs):
        return [bool(self._read(vr, "boolean")) for vr in vrs]

    def get_string(self, vrs):
        return [str(self._read(vr, "string")) for vr in vrs]

    def set_real(self, vrs, values):
        for vr, value in zip(vrs, values):
            self._write(vr, "real", value)

    def set_integer(self, vrs, values):
        for vr, value in zip(vrs, values):
            self._write(vr, "integer", value)

    def set_boolean(self, vrs, values):
        for vr, value in zip(vrs, values):
            self._write(vr, "boolean", value)

    def set_string(self, vrs, values):
        for vr, value in zip(vrs, values):
            self._write(vr, "string", value)

    # -- failures -------------------------------------------------------------------------------
    def _fail(self, code, message):
        if self.error_code == ERROR_OK:
            self.error_code = code
        self.log(message, Fmi2Status.error, category="logStatusError")

    def _guard(self, code, action, *args):
        """Run ``action``; on any exception log it and set ``error_code``. Returns success."""
        try:
            action(*args)
            return True
        except _phys.DivergenceError as exc:
            self._fail(_phys.DivergenceError.error_code, str(exc))
        except _phys.ModelError as exc:
            self._fail(code, str(exc))
        except Exception as exc:  # noqa: BLE001 - nothing may escape into pythonfmu
            self._fail(ERROR_INTERNAL, f"internal error: {type(exc).__name__}: {exc}")
        except BaseException as exc:  # a host's Ctrl-C landing here must not kill the instance
            self._fail(ERROR_INTERNAL, f"interrupted: {type(exc).__name__}")
        return False

    # -- FMI life cycle --------------------------------------------------------------------------
    def setup_experiment(self, start_time=0.0, stop_time=None, tolerance=None):
        self._start_time = float(start_time)
        self._stop_time = None if stop_time is None else float(stop_time)

    def exit_initialization_mode(self):
        if self.error_code != ERROR_OK:
            return
        self._guard(ERROR_PARAMETER, self.model.initialize, self._start_time, self._stop_time)

    def do_step(self, current_time, step_size):
        if self.error_code != ERROR_OK:
            return False
        if not self.model.initialized:
            self._fail(ERROR_STEP, "doStep before a successful initialization")
            return False
        if not (math.isfinite(step_size) and step_size >= 0.0):
            self._fail(ERROR_STEP, f"doStep with communicationStepSize = {step_size!r}: it must "
                                   f"be a finite number >= 0 s")
            return False
        gap = abs(current_time - self.model.time)
        if not math.isfinite(current_time) or gap > _TIME_SLACK * max(1.0, abs(current_time)):
            self._fail(ERROR_STEP, f"doStep from t = {current_time!r} but the model is at "
                                   f"t = {self.model.time!r}")
            return False
        # The host's step end, not model.time + step, so the two clocks cannot drift apart.
        return self._guard(ERROR_STEP, self.model.advance, current_time + step_size)

    # -- FMU state: the whole run, not only the registered variables ---------------------------
    def _get_fmu_state(self):
        return {"model": self.model.get_snapshot(), "error_code": self.error_code,
                "start_time": self._start_time, "stop_time": self._stop_time}

    def _set_fmu_state(self, state):
        def restore():
            self.model.set_snapshot(state["model"])
            self.error_code = int(state["error_code"])
            self._start_time = state["start_time"]
            self._stop_time = state["stop_time"]
        self._guard(ERROR_INTERNAL, restore)


def _slave(model: str):
    """The slave class of FMU ``model``, named after it (pythonfmu finds it by its class)."""
    return type(model, (PhysicsSlave,), {
        "MODEL": model, "description": _phys.interface(model).description,
        "__module__": __name__, "__qualname__": model})


HalfTruck = _slave("HalfTruck")
Road = _slave("Road")
Controller = _slave("Controller")
# The catalogue vehicles' FMUs (halftruck_phys.vehicle_fmu).
Rigid2 = _slave("Rigid2")
Rigid3 = _slave("Rigid3")
Artic5 = _slave("Artic5")
