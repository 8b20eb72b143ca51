"""The one rule for settings dataclasses (``GASettings``, ``ParetoSettings``): each field carries
its command-line help (``metadata["help"]``, and ``metadata["flag"]`` when the flag is not
``--field-name``), and :func:`check_settings` checks every field's type, then its range."""

from __future__ import annotations

import math
from dataclasses import field, fields

from halftruck.core.errors import UsageError

#: Every seed (GA, front, differential evolution, samples) is in [0, 2^32): numpy's and scipy's
#: generators take it as is. The one home of that range.
SEED_LIMIT = 2**32
SEED_RANGE_TEXT = "in [0, 2^32)"


def seed_ok(seed) -> bool:
    """Whether ``seed`` is an integer in [0, 2^32)."""
    return isinstance(seed, int) and not isinstance(seed, bool) and 0 <= seed < SEED_LIMIT


def check_seed(seed, flag: str) -> int:
    """``seed`` if :func:`seed_ok`, else a :class:`~halftruck.core.errors.UsageError` naming
    ``flag``."""
    if not seed_ok(seed):
        raise UsageError(f"{flag} {seed} must be {SEED_RANGE_TEXT}")
    return seed


_EXPECTED = {"int": "an integer", "float": "a finite number", "bool": "true or false",
             "str": "text"}


def setting(default, help: str, flag: str | None = None):
    """A settings field with its default and its command-line help."""
    return field(default=default, metadata={"help": help, "flag": flag})


def check_settings(settings, label: str, rules) -> None:
    """Raise ValueError naming the first field of ``settings`` of the wrong type (a ``None``
    is allowed where the annotation says so), then the first ``(name, ok, allowed)`` of
    ``rules()`` that fails: ``"<label> <name> = <value> must be <allowed>"``. ``rules`` is a
    callable, evaluated only once every type is right."""
    for f in fields(settings):
        value = getattr(settings, f.name)
        kind = f.type.split(" |")[0]
        if value is None and "None" in f.type:
            continue
        ok = {"int": isinstance(value, int) and not isinstance(value, bool),
              "float": isinstance(value, (int, float)) and not isinstance(value, bool)
              and math.isfinite(value),
              "bool": isinstance(value, bool), "str": isinstance(value, str)}[kind]
        if not ok:
            raise ValueError(f"{label} {f.name} = {value!r} must be {_EXPECTED[kind]}")
    for name, ok, allowed in rules():
        if not ok:
            raise ValueError(f"{label} {name} = {getattr(settings, name)!r} must be {allowed}")
