"""Driver of the half-truck suspension FMU: runner, independent reference, validation, CLI."""

import os as _os

__version__ = "0.1.0"

# One BLAS thread per process, unless the user chose otherwise. The tool's linear algebra is on
# matrices of at most a few dozen rows (Riccati solves, spectral and twin systems), which gain
# nothing from threads, and its parallelism is its worker processes: on these 2-core machines,
# with the cores busy, OpenBLAS's threads made an 8 x 8 triangular solve 85 x slower (3.2 ms
# against 0.038 ms) and the semi-active study's active limit wait most of its wall time.
# OpenBLAS reads this when numpy is first imported, which the package's entry points precede.
_os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
