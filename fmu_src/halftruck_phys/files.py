"""Bounded reading of a file a user names: the one reader of the command line's inputs (TOML,
JSON records, profiles) and of the FMU's ``road_file``.

Only a regular file is read, and at most a stated number of bytes of it: a FIFO, a socket or a
device (``/dev/zero``) is refused at once instead of blocking the caller or filling the memory,
and a file is opened without blocking (``O_NONBLOCK``: opening a FIFO would otherwise wait for a
writer before anything can be checked).
"""

from __future__ import annotations

import os
import stat


def shortened(text: str, most: int = 160) -> str:
    """``text`` cut in its middle to at most ``most`` characters, for a one-line message."""
    if len(text) <= most:
        return text
    half = (most - 5) // 2
    return f"{text[:half]}[...]{text[-half:]}"


class FileReadError(ValueError):
    """A file that cannot be read as given; the message names it and why."""


def read_regular_file(path, name: str, max_bytes: int) -> bytes:
    """The bytes of the regular file ``path``, at most ``max_bytes`` of them.

    Parameters
    ----------
    path : str or os.PathLike
    name : str
        How messages name the file (``--params cfg.toml``, ``road_file '/x.csv'``).
    max_bytes : int
        Largest size read [bytes]; a larger file is refused before it is read.

    Raises
    ------
    FileReadError
        For a missing, non-regular (folder, FIFO, socket, device), unreadable or too large
        file.
    """
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    except FileNotFoundError:
        raise FileReadError(f"{name}: file not found") from None
    except (OSError, ValueError) as exc:  # ValueError: a NUL byte in the path
        raise FileReadError(f"{name}: cannot be read "
                            f"({getattr(exc, 'strerror', None) or exc})") from None
    try:
        info = os.fstat(fd)
        if stat.S_ISDIR(info.st_mode):
            raise FileReadError(f"{name}: is a folder, not a file")
        if not stat.S_ISREG(info.st_mode):
            raise FileReadError(f"{name}: not a regular file (a FIFO, socket or device is "
                                f"not read)")
        if info.st_size > max_bytes:
            raise FileReadError(f"{name}: {info.st_size} bytes; at most {max_bytes} are read")
        chunks, total = [], 0
        while total <= max_bytes:
            chunk = os.read(fd, min(1 << 20, max_bytes + 1 - total))
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
    except OSError as exc:
        raise FileReadError(f"{name}: cannot be read ({exc.strerror or exc})") from None
    finally:
        os.close(fd)
    if total > max_bytes:  # it grew while we read
        raise FileReadError(f"{name}: more than {max_bytes} bytes; at most that is read")
    return b"".join(chunks)


def read_regular_text(path, name: str, max_bytes: int) -> str:
    """:func:`read_regular_file` decoded as UTF-8 (a leading byte-order mark dropped)."""
    blob = read_regular_file(path, name, max_bytes)
    try:
        return blob.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise FileReadError(f"{name}: not UTF-8 text (byte {exc.start})") from None
