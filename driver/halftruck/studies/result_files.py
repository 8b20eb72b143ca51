"""Reading an ``optimize`` ``result.json`` that a command takes a design from (``--result`` of
the design commands, ``compare-suspensions --design``): the one place such a file is parsed and
its parameters checked, at load, before anything runs.

A result file is the user's input like any other: edited, truncated or from another version, it
may hold a damper of NaN or a bellows of 5 m^2. Each of its fixed and design parameters is
checked against the parameter table (:data:`halftruck_phys.parameters.PARAM_BY_NAME`, the same
check the FMU makes) and the whole set against the model's conditions between parameters
(:func:`halftruck_phys.parameters.validate`), so that such a file is refused in one line
naming the file, the field and its allowed range, not by a traceback or an FMU error later.
"""

from __future__ import annotations

from pathlib import Path

from halftruck_phys.parameters import ParameterError, coerce_parameter, defaults, validate

from halftruck.core.errors import UsageError


def read_result(path: Path, where: str):
    """The :class:`~halftruck.records.results.OptimizationResult` of ``path``, its parameters
    checked (see the module). ``where`` names the input in messages (``--result PATH``,
    ``--design air=PATH``).

    Raises
    ------
    UsageError
        For a file that cannot be read, is not a result record, or holds a parameter outside
        its allowed range (one line: ``where``, the field, the allowed range).
    """
    from halftruck.records.results import OptimizationResult
    from halftruck.storage.files import InputReadError, read_json_file

    try:
        result = OptimizationResult.from_dict(read_json_file(path, where.split()[0]))
    except InputReadError as exc:
        raise UsageError(str(exc)) from None
    except (ValueError, TypeError, KeyError, AttributeError, RecursionError) as exc:
        raise UsageError(f"{where}: not a halftruck result.json ({type(exc).__name__})"
                         ) from None
    base = result.problem.get("base_params", {})
    if not isinstance(base, dict):
        raise UsageError(f"{where}: problem.base_params must be a table of parameters")
    result.problem["base_params"] = checked_params(base, where, "problem.base_params")
    if result.design is not None:
        result.design.params = checked_params(result.design.params, where, "design")
        problems = validate({**defaults(), **result.problem["base_params"],
                             **result.design.params}, ranges=False)
        if problems:
            raise UsageError(f"{where}: {problems[0]}")
    return result


def checked_params(params: dict, where: str, part: str) -> dict:
    """``params`` (a part of a record: ``part``) with every value coerced and checked against
    its parameter's range; a by-value road profile (not a path) is kept as it is."""
    out = {}
    for name, value in params.items():
        if name == "road_file" and not isinstance(value, str):
            out[name] = value  # a profile carried by value: checked where it is read
            continue
        try:
            out[name] = coerce_parameter(name, value)
        except ParameterError as exc:
            raise UsageError(f"{where}: {part}: {exc}") from None
    return out
