"""Reading the user's TOML files of FMU parameters (``--params``, ``--set``); design bounds
(``--bounds``) are :mod:`halftruck.optim.bounds`.

Types are strict: a value of the wrong type is refused naming the field and the expected type
(a boolean is not a number, ``1.5`` is not an integer, ``"12"`` is not a pair of bounds).
"""

from __future__ import annotations

import tomllib
from pathlib import Path

from halftruck_phys.parameters import NAMED_CODES as _CODE_NAMES
from halftruck_phys.parameters import PARAM_BY_NAME, ParameterError, coerce_parameter

from halftruck.core.errors import HalftruckError
from halftruck.storage.files import InputReadError, read_input_text



#: Parameters that also take a name, in TOML as text: name -> {name: code}.
NAMED_CODES = {param: {n: c for c, n in names.items()} for param, names in _CODE_NAMES.items()}


class InputFileError(HalftruckError, ValueError):
    """A file that cannot be used as given; the message names the file, the field and why."""


#: Largest TOML input read [bytes]: the whole parameter table with comments is under 8 KB,
#: bounds and ranges files smaller still; a 30-MB file of unknown names took 32 s and 420 MB
#: to parse before its first name could be refused.
MAX_TOML_BYTES = 1 << 20


def read_toml(path: Path, flag: str) -> dict:
    """The TOML document at ``path`` (at most :data:`MAX_TOML_BYTES`); one readable error for
    missing, oversized or malformed files."""
    try:
        text = read_input_text(path, flag, MAX_TOML_BYTES)
    except InputReadError as exc:
        raise InputFileError(str(exc)) from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputFileError(f"{flag}: cannot read {path} as TOML: {exc}") from None
    except RecursionError:
        raise InputFileError(f"{flag} {path}: nested too deeply to be a parameter file"
                             ) from None


def coerce_param(name: str, value) -> object:
    """``value`` for FMU parameter ``name`` (text is parsed, typed values must fit the kind)."""
    try:
        return coerce_parameter(name, value)
    except ParameterError as exc:
        raise InputFileError(str(exc)) from None


def read_params(path: Path, flag: str = "--params") -> dict:
    """FMU parameters from a TOML file: ``NAME = value`` at the top level or under ``[params]``
    (not both)."""
    data = read_toml(path, flag)
    if "params" in data:
        extra = [k for k in data if k != "params"]
        if extra:
            raise InputFileError(f"{flag} {path}: {extra[0]!r} is outside [params]; put every "
                                 f"parameter in the [params] table (or none there)")
        data = data["params"]
        if not isinstance(data, dict):
            raise InputFileError(f"{flag} {path}: [params] must be a table of NAME = value")
    out = {}
    for name, value in data.items():
        if isinstance(value, dict):
            raise InputFileError(f"{flag} {path}: [{name}] is not a parameter table; use "
                                 f"[params]")
        spec = PARAM_BY_NAME.get(name)
        if (isinstance(value, str) and spec is not None and spec.kind != "string"
                and not value.strip().lower() in NAMED_CODES.get(name, {})):
            # TOML has typed values: text where a number or boolean belongs is a mistake
            # (``gravity = "true"``), not something to parse.
            named = NAMED_CODES.get(name)
            raise InputFileError(f"{flag} {path}: {name} = {value!r} is text; write it as a "
                                 f"TOML {spec.kind} without quotes (allowed {spec.allowed()})"
                                 + (f" or one of the names {', '.join(map(repr, named))}"
                                    if named else ""))
        try:
            out[name] = coerce_param(name, value)
        except InputFileError as exc:
            raise InputFileError(f"{flag} {path}: {exc}") from None
    return out


def parse_pairs(pairs, flag: str = "--set", allowed: tuple | None = None) -> dict:
    """``NAME=VALUE`` texts (``--set``) as parameters; ``allowed``: the names ``flag`` takes."""
    out = {}
    for pair in pairs or []:
        name, sep, raw = (part.strip() for part in pair.partition("="))
        if not sep or (allowed is not None and name not in allowed):
            names = f" with NAME one of {', '.join(allowed)}" if allowed else ""
            raise InputFileError(f"{flag} {pair!r}: expected NAME=VALUE{names}")
        try:
            out[name] = coerce_param(name, raw)
        except InputFileError as exc:
            raise InputFileError(f"{flag}: {exc}") if flag != "--set" else exc from None
    return out
