"""The road-profile file (``road = 5``, ``road_file``): its format, and its one reader.

The format
----------
A profile file is UTF-8 text (a leading byte-order mark is allowed), lines ending in LF or
CR LF:

* blank lines, and lines whose first non-blank character is ``#``, are comments;
* the first other line may be a header of two names, ``distance_m,elevation_m``;
* every other line is one point: ``distance,elevation`` in metres, **two fields separated by
  one comma**, each a decimal number with a **point** as the decimal mark (``12.5``,
  ``-0.0031``, ``1.2e-3``), blanks around a field allowed;
* distances increase strictly from line to line; at least two points.

Anything else is refused with the line number and the reason, never read in part: a semicolon
or a tab as the separator (the European spreadsheet export ``0;0,0129`` or ``0<TAB>0,0129``), a
decimal comma, a third column, thousands separators, ``nan``/``inf``, hexadecimal. The line
itself is not quoted: a mistaken ``road_file`` may be a secret file.
"""

from __future__ import annotations

import math
import os
import re

from .files import FileReadError, read_regular_text, shortened

#: Largest profile file read [bytes] (a 50-km profile at 1-cm spacing is about 100 MB).
MAX_PROFILE_BYTES = 200_000_000

#: One field: a decimal number with a point as its decimal mark, optionally an exponent.
_NUMBER = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?")
#: A header name: a letter first, then letters, digits, ``_ - . [ ] ( ) /`` and blanks.
_NAME = re.compile(r"[A-Za-z][\w\-.\[\]()/ ]*")

FORMAT_HELP = ("two comma-separated fields per line, distance [m] and elevation [m], with a "
               "point as the decimal mark, an optional header line and # comments")


def _line_error(name: str, number: int, reason: str) -> FileReadError:
    return FileReadError(f"{name} line {number}: {reason}; a profile has {FORMAT_HELP}")


def parse_profile(text: str, name: str) -> tuple[list[float], list[float]]:
    """Distance [m] and elevation [m] columns of the profile ``text`` (the format above).

    ``name`` names the file in messages (the user's path, never a copy).

    Raises
    ------
    FileReadError
        Naming the file, the line and the reason.
    """
    xs: list[float] = []
    zs: list[float] = []
    header_allowed = True
    for number, raw in enumerate(text.splitlines(), 1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        for sep, what in ((";", "a semicolon"), ("\t", "a tab")):
            if sep in line:
                raise _line_error(name, number, f"{what} separates the fields")
        fields = [f.strip() for f in line.split(",")]
        if len(fields) != 2:
            raise _line_error(name, number, f"{len(fields)} comma-separated fields, not 2 "
                              f"(a third column, or a decimal comma?)")
        numeric = [bool(_NUMBER.fullmatch(f)) for f in fields]
        if header_allowed and not any(numeric) and all(_NAME.fullmatch(f) for f in fields):
            header_allowed = False
            continue  # the header
        header_allowed = False
        if not all(numeric):
            raise _line_error(name, number, "a field is not a decimal number")
        x, z = float(fields[0]), float(fields[1])
        if not (math.isfinite(x) and math.isfinite(z)):
            raise _line_error(name, number, "a value is not finite")
        if xs and not x > xs[-1]:
            raise FileReadError(f"{name} line {number}: distance {x:g} m does not increase "
                                f"(previous {xs[-1]:g} m)")
        xs.append(x)
        zs.append(z)
    if len(xs) < 2:
        raise FileReadError(f"{name} holds {len(xs)} point(s); at least 2 are needed "
                            f"({FORMAT_HELP})")
    return xs, zs


def file_name(path) -> str:
    """How messages name the profile file at ``path`` (a path longer than 160 characters cut
    in its middle: a message stays one readable line)."""
    return f"road_file {shortened(os.fspath(path))!r}"


def read_profile(path, max_bytes: int = MAX_PROFILE_BYTES) -> tuple[list[float], list[float]]:
    """:func:`parse_profile` of the regular file ``path``, read boundedly
    (:func:`halftruck_phys.files.read_regular_file`: no FIFO or device, at most ``max_bytes``).

    Raises
    ------
    FileReadError
        Naming the file and the reason.
    """
    name = file_name(path)
    return parse_profile(read_regular_text(path, name, max_bytes), name)


_cache: dict = {}


def load_profile(path) -> tuple[list[float], list[float]]:
    """:func:`read_profile`, cached per process by path, size and modification time."""
    try:
        st = os.stat(path)
        key = (os.fspath(path), st.st_ino, st.st_size, st.st_mtime_ns)
    except (OSError, ValueError):
        key = None
    if key is not None and key in _cache:
        return _cache[key]
    data = read_profile(path)
    if key is not None:
        _cache.clear()  # one file at a time: a profile can be large
        _cache[key] = data
    return data
