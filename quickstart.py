#!/usr/bin/env python3
"""One-command setup and run, for a fresh clone with only python3 (>= 3.11).

    python3 quickstart.py        # set up .venv, build the FMU, validate and run the study's sweep
    python3 quickstart.py test   # set up .venv (if needed) and run the test suite (2 processes)

The virtual environment is (re)installed whenever pyproject.toml changes.
"""

from __future__ import annotations

import hashlib
import subprocess
import sys
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = ROOT / ".venv"
PY = VENV / ("Scripts/python.exe" if sys.platform == "win32" else "bin/python")
STAMP = VENV / ".halftruck-installed"


def run(*cmd: str) -> None:
    print("+", " ".join(cmd), flush=True)
    subprocess.run(cmd, cwd=ROOT, check=True)


def setup() -> None:
    if sys.version_info < (3, 11):
        raise SystemExit(f"python >= 3.11 is needed, this is {sys.version.split()[0]}")
    want = hashlib.sha256((ROOT / "pyproject.toml").read_bytes()).hexdigest()
    if PY.exists() and STAMP.exists() and STAMP.read_text() == want:
        return
    if not PY.exists():
        print(f"+ creating {VENV}", flush=True)
        venv.EnvBuilder(with_pip=True).create(VENV)
    run(str(PY), "-m", "pip", "install", "--quiet", "--upgrade", "pip")
    run(str(PY), "-m", "pip", "install", "--quiet", "-e", ".[test]")
    STAMP.write_text(want)


def keep_sweep_of_another_fmu(folder: Path, fmu: Path) -> None:
    """A sweep folder made with another FMU build (the sources changed since) cannot be
    resumed: move it aside, never delete it, and start the sweep afresh."""
    import json

    if not folder.is_dir() or not fmu.is_file():
        return
    current = hashlib.sha256(fmu.read_bytes()).hexdigest()
    models = set()
    for path in folder.glob("points/*/result.json"):
        try:
            models.add(json.loads(path.read_text())["model"])
        except (OSError, ValueError, KeyError, TypeError):
            return  # not ours to judge: the sweep's own check will say what is wrong
    for path in folder.glob("points/*/checkpoint.json"):
        try:
            models.add(json.loads(path.read_text().split("\n", 1)[0])["identity"]["model"])
        except (OSError, ValueError, KeyError, TypeError):
            return
    old = sorted(models - {current})
    if not old:
        return
    target = folder.with_name(f"{folder.name}.{old[0][:12]}")
    n = 1
    while target.exists():
        n += 1
        target = folder.with_name(f"{folder.name}.{old[0][:12]}.{n}")
    folder.rename(target)
    print(f"+ {folder.relative_to(ROOT)} holds a sweep of an earlier FMU build: moved to "
          f"{target.relative_to(ROOT)}; the sweep starts afresh", flush=True)


def main(argv: list[str]) -> int:
    setup()
    if argv[:1] == ["test"]:
        extra = argv[1:]
        if not any(a in ("-n", "--numprocesses") or a.startswith(("-n", "--numprocesses="))
                   for a in extra):
            # Two processes, one test file each at a time (pytest-xdist; -n 0: serial).
            extra = ["-n", "2", "--dist", "loadfile", *extra]
        return subprocess.run([str(PY), "-m", "pytest", *extra], cwd=ROOT).returncode
    if argv:
        raise SystemExit(f"unknown command {argv[0]!r}; use no argument or 'test'")
    # Unchanged sources keep the FMU (and its SHA-256): re-running resumes the sweep.
    run(str(PY), "build_fmu.py", "--if-changed", "--component", "all")
    run(str(PY), "-m", "halftruck", "validate", "--out", "results/validation")
    keep_sweep_of_another_fmu(ROOT / "results" / "sweep", ROOT / "models" / "HalfTruck.fmu")
    run(str(PY), "-m", "halftruck", "sweep", "--out", "results/sweep")
    print(f"\ndone: models/HalfTruck.fmu, {ROOT / 'results/validation/report.md'} and "
          f"{ROOT / 'results/sweep/report.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
