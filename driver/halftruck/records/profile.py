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
    def read(cls, path: Path, max_bytes: int) -> "RoadProfile":
        """The profile at ``path`` (at most ``max_bytes``; OSError/UnicodeDecodeError as is)."""
        path = Path(path)
        size = path.stat().st_size
        if size > max_bytes:
            raise ValueError(f"road_file {str(path)!r} is {size} bytes; at most {max_bytes} "
                             f"are read")
        return cls(text=path.read_text(encoding="utf-8"), name=str(path))

    def __str__(self) -> str:
        return self.name
