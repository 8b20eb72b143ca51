"""The model's two modes, by name: the study's reading and the loaded truck.

* ``paper`` -- the study's model as printed: no gravity, every state starts at zero, springs
  measured from their unloaded length, the tyre a linear spring-damper that may pull on the road.
* ``preloaded`` -- the loaded truck: gravity on all masses, the run starts at the static
  equilibrium of the (nonlinear) springs, the tyre leaves the road instead of pulling on it.

A mode is the FMU parameter ``gravity``; this module is the one place that names it. Every
command that simulates designs defaults to ``preloaded`` (``sweep`` to both, side by side), and
every result records the mode it was computed in.
"""

from __future__ import annotations

MODES = ("paper", "preloaded")
#: What each mode is, for --help and reports.
MODE_TEXT = {"paper": "the study's reading: no gravity, all states start at zero",
             "preloaded": "the loaded truck: gravity, static equilibrium, tyres that lift off"}
#: The mode of every command that does not say otherwise.
DEFAULT_MODE = "preloaded"

from halftruck.core.errors import HalftruckError


class ModeError(HalftruckError, ValueError):
    """A mode that is unknown or contradicts an explicit ``gravity``; the message says which."""


def mode_of(params: dict) -> str:
    """The mode of a parameter dict (``gravity`` absent: the FMU's start value, false)."""
    return "preloaded" if params.get("gravity", False) else "paper"


def mode_params(mode: str) -> dict:
    """The FMU parameters of ``mode``."""
    if mode not in MODES:
        raise ModeError(f"mode {mode!r} unknown; allowed: {', '.join(MODES)}")
    return {"gravity": mode == "preloaded"}


def with_mode(params: dict, mode: str | None, explicit: dict | None = None,
              default: str = DEFAULT_MODE) -> dict:
    """``params`` in ``mode`` (``None``: the mode ``params`` already has, if it sets
    ``gravity``, else ``default``).

    ``explicit`` holds the parameters the user gave by name (``--params``, ``--set``): a
    ``gravity`` there that contradicts ``mode`` is a :class:`ModeError`, not silently overridden.
    """
    if mode is None:
        mode = mode_of(params) if "gravity" in params else default
    wanted = mode_params(mode)
    given = (explicit or {}).get("gravity")
    if given is not None and bool(given) != wanted["gravity"]:
        raise ModeError(f"--mode {mode} contradicts gravity = {str(bool(given)).lower()} given "
                        f"as a parameter; drop one of them")
    return {**params, **wanted}
