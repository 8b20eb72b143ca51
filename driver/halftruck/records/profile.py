"""A measured or generated road profile carried by value: the CSV text itself, not a path.

Runs name their road file in ``road_file``. A path on the client's disk means nothing to a
worker on another machine (or in another mount namespace), so every profile a study sends to
workers travels as a :class:`RoadProfile`: the text, pickled with the task. Where a run needs a
file (the FMU's ``road_file`` parameter, the reference's reader), the process that runs it
writes its own content-addressed copy (:func:`halftruck.storage.inputs.local_road_file`).

In JSON records a profile is written as its ``name`` (the path it was read from, or what made
it), as a path was before.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path


#: The last profile parsed in this process: {"sha256", "points"}.
_parsed: dict = {}


def _remember(sha256: str, points) -> None:
    _parsed.clear()  # one profile at a time: it can be large
    _parsed.update(sha256=sha256, points=points)


@dataclass(frozen=True)
class RoadProfile:
    """The text of a road profile CSV (distance [m], elevation [m] per line).

    Attributes
    ----------
    text : str
        The file's content.
    name : str
        Where it came from: the path it was read from, or what generated it.
    """

    text: str
    name: str
    sha256: str = field(init=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "sha256", hashlib.sha256(self.text.encode()).hexdigest())

    @classmethod
    def read(cls, path: Path, max_bytes: int | None = None,
             name: str | None = None) -> "RoadProfile":
        """The profile at ``path``, read boundedly and checked against the profile format
        (:mod:`halftruck_phys.profile_file`) before anything is copied; at most ``max_bytes``
        (default: the FMU's own limit). Messages name ``path`` as given; the record is named
        ``name`` (default: ``path``).

        Raises
        ------
        halftruck_phys.files.FileReadError
            Naming ``path`` (the user's file), the line and the reason.
        """
        from halftruck_phys.profile_file import (MAX_PROFILE_BYTES, file_name, parse_profile,
                                                 read_regular_text)

        text = read_regular_text(path, file_name(path), MAX_PROFILE_BYTES if max_bytes is None
                                 else max_bytes)
        points = parse_profile(text, file_name(path))  # checked before anything is copied
        profile = cls(text=text, name=str(path) if name is None else name)
        _remember(profile.sha256, points)  # parsed once: points() takes it from here
        return profile

    def points(self) -> tuple[list[float], list[float]]:
        """Distance [m] and elevation [m] of the profile, parsed from :attr:`text`; messages
        name :attr:`name`, where it came from."""
        from halftruck_phys.profile_file import file_name, parse_profile

        if _parsed.get("sha256") != self.sha256:
            _remember(self.sha256, parse_profile(self.text, file_name(self.name)))
        return _parsed["points"]

    def __str__(self) -> str:
        return self.name


def profile_points(value) -> tuple[list[float], list[float]]:
    """Distance [m] and elevation [m] of a ``road_file`` value: a :class:`RoadProfile` (its
    text, no file is written) or a path (read boundedly, cached per process)."""
    if isinstance(value, RoadProfile):
        return value.points()
    from halftruck_phys.profile_file import load_profile

    return load_profile(value)
