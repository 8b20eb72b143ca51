"""Build ``models/HalfTruck.fmu``, ``models/Road.fmu`` and ``models/Controller.fmu``: a thin
entry point to :mod:`halftruck.fmu.build` (the same as ``halftruck build-fmu``), kept for a
clone's habits and scripts.

Usage: ``python build_fmu.py [--out models/HalfTruck.fmu] [--component NAME|all] [--no-shim]
[--if-changed]`` (``--component`` defaults to ``all``).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from halftruck.fmu.build import main

if __name__ == "__main__":
    os.chdir(Path(__file__).resolve().parent)  # models/ of this clone, wherever it is run from
    raise SystemExit(main(sys.argv[1:]))
