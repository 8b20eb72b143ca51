"""FMI 2.0 co-simulation slave of the half-truck model (pythonfmu).

Thin by design: it declares the variables and forwards to the pure physics package, whose
import name the build (``halftruck.fmu.build``) replaces with a content-hashed one (see
``PHYSICS_PACKAGE``).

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


_PARAMETER, _OUTPUT, _ERROR_CODE = range(3)
_KINDS = {"real": Real, "integer": Integer, "boolean": Boolean, "string": String}
_table = None  # value reference -> (role, name, kind), built once per process
_declared = None


def _unused(*_):
    raise RuntimeError("HalfTruck reads its variables through its value-reference tables")


def _build_variables():
    """The FMU's variables in declaration order (value reference = position)."""
    global _table, _declared
    table, variables = [], []
    for spec in _phys.PARAMETERS:
        unit = f" [{spec.unit}]" if spec.unit else ""
        variables.append(_KINDS[spec.kind](
            spec.name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
            description=f"{spec.description}{unit}; allowed {spec.allowed()}",
            getter=_unused, setter=_unused))
        table.append((_PARAMETER, spec.name, spec.kind))
    for name, (unit, text) in _phys.OUTPUTS.items():
        variables.append(Real(
            name, causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
            description=f"{text} [{unit}]", getter=_unused))
        table.append((_OUTPUT, name, "real"))
    variables.append(Integer(
        "error_code", causality=Fmi2Causality.local, variability=Fmi2Variability.discrete,
        description="0 ok; 1 invalid parameter; 2 failed step; 3 internal error; 4 the "
                    "state diverged (the parameters make the model unstable); the reason is "
                    "logged", getter=_unused, setter=None))
    table.append((_ERROR_CODE, "error_code", "integer"))
    declared = OrderedDict()
    for vr, var in enumerate(variables):
        var.value_reference = vr
        declared[vr] = var
    _table, _declared = table, declared


def _variables():
    if _declared is None:
        _build_variables()
    return _declared


#: Value references a host read together -> their output names (() when one is no output).
_output_reads: dict = {}


def _output_names(vrs: tuple) -> tuple:
    """The output names of ``vrs``, or () when one of them is not a Real output."""
    names = []
    for vr in vrs:
        entry = _table[vr] if isinstance(vr, int) and 0 <= vr < len(_table) else None
        if entry is None or entry[0] != _OUTPUT:
            return ()
        names.append(entry[1])
    if len(_output_reads) > 1024:  # a host reading ever new combinations: keep it bounded
        _output_reads.clear()
    return tuple(names)


def _lookup(vr, kind):
    """(role, name) of value reference ``vr``; TypeError when it is not a ``kind`` variable."""
    try:
        role, name, declared = _table[vr]
    except (IndexError, TypeError):
        raise KeyError(f"no variable with valueReference={vr}") from None
    if declared != kind:
        raise TypeError(f"Variable with valueReference={vr} is not of type {kind.capitalize()}!")
    return role, name


class HalfTruck(Fmi2Slave):
    author = "halftruck project"
    description = ("4-DOF half truck (bounce, pitch, two unsprung masses) with cubic nonlinear "
                   "suspension springs, linear dampers and linear damped tyres, on a sine, bump, "
                   "random, ISO 8608 or measured road; running road-damage, ISO 2631-1 "
                   "weighted comfort, dynamic-load and fourth-power road-stress indices.")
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
        self.modelName = self.__class__.__name__
        self.description = self.default_experiment = None  # the class's are what the XML uses
        _drop_repeated_path(kwargs.get("resources"))
        if not _announced:
            _announced = True
            self.log(f"physics backend: {_phys.BACKEND} (Python {sys.version.split()[0]})",
                     Fmi2Status.ok, category="logAll")
        # pythonfmu re-creates the slave at every fmi2Reset, so this constructor stays cheap:
        # the variables are declared once per process (_variables) and every value is read and
        # written through the value-reference tables below, not through per-instance closures.
        self.model = _phys.HalfTruckModel()
        self.error_code = ERROR_OK
        self._start_time = 0.0
        self._stop_time = None
        self.vars = _variables()

    # -- variables: one table per process --------------------------------------------------------
    def _read(self, vr, kind):
        role, name = _lookup(vr, kind)
        if role == _OUTPUT:
            # Zeros until initialization: real outputs here would JIT-compile the kernel at
            # fmi2Instantiate and at every fmi2Reset.
            return self.model.output(name) if self.model.initialized else 0.0
        if role == _PARAMETER:
            return self.model.params[name]
        return self.error_code

    def _write(self, vr, kind, value):
        role, name = _lookup(vr, kind)
        if role != _PARAMETER:
            raise TypeError(f"variable with valueReference={vr} ({name}) cannot be set")
        self._guard(ERROR_PARAMETER, self.model.set, name, value)

    def get_real(self, vrs):
        # A host reads the same outputs after every run (or every step): their names are
        # looked up once per list of value references.
        key = tuple(vrs)
        names = _output_reads.get(key)
        if names is None:
            names = _output_reads.setdefault(key, _output_names(key))
        if names and self.model.initialized:
            return [float(v) for v in self.model.output_values(names)]
        return [float(self._read(vr, "real")) for vr in vrs]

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
