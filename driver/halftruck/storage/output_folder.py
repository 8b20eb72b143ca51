"""Who owns an output folder: every command that writes a folder records itself there, refuses
a folder of another command, and holds the folder's lock while it writes.

The record is ``DIR/.halftruck-folder.json`` (``{"format", "command"}``), and it is the only
mark of ownership: a folder without it that holds anything (a user's ``spectral.json`` as
much as their notes) is not the tool's, and nothing in it is replaced; the file names in a
folder are never taken as a sign of who made it. Folders a run makes inside its own (a sweep's
``points``, a front's ``single_objective``) are never followed through a symbolic link: a
planted link would send results, locks and plots elsewhere.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from halftruck.storage.files import (FolderLock, InputReadError, OutputError, atomic_write,
                                     check_output_dir, ensure_output_dir, read_json_file)

OWNER_FILE = ".halftruck-folder.json"
OWNER_FORMAT = "halftruck-folder"

#: The commands that write an output folder (the owner record names one of them).
COMMANDS = ("pareto", "optimize", "sweep", "validate", "simulate", "speeds", "sensitivity",
            "road-friendly", "spectral", "export", "cosim", "semiactive", "compare-suspensions")

#: A run's checkpoint (its one home; :mod:`halftruck.storage.run_folder` writes it).
CHECKPOINT_NAME = "checkpoint.json"


def folder_owner(path: Path) -> str | None:
    """The command that owns folder ``path`` (None: a new or unclaimed folder).

    Raises
    ------
    OutputError
        When the owner record is not one (a link, a folder, malformed).
    """
    path = Path(path)
    record = path / OWNER_FILE
    if os.path.lexists(record):
        if record.is_symlink() or not record.is_file():
            raise OutputError(f"{record} is not a regular file; move it away")
        try:
            data = read_json_file(record, "", max_bytes=4096)
        except InputReadError as exc:
            raise OutputError(f"{exc}; move it away") from None
        if not (isinstance(data, dict) and data.get("format") == OWNER_FORMAT
                and data.get("command") in COMMANDS):
            raise OutputError(f"{record} is not a halftruck folder record; move it away")
        return data["command"]
    return None


def check_owner(path: Path, command: str, flag: str = "--out") -> None:
    """Refuse ``path`` when another command's results are in it, or files this tool did not
    write: a folder is a new or empty one, or one a halftruck command made (creates nothing).
    """
    path = Path(path)
    name = f"{flag} {path}" if flag else str(path)
    if path.resolve() == Path(path.anchor or "/").resolve():
        raise OutputError(f"{name} is the file system's root; name a folder for the results")
    if not path.is_dir():
        return
    owner = folder_owner(path)
    if owner is not None and owner != command:
        raise OutputError(f"{name} holds the results of `halftruck {owner}`; `halftruck "
                          f"{command}` writes a folder of its own: use another output folder")
    if owner is None:
        try:
            with os.scandir(path) as entries:
                names = sorted(e.name for e in entries)
        except OSError as exc:
            raise OutputError(f"{name}: cannot be listed ({exc.strerror or exc})") from None
        # The lock, in a folder without the owner record, is the trace of a claim that ended
        # before the record was written, and says nothing of the other files.
        foreign = [n for n in names if n != FolderLock.NAME]
        if foreign:
            shown = ", ".join(foreign[:3]) + (f" and {len(foreign) - 3} more"
                                             if len(foreign) > 3 else "")
            raise OutputError(f"{name} holds files halftruck did not write ({shown}); nothing "
                              f"there is replaced: use a new or empty folder")


def check_no_links(root: Path, path: Path) -> None:
    """Refuse ``path`` when it, or a folder between ``root`` and it, is a symbolic link.

    ``root`` itself may be a link (the user chose it); what a run makes inside it may not.
    """
    root, path = Path(root), Path(path)
    rel = path.relative_to(root)
    here = root
    for part in rel.parts:
        here = here / part
        if here.is_symlink():
            raise OutputError(f"{here} is a symbolic link; a run writes only into folders it "
                              f"made itself (remove the link)")


class OutputFolder:
    """The output folder of one command: checked, claimed and locked.

    Use :meth:`check` before any work (it writes nothing), then ``with folder:`` around the
    writing: it creates the folder, takes its lock (another run at work there is refused,
    naming it), checks the owner again under the lock and records the command.

    Parameters
    ----------
    path : Path
    command : str
        One of :data:`COMMANDS`.
    flag : str
        The option that named the folder, for messages.
    root : Path, optional
        The run folder this one was made inside (no link is followed below it).
    """

    def __init__(self, path: Path, command: str, flag: str = "--out", root: Path | None = None):
        if command not in COMMANDS:
            raise ValueError(f"unknown command {command!r}")
        if not str(path):
            raise OutputError(f"{flag}: an empty path; name the output folder")
        self.path = Path(path)
        self.command = command
        self.flag = flag
        self.root = root
        self.lock = FolderLock(self.path)

    def check(self) -> None:
        """Refuse a folder that cannot be written, holds another command's results, is
        reached through a planted link, or is locked by another run."""
        if self.root is not None:
            check_no_links(self.root, self.path)
        check_output_dir(self.path, self.flag)
        check_owner(self.path, self.command, self.flag)
        if not self.lock.held:
            self.lock.check_free()

    def claim(self) -> None:
        """Create the folder, take its lock, check it again and record the command."""
        self.check()
        ensure_output_dir(self.path, self.flag)
        if self.root is not None:
            check_no_links(self.root, self.path)
        self.lock.acquire()
        try:
            check_owner(self.path, self.command, self.flag)
            if not os.path.lexists(self.path / OWNER_FILE):
                atomic_write(self.path / OWNER_FILE, json.dumps(
                    {"format": OWNER_FORMAT, "command": self.command}) + "\n")
        except BaseException:
            self.lock.release()
            raise

    def release(self) -> None:
        self.lock.release()

    def __enter__(self) -> Path:
        self.claim()
        return self.path

    def __exit__(self, *exc) -> None:
        self.release()
