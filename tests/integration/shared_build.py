"""One build of the three FMUs per test session, shared by every xdist worker.

The first process to take the folder's lock builds into it and writes ``built.json``; the
others wait on the lock and take its files. The controller of an xdist run starts this file as
a process of its own at the session's start (``tests/conftest.py``), so the build (about two
minutes of one core on a fresh machine: the JIT warm-up of every kernel variant) runs beside
the unit tests instead of holding up the first worker that needs an FMU.

Run as ``python tests/integration/shared_build.py FOLDER``.
"""

from __future__ import annotations

import fcntl
import json
import os
import sys
from pathlib import Path

NO_SHIM = os.environ.get("HALFTRUCK_TEST_NO_SHIM") == "1"


def build_all(folder: Path) -> dict:
    """Build HalfTruck.fmu, Road.fmu and Controller.fmu into ``folder``: name -> path."""
    from halftruck.fmu import build as build_fmu

    return build_fmu.build_components({c: folder / f"{c}.fmu" for c in build_fmu.COMPONENTS},
                                      quiet=True, shim=not NO_SHIM)


def shared_fmus(folder: Path) -> dict:
    """The session's FMUs in ``folder``, built by whichever process gets there first."""
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / "build.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
        built = folder / "built.json"
        if built.is_file():
            return {c: Path(p) for c, p in json.loads(built.read_text()).items()}
        fmus = build_all(folder)
        built.write_text(json.dumps({c: str(p) for c, p in fmus.items()}))
        return fmus


if __name__ == "__main__":
    shared_fmus(Path(sys.argv[1]))
