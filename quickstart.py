#!/usr/bin/env python3
"""One-command setup and run, for a fresh clone with only python3 (>= 3.11).

    python3 quickstart.py        # set up .venv, build the FMU, validate and run the study's sweep
    python3 quickstart.py test   # set up .venv (if needed) and run the test suite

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


def main(argv: list[str]) -> int:
    setup()
    if argv[:1] == ["test"]:
        return subprocess.run([str(PY), "-m", "pytest", *argv[1:]], cwd=ROOT).returncode
    if argv:
        raise SystemExit(f"unknown command {argv[0]!r}; use no argument or 'test'")
    # Unchanged sources keep the FMU (and its SHA-256): re-running resumes the sweep.
    run(str(PY), "build_fmu.py", "--if-changed")
    run(str(PY), "-m", "halftruck", "validate", "--out", "results/validation")
    run(str(PY), "-m", "halftruck", "sweep", "--out", "results/sweep")
    print(f"\ndone: models/HalfTruck.fmu, {ROOT / 'results/validation/report.md'} and "
          f"{ROOT / 'results/sweep/report.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
