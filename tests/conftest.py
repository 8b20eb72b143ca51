import os
import sys
from pathlib import Path

# Before any test module imports numpy: one BLAS thread per process, as the package sets for
# its own entry points (halftruck/__init__.py says why).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))  # for build_fmu.py
