"""Paths the system can take: the one rule for every path a user gives (flags, build
destinations)."""

from __future__ import annotations

import os

#: Longest path and path component the system takes [bytes] (Linux PATH_MAX, NAME_MAX).
PATH_MAX, NAME_MAX = 4095, 255


def path_length_problem(text: str) -> str | None:
    """Why the system cannot take the path ``text`` (None: it can); the path itself is not
    repeated, so the message stays one short line."""
    size = len(os.fsencode(text))
    if size > PATH_MAX:
        return f"a path of {size} bytes; at most {PATH_MAX}"
    longest = max((len(os.fsencode(part)) for part in text.split("/")), default=0)
    if longest > NAME_MAX:
        return f"a path with a {longest}-byte name in it; at most {NAME_MAX} per name"
    return None
