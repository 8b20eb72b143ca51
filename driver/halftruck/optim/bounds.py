"""Reading the user's design bounds (``--bounds``): ``[linear]``, ``[nonlinear]``, ``[air]``
tables of ``name = [low, high]`` (SI), checked against the problem's design box."""

from __future__ import annotations

from pathlib import Path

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
        out[susp] = table
    return out
