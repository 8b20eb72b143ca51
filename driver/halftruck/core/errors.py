"""The one error base class of input and state the user can fix.

Every such error (a bad flag, file, road, parameter, folder, FMU file or executor) derives from
:class:`HalftruckError`; its message is the one line to print, naming the field and what is
allowed. The CLI maps it to exit status 2 (``halftruck.cli``); a library caller can catch it as
a whole. Each subclass also keeps the built-in base it always had (``ValueError``, ``OSError``,
``RuntimeError``), so code that caught those still works.

A simulation that fails for the model's own reasons (:class:`halftruck.fmu.runner.FmuRunError`,
an Annex II test whose runs failed) is a :class:`SimulationFailure` instead: exit status 1.
"""

from __future__ import annotations


class HalftruckError(Exception):
    """Input or state the user can fix; the message is one line naming the field and the
    allowed range."""


class UsageError(HalftruckError, ValueError):
    """Invalid command-line input (a flag or a combination of flags)."""


class SimulationFailure(Exception):
    """A simulation failed for the model's own reasons; the message carries the FMU's."""
