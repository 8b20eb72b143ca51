"""Reading the user's design bounds (``--bounds``): ``[linear]``, ``[nonlinear]``, ``[air]``
tables of ``name = [low, high]`` (SI), checked against the problem's design box and against
the parameter table's ranges (:data:`halftruck_phys.parameters.PARAM_BY_NAME`, read here, never
copied): a bound the FMU would refuse is refused when the file is read, not on the first
``fmi2SetReal`` after minutes of GA."""

from __future__ import annotations

from pathlib import Path

from halftruck_phys.parameters import PARAM_BY_NAME

from halftruck.model.param_files import InputFileError, read_toml
from halftruck.optim.problem import POINT_SUSPENSIONS, ProblemError, design_box


def read_bounds(path: Path, flag: str = "--bounds") -> dict:
    """Bounds overrides: ``[linear]`` / ``[nonlinear]`` tables of ``name = [low, high]`` (SI)."""
    data = read_toml(path, flag)
    out = {}
    for susp, table in data.items():
        if susp not in POINT_SUSPENSIONS or not isinstance(table, dict):
            raise InputFileError(f"{flag} {path}: top-level tables must be [linear], "
                                 f"[nonlinear] or [air], got {susp!r}")
        try:  # every table, also one the command does not use: a typo there is still a typo
            design_box(susp, table)
        except ProblemError as exc:
            raise InputFileError(f"{flag} {path}: [{susp}] {exc}") from None
        for problem in range_problems(table):
            raise InputFileError(f"{flag} {path}: [{susp}] {problem}")
        out[susp] = table
    return out


#: The FMU parameter a design variable sets, where the names differ (the linear k_sf, k_sr).
VARIABLE_PARAMETER = {"k_sf": "k1", "k_sr": "k3"}


def range_problems(bounds: dict) -> list[str]:
    """Why the bounds ``name -> (low, high)`` (design variables, after
    :func:`~halftruck.optim.problem.design_box`) reach outside their parameters' allowed
    ranges (empty when they do not): every design the optimiser may draw lies between them, so
    both ends must be allowed. The one check of bounds against the parameter table."""
    problems = []
    for name, (low, high) in bounds.items():
        spec = PARAM_BY_NAME[VARIABLE_PARAMETER.get(name, name)]
        for end, value in (("low", low), ("high", high)):
            msg = spec.check(float(value))
            if msg:
                problems.append(f"bounds: {name} = [{float(low):g}, {float(high):g}]: its {end} "
                                f"end {float(value):g} is outside {spec.name}'s allowed range "
                                f"{spec.allowed()}" + (f" ({spec.why})" if spec.why else ""))
                break
    return problems
