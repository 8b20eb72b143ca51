"""Driver of the half-truck suspension FMU: runner, independent reference, validation, CLI."""

import os as _os

__version__ = "0.1.0"

#: The numerical libraries' thread counts (OpenBLAS, OpenMP, MKL): one per process unless the
#: user set them. The tool's linear algebra is on matrices of at most a few dozen rows (Riccati
#: solves, spectral and twin systems), which gain nothing from threads, and its parallelism is
#: its worker processes, one per core: on these 2-core machines, with the cores busy,
#: OpenBLAS's threads made an 8 x 8 triangular solve 85 x slower (3.2 against 0.038 ms), a
#: twin's spectral expectation 16 x, and the semi-active test's study wait most of its wall
#: time. The libraries read these when numpy is first imported, which the package's entry
#: points precede; spawned workers inherit them.
NUMERIC_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
for _name in NUMERIC_THREAD_VARIABLES:
    _os.environ.setdefault(_name, "1")
