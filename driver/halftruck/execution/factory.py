"""The executor of a command's flags: local (serial or a process pool) or Dask.

Apart from :mod:`~halftruck.execution.executors` so that the Dask executor, which builds on the
local one's jobs, and the choice between them form no import circle; dask.distributed is
imported only when ``--executor dask`` asks for it (it is optional and slow to import).
"""

from __future__ import annotations

from pathlib import Path

from halftruck.execution.executors import Executor, ProcessExecutor, SerialExecutor

#: Executors ``--executor`` offers.
EXECUTORS = ("local", "dask")


def make_executor(fmu_path: Path, workers: int, cache_dir=None, *, kind: str = "local",
                  scheduler: str | None = None) -> Executor:
    """``kind="local"``: serial for ``workers <= 1``, else a process pool of that size;
    ``kind="dask"``: a :class:`~halftruck.execution.dask_executor.DaskExecutor` on an embedded
    ``LocalCluster`` of ``workers`` processes, or on the cluster at ``scheduler``."""
    if kind == "dask":
        from halftruck.execution.dask_executor import (DaskExecutor)

        return DaskExecutor(fmu_path, workers=workers, scheduler=scheduler)
    if kind != "local":
        raise ValueError(f"executor {kind!r}: one of {', '.join(EXECUTORS)}")
    if workers <= 1:
        return SerialExecutor(fmu_path, cache_dir)
    return ProcessExecutor(fmu_path, workers, cache_dir)
