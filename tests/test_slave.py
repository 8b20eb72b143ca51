"""The FMUs' slave source (driver/halftruck/fmu/sources/slaves.py) against pythonfmu's own
Fmi2Slave, whose constructor it replaces (it re-runs at every fmi2Reset)."""

import importlib.util
from pathlib import Path

from pythonfmu import Fmi2Slave

SOURCE = (Path(__file__).resolve().parents[1] / "driver" / "halftruck" / "fmu" / "sources"
          / "slaves.py")


def _slave_module():
    spec = importlib.util.spec_from_file_location("halftruck_slave_under_test", SOURCE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


class _Plain(Fmi2Slave):
    """pythonfmu's constructor as it is."""

    def do_step(self, current_time, step_size):
        return True


def test_the_slave_sets_every_attribute_pythonfmus_constructor_sets():
    plain = _Plain(instance_name="a", resources="/r", visible=True)
    ours = _slave_module().HalfTruck(instance_name="a", resources="/r", visible=True)
    theirs = vars(plain)
    for name, value in theirs.items():
        assert hasattr(ours, name), name
        if name == "modelName":
            assert ours.modelName == "HalfTruck"
        elif name in ("guid", "vars", "log_queue"):  # ours declares variables and logs once
            assert type(getattr(ours, name)) is type(value), name
        else:
            assert getattr(ours, name) == value, name
    # One GUID per process: the modelDescription's is the build's, not this object's.
    again = _slave_module().HalfTruck(instance_name="b")
    assert isinstance(ours.guid, type(plain.guid)) and again.guid is not None
