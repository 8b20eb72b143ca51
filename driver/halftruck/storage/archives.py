"""Zip archives from outside (an ``.ssp``, an ``.fmu``) read with bounds: what an entry inflates
to is checked before anything is inflated or written.

A zip's central directory declares each entry's inflated size, and Python's reader never
yields more than that size (it stops there and checks the CRC), so a bound on the declared
sizes bounds what is unpacked. Three bounds, per archive: each entry's size, the sum over the
entries, and each large entry's inflation ratio (deflate reaches about 1000:1 on a run of
zeros; real FMUs and XML stay below 20:1).
"""

from __future__ import annotations

import shutil
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path

from halftruck.core.errors import HalftruckError

#: What reading an archive can raise besides OSError: a bad zip, a truncated stream, a
#: flipped byte in a deflated entry (zlib), a wrong CRC (BadZipFile).
ZIP_ERRORS = (zipfile.BadZipFile, zipfile.LargeZipFile, zlib.error, EOFError,
              NotImplementedError)


class ArchiveError(HalftruckError, ValueError):
    """An archive whose entries would inflate beyond the bounds; the message names which."""


@dataclass(frozen=True)
class Bounds:
    """How much one archive may unpack [bytes], and the largest inflation ratio of an entry
    of more than ``ratio_from`` bytes."""

    entry: int
    total: int
    ratio: float = 200.0
    ratio_from: int = 1 << 20


#: An FMU: this project's are 1 MB zipped and 3 MB unpacked (numba's cache included).
FMU_BOUNDS = Bounds(entry=200_000_000, total=500_000_000)
#: An SSP: three FMUs (each stored as one entry) and its XML.
SSP_BOUNDS = Bounds(entry=200_000_000, total=600_000_000)
#: One SSD or SSV document: this project's are a few kB.
MAX_XML_BYTES = 4_000_000


def check_bounds(z: zipfile.ZipFile, label: str, bounds: Bounds) -> None:
    """Refuse archive ``z`` (named ``label`` in messages) when an entry's declared size, the
    sum of them, or a large entry's ratio passes ``bounds``; reads no entry."""
    total = 0
    for info in z.infolist():
        size = info.file_size
        if size > bounds.entry:
            raise ArchiveError(f"{label}: entry {info.filename!r} inflates to {size} bytes, "
                               f"more than the {bounds.entry} an entry may")
        if size > bounds.ratio_from and size > bounds.ratio * max(info.compress_size, 1):
            raise ArchiveError(f"{label}: entry {info.filename!r} inflates {size} bytes from "
                               f"{info.compress_size} (more than {bounds.ratio:g}:1): a zip "
                               f"bomb, not a model file")
        total += size
        if total > bounds.total:
            raise ArchiveError(f"{label}: its entries inflate to more than {bounds.total} "
                               f"bytes")


def read_entry(z: zipfile.ZipFile, name: str, label: str, max_bytes: int) -> bytes:
    """Entry ``name`` of ``z``, refused (before it is inflated) when it declares more than
    ``max_bytes``."""
    size = z.getinfo(name).file_size
    if size > max_bytes:
        raise ArchiveError(f"{label}: {name} inflates to {size} bytes, more than the "
                           f"{max_bytes} such a file may")
    return z.read(name)


def copy_entry(z: zipfile.ZipFile, name: str, target: Path) -> Path:
    """Write entry ``name`` of ``z`` (whose bounds :func:`check_bounds` checked) to ``target``."""
    with z.open(name) as src, open(target, "wb") as dst:
        shutil.copyfileobj(src, dst, 1 << 20)
    return target


def extract_all(z: zipfile.ZipFile, target: Path, label: str, bounds: Bounds = FMU_BOUNDS
                ) -> Path:
    """:meth:`zipfile.ZipFile.extractall` into ``target`` after :func:`check_bounds`."""
    check_bounds(z, label, bounds)
    z.extractall(target)
    return target
