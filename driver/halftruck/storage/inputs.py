"""Local copies of inputs that arrive by value: a :class:`~halftruck.records.profile.RoadProfile`
becomes a file where the process that runs the FMU (a worker on any machine) can read it.

Copies are content-addressed (``<sha256>.csv``) in a private folder of this user's temp
directory, written once per machine and atomically, so concurrent workers never read a half
written file and the same profile is never written twice. A profile is checked against the
profile format before its copy is made (messages name where it came from, never the copy), and
the folder keeps the :data:`MAX_COPIES` most recently used copies: writing a new one removes
the oldest.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

from halftruck.records.profile import RoadProfile
from halftruck.storage.files import atomic_write


def _cache_dir() -> Path:
    folder = Path(tempfile.gettempdir()) / f"halftruck-roads-{os.getuid()}"
    folder.mkdir(mode=0o700, exist_ok=True)
    if folder.is_symlink() or folder.stat().st_uid != os.getuid():
        raise OSError(f"{folder} is not this user's own folder; refusing to use it")
    return folder


#: Copies this process has written or checked: sha256 -> (path, its stat signature). Every run
#: of a study reads its profile from here: a stat per run tells an unchanged copy, so it is not
#: read and hashed again per run; a copy changed since (another size, inode or time) is.
_CHECKED: dict[str, tuple[str, tuple]] = {}


def _signature(path: Path) -> tuple | None:
    try:
        st = path.stat()
    except OSError:
        return None
    return (st.st_ino, st.st_size, st.st_mtime_ns)


#: Copies kept in the folder: the most recently used ones.
MAX_COPIES = 16


def _prune(folder: Path, keep: Path) -> None:
    """Remove all but the :data:`MAX_COPIES` most recently used copies (``keep`` stays)."""
    copies = []
    for entry in folder.glob("*.csv"):
        try:
            copies.append((entry.stat().st_mtime_ns, entry))
        except OSError:
            continue  # removed by another process meanwhile
    copies.sort(reverse=True)
    for _, entry in copies[MAX_COPIES:]:
        if entry != keep:
            try:
                entry.unlink()
            except OSError:
                pass


def local_road_file(value) -> str:
    """A path to read ``value`` from: itself for a path, a local copy of a RoadProfile.

    Raises
    ------
    halftruck_phys.files.FileReadError
        For a profile that is not one (checked before a copy is written), naming its
        :attr:`~halftruck.records.profile.RoadProfile.name`.
    """
    if not isinstance(value, RoadProfile):
        return value
    known = _CHECKED.get(value.sha256)
    if known is not None and _signature(Path(known[0])) == known[1]:
        return known[0]
    folder = _cache_dir()
    path = folder / f"{value.sha256}.csv"
    try:
        intact = hashlib.sha256(path.read_bytes()).hexdigest() == value.sha256
    except OSError:
        intact = False
    if intact:
        try:
            os.utime(path)  # used: the pruning keeps the most recently used copies
        except OSError:
            pass
    else:
        value.points()  # the format is checked, naming the user's file, before any copy
        atomic_write(path, value.text.encode())
        _prune(folder, path)
    _CHECKED[value.sha256] = (str(path), _signature(path))
    return str(path)


def with_local_files(params: dict) -> dict:
    """``params`` with a by-value ``road_file`` replaced by its local copy's path."""
    value = params.get("road_file")
    if isinstance(value, RoadProfile):
        return {**params, "road_file": local_road_file(value)}
    return params
