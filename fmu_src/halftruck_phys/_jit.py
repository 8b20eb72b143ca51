"""The array backend the kernels run on: numba + numpy when present, plain Python otherwise.

The kernels of this package are written once, in the subset of Python that numba compiles and
that plain CPython runs unchanged: flat 1-D arrays indexed by integers, scalar float arithmetic
and ``math`` functions, no numpy calls. Two backends execute that one source:

* **numba** (numba importable and not disabled): kernels are compiled with ``numba.njit`` and
  arrays are numpy ``float64`` arrays.
* **python** (no numba, or ``HALFTRUCK_DISABLE_JIT=1``): kernels run as plain Python on
  ``list`` objects. This path imports neither numpy nor numba, so the FMU runs in a host whose
  Python has no packages at all. Every operation is the same IEEE double operation in the same
  order (fastmath off), so both backends give bit-identical numbers (tested), only slower.

Callers allocate through :func:`zeros` and :func:`array` and read back through :func:`tolist`,
so no module outside this one needs to know which backend is active.
"""

from __future__ import annotations

import os

BACKEND = "python"
_numba_njit = None
_np = None

if os.environ.get("HALFTRUCK_DISABLE_JIT", "0") not in ("1", "true", "yes"):
    try:
        import numba as _numba
        import numpy as _np

        _numba_njit = _numba.njit
        BACKEND = "numba"
    except ImportError:  # the plain-Python path: a host Python without numba (or numpy)
        _numba_njit = None
        _np = None


def _lock_cache_saves() -> None:
    """Make numba's on-disk cache save one entry at a time across processes.

    numba saves a compiled variant by reading the function's index, adding the variant under
    the first free data-file number and writing both back. Two processes that save variants
    of one function at once (a pool's workers compiling on a CPU the shipped cache was not
    built for, the FMU build's two warm-up processes) can both take number 1: the index then
    names one variant and the data file holds the other's machine code, which the next
    process loads for the wrong signature (numba issue #10128). An exclusive ``flock`` on a
    lock file beside the index around the whole save makes it atomic. Where ``fcntl`` is
    missing (Windows) numba's own behaviour stays.
    """
    try:
        import fcntl
        from numba.core import caching
    except ImportError:
        return
    save = caching.IndexDataCacheFile.save
    if getattr(save, "_halftruck_locked", False):
        return

    def locked_save(self, key, data):
        try:
            lock = open(f"{self._index_path}.lock", "a")
        except OSError:  # numba chose a writable folder; if not, save as numba would
            return save(self, key, data)
        with lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            try:
                return save(self, key, data)
            finally:
                fcntl.flock(lock, fcntl.LOCK_UN)

    locked_save._halftruck_locked = True
    caching.IndexDataCacheFile.save = locked_save


if _numba_njit is not None:
    _lock_cache_saves()

#: Whether the kernels are compiled (the numba backend).
JIT_ENABLED = BACKEND == "numba"


def kernel(func=None, *, inline: bool = False):
    """Compile ``func`` with numba when available; return it unchanged otherwise.

    ``inline=True`` asks numba to inline the function into its callers at the IR level: the
    small per-stage helpers otherwise cost a call with every array argument unpacked.
    """
    def wrap(f):
        if _numba_njit is None:
            return f
        # fastmath stays off: it would let LLVM reorder sums and contract multiply-adds, and
        # break equality with the plain-Python path. cache=True keys numba's on-disk cache by
        # this source's content, the numba version and the CPU.
        return _numba_njit(cache=True, nogil=True, fastmath=False, error_model="numpy",
                           inline="always" if inline else "never")(f)
    return wrap if func is None else wrap(func)


def zeros(n: int):
    """A new float array of ``n`` zeros in the active backend's type."""
    if _np is not None:
        return _np.zeros(int(n))
    return [0.0] * int(n)


def empty(n: int):
    """A new float array of ``n`` entries for a caller that writes every one of them before
    reading it (no zero fill of many megabytes on numpy; zeros on plain Python)."""
    if _np is not None:
        return _np.empty(int(n))
    return [0.0] * int(n)


def array(values):
    """A float array of the backend's type holding ``values`` (an iterable or a scalar)."""
    if _np is not None:
        return _np.array(values, dtype=float, ndmin=1).ravel()
    if isinstance(values, (int, float)):
        return [float(values)]
    return [float(v) for v in values]


def as_array(values):
    """``values`` itself when it already is a backend array, else :func:`array` of it."""
    if _np is not None:
        if isinstance(values, _np.ndarray) and values.dtype == _np.float64 and values.ndim == 1:
            return values
    elif type(values) is list:
        return values
    return array(values)


def largest(values) -> float:
    """The largest entry of a non-empty backend array."""
    if _np is not None:
        return float(values.max())
    return max(values)


def tolist(values) -> list:
    """Plain Python floats of a backend array (for snapshots and JSON)."""
    return [float(v) for v in values]
