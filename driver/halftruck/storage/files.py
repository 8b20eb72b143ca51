"""Writing output files safely: atomically, durably, never through a planted link; folder locks.

Every file the driver writes goes through :func:`atomic_write`: the bytes go to a fresh
temporary file (created exclusively under a random name, so a symbolic link planted in the
folder is never followed), are fsync'ed, and the temporary file is renamed over the target (a
rename replaces a link at the target instead of writing through it). A reader sees the old file
or the new one, never half of one, even after a power cut.
"""

from __future__ import annotations

import fcntl
import io
import json
import os
import socket
import sys
import tempfile
import time
from pathlib import Path

from halftruck.core.errors import HalftruckError
from halftruck.records.serial import jsonable


class OutputError(HalftruckError, OSError):
    """An output folder or file that cannot be used; the message names it and why."""


class InputReadError(HalftruckError, ValueError):
    """An input file that cannot be read as given; the message names it and why."""


#: Most bytes read from any input file (TOML, JSON records): the largest record a study
#: writes (a sweep's ``sweep.json``) is well under a megabyte; a larger file is not ours.
MAX_INPUT_BYTES = 64 << 20


def read_input_text(path: Path, what: str, max_bytes: int = MAX_INPUT_BYTES) -> str:
    """The UTF-8 text of the regular file ``path`` (a leading BOM dropped).

    ``what`` (the flag or the role of the file) starts the error message. The reading is
    :func:`halftruck_phys.files.read_regular_file`'s, the FMU's own: only regular files, at
    most ``max_bytes`` of them, opened without blocking, so a FIFO, a device (``/dev/zero``) or
    a huge file is refused at once instead of blocking or filling the memory.

    Raises
    ------
    InputReadError
        For a missing, non-regular, unreadable, too large or non-UTF-8 file.
    """
    from halftruck_phys.files import FileReadError, read_regular_text

    try:
        return read_regular_text(path, f"{what} {path}" if what else str(path), max_bytes)
    except FileReadError as exc:
        raise InputReadError(str(exc)) from None


def read_json_file(path: Path, what: str = "", max_bytes: int = MAX_INPUT_BYTES):
    """The JSON data of the regular file ``path`` (see :func:`read_input_text`);
    InputReadError for invalid or absurdly nested JSON (the parser's recursion limit is an
    error of the file, not a traceback)."""
    text = read_input_text(path, what, max_bytes)
    name = f"{what} {path}" if what else str(path)
    try:
        return json.loads(text)
    except ValueError as exc:
        raise InputReadError(f"{name}: not valid JSON (line {getattr(exc, 'lineno', '?')})"
                             ) from None
    except RecursionError:
        raise InputReadError(f"{name}: nested too deeply to be a halftruck record") from None


def atomic_write(path: Path, data: bytes | str) -> None:
    """Replace ``path`` with ``data`` atomically and durably (see the module docstring)."""
    path = Path(path)
    if path.is_dir() and not path.is_symlink():
        raise OutputError(f"{path} is a folder; it must be a file (move it away)")
    blob = data.encode() if isinstance(data, str) else data
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        raise write_error(path, exc) from None
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(blob)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        if isinstance(exc, OSError):  # ENOSPC, EDQUOT, EIO, EROFS: one line, the old file kept
            raise write_error(path, exc) from None
        raise
    try:  # the rename itself is durable only once the folder is synced
        dir_fd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)
    except OSError:
        pass


def write_error(path: Path, exc: OSError) -> OutputError:
    """The one-line error of a write to ``path`` that failed with ``exc`` (disk full, ...)."""
    return OutputError(f"{path}: cannot be written ({exc.strerror or exc}); nothing there was "
                       f"replaced")


def write_json(path: Path, data) -> None:
    """Write ``data`` as indented JSON (non-finite numbers as null) with :func:`atomic_write`."""
    atomic_write(path, json.dumps(jsonable(data), indent=2) + "\n")


def save_figure(fig, path: Path, dpi: int = 110) -> None:
    """Render a ``matplotlib.figure.Figure`` to ``path`` (format from its suffix) atomically."""
    buf = io.BytesIO()
    fig.savefig(buf, format=Path(path).suffix.lstrip(".") or "png", dpi=dpi)
    atomic_write(path, buf.getvalue())


def check_output_dir(path: Path, flag: str = "--out") -> None:
    """Prove, without creating anything, that ``path`` is or can become a writable folder.

    ``flag`` (the option that named it, or "") starts the error message.

    Raises
    ------
    OutputError
        When ``path`` is a file, or it (or the nearest existing folder above it, which would
        hold it) does not accept a new entry.
    """
    path = Path(path)
    name = f"{flag} {path}" if flag else str(path)
    if path.exists() and not path.is_dir():
        raise OutputError(f"{name}: exists and is not a folder")
    existing = path
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        raise OutputError(f"{name}: {existing} is not a folder")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise OutputError(f"{name}: {existing} is not writable")


