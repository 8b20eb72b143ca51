"""How records become JSON: NumPy scalars and arrays as Python ones, non-finite floats as null."""

from __future__ import annotations

import dataclasses
import math
import sys
import types
import typing

from halftruck.records.profile import RoadProfile


#: Keys of a record that tell the clock, not the result: two runs of one study differ there.
CLOCK_KEYS = frozenset({"wall_time_s", "sim_seconds"})


def clock_free(data):
    """``data`` (a record's dict, or JSON data) without its :data:`CLOCK_KEYS`, at any depth:
    what two runs of the same study must agree on."""
    if isinstance(data, dict):
        return {k: clock_free(v) for k, v in data.items() if k not in CLOCK_KEYS}
    if isinstance(data, list):
        return [clock_free(v) for v in data]
    return data


def jsonable(value):
    """``value`` with NumPy scalars and arrays as Python ones, and non-finite floats as None."""
    if isinstance(value, dict):
        return {k: jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, float):  # NumPy's float64 too
        return float(value) if math.isfinite(value) else None
    if isinstance(value, RoadProfile):  # by name, as the path it replaces (records/profile.py)
        return value.name
    # No NumPy value can exist before NumPy is imported, and this module does not import it
    # (the CLI's --help and argument errors never load it).
    np = sys.modules.get("numpy")
    if np is None or isinstance(value, (str, int, bool)) or value is None:
        return value
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, np.floating):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


# -- records <-> JSON data, one rule for every record --------------------------------------------

def record_dict(record) -> dict:
    """Every field of the dataclass ``record`` as JSON data; nested records by their
    ``to_dict`` (a :class:`Record`'s, or a record's own special form), ``record.json_extra()``
    (derived values a reader wants beside the fields) merged in."""
    out = {f.name: _plain(getattr(record, f.name)) for f in dataclasses.fields(record)
           if f.metadata.get("json", True)}
    extra = getattr(record, "json_extra", None)
    if extra is not None:
        out.update(extra())
    return jsonable(out)


def _plain(value):
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return value.to_dict()  # every record has one: Record's, or its own special form
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def record_from_dict(cls, data):
    """The ``cls`` record of JSON data ``data``, each field converted by its annotation
    (``float``: null is NaN, the form :func:`jsonable` gives it, unless the field's
    ``metadata["null"]`` says otherwise; ``dict[str, float]``, ``list[Record]``, ``X | None``,
    nested records by their ``from_dict``). A missing field takes its default; a missing field
    without one is a KeyError, a wrong shape a TypeError or ValueError."""
    if not isinstance(data, dict):
        raise TypeError(f"a {cls.__name__} record must be a JSON object, not "
                        f"{type(data).__name__}")
    hints = typing.get_type_hints(cls)
    kwargs = {}
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        if f.name not in data:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise KeyError(f.name)
            continue
        value = data[f.name]
        if value is None and "null" in f.metadata:
            kwargs[f.name] = f.metadata["null"]
            continue
        kwargs[f.name] = _convert(hints[f.name], value, f.name)
    return cls(**kwargs)


def _convert(kind, value, name):
    origin, args = typing.get_origin(kind), typing.get_args(kind)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        (inner,) = [a for a in args if a is not type(None)]
        return _convert(inner, value, name)
    if kind is float:
        return math.nan if value is None else float(value)
    if kind is int:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or value != int(value):
            raise ValueError(f"{name} = {value!r} is not an integer")
        return int(value)
    if kind is bool:
        return bool(value)
    if kind is str:
        return str(value)
    if kind is dict or origin is dict:
        if value is None:
            return {}
        if not isinstance(value, dict):
            raise TypeError(f"{name} must be an object")
        if args:
            return {k: _convert(args[1], v, f"{name}.{k}") for k, v in value.items()}
        return dict(value)
    if kind is list or origin is list:
        if value is None:
            return []
        if not isinstance(value, list):
            raise TypeError(f"{name} must be a list")
        if args:
            return [_convert(args[0], v, f"{name}[{i}]") for i, v in enumerate(value)]
        return list(value)
    if dataclasses.is_dataclass(kind):
        return kind.from_dict(value)
    return value


class Record:
    """A dataclass record whose JSON form is its fields (:func:`record_dict`,
    :func:`record_from_dict`): subclasses write no (de)serialiser of their own."""

    def to_dict(self) -> dict:
        return record_dict(self)

    @classmethod
    def from_dict(cls, d: dict):
        return record_from_dict(cls, d)