def ensure_output_dir(path: Path, flag: str = "--out") -> Path:
    """Create ``path`` if needed and prove it writable, before any work is done.

    Raises
    ------
    OutputError
        When ``path`` is a file, cannot be created, or does not accept a new file.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputError(f"{flag} {path}: exists and is not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as exc:
        raise OutputError(f"{flag} {path}: not writable ({exc.strerror or exc})") from None
    return path


def stale_holder(holder: str) -> bool:
    """Whether the lock record ``holder`` (``pid N on HOST since ...``) names a process of
    this host that is not alive (a lock of another host, or a record not in that form, is
    never stale: nothing here can tell)."""
    import re

    found = re.match(r"pid (\d+) on (\S+) since ", holder)
    if not found or found.group(2) != socket.gethostname():
        return False
    pid = int(found.group(1))
    if pid == os.getpid():
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except PermissionError:  # alive, another user's
        return False
    return False


class FolderLock:
    """An exclusive lock on an output folder, held while a run writes into it.

    The lock is ``flock`` on ``DIR/.lock`` (released by the kernel when the last process that
    holds the file open ends); the file records who holds it (``pid N on HOST since ...``), for
    the message the next run shows. A process forked from an interrupted run (a worker left
    behind) still holds the flock though its owner is gone: a lock held for a pid that is not
    alive on this host is stale, and is taken over (a fresh ``.lock`` renamed over it, saying
    so on stderr). A lock of another host is never judged: its pid means nothing here.
    """

    NAME = ".lock"

    def __init__(self, folder: Path):
        self.path = Path(folder) / self.NAME
        self._fd: int | None = None

    @property
    def held(self) -> bool:
        return self._fd is not None

    def _take(self, fd: int, take_over: bool = False) -> int:
        """Lock ``fd`` (the open ``.lock``) and return the descriptor that holds the lock: a
        fresh one when a stale lock was taken over (``take_over``; else the stale lock only
        passes :meth:`check_free`)."""
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            if take_over:  # a record left by a run that ended without releasing (killed)
                holder = os.pread(fd, 4096, 0).decode("utf-8", "replace").strip()
                if stale_holder(holder):
                    print(f"halftruck: {self.path.parent}: took over the stale lock of an "
                          f"interrupted run ({holder}: that process is not alive)",
                          file=sys.stderr)
            return fd
        except BlockingIOError:
            holder = os.pread(fd, 4096, 0).decode("utf-8", "replace").strip()
        if stale_holder(holder):
            if not take_over:
                return fd
            os.close(fd)
            return self._replace(holder)
        os.close(fd)
        raise OutputError(f"{self.path.parent} is in use by another run ("
                          f"{holder or 'another process'}); wait for it to finish or use "
                          f"another output folder")

    def _replace(self, holder: str) -> int:
        """A fresh, locked ``.lock`` renamed over the stale one held for ``holder``."""
        fresh = self.path.with_name(f"{self.NAME}.{os.getpid()}")
        fd = os.open(fresh, os.O_RDWR | os.O_CREAT | os.O_TRUNC | os.O_NOFOLLOW | os.O_CLOEXEC,
                     0o644)
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # a new file: no one else holds it
        os.replace(fresh, self.path)
        print(f"halftruck: {self.path.parent}: took over the stale lock of an interrupted run "
              f"({holder}: that process is not alive)", file=sys.stderr)
        return fd

    def check_free(self) -> None:
        """Raise :class:`OutputError` naming the holder when another run holds the folder
        (creates nothing)."""
        try:
            fd = os.open(self.path, os.O_RDONLY | os.O_NOFOLLOW | os.O_CLOEXEC)
        except FileNotFoundError:
            return
        except OSError as exc:
            raise OutputError(f"{self.path.parent}: cannot read its lock ({exc.strerror})") from None
        os.close(self._take(fd))

    def acquire(self) -> "FolderLock":
        try:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o644)
        except OSError as exc:
            raise OutputError(f"{self.path.parent}: cannot take its lock ({exc.strerror})") from None
        fd = self._take(fd, take_over=True)
        os.ftruncate(fd, 0)
        os.write(fd, (f"pid {os.getpid()} on {socket.gethostname()} since "
                      f"{time.strftime('%Y-%m-%d %H:%M:%S')}: "
                      f"{' '.join(os.path.basename(a) if i == 0 else a for i, a in enumerate(sys.argv))}"
                      ).encode())
        self._fd = fd
        return self

    def release(self) -> None:
        if self._fd is not None:
            try:  # no record left behind: a record in a free lock means a killed run
                os.ftruncate(self._fd, 0)
            except OSError:
                pass
            os.close(self._fd)  # closing drops the flock
            self._fd = None

    def __enter__(self):
        return self.acquire()

    def __exit__(self, *exc):
        self.release()
