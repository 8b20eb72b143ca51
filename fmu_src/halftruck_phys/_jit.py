"""Optional numba compilation from one kernel source.

The kernels in this package are written in the subset of Python that numba compiles. When numba
is importable (and not disabled), they are compiled with ``numba.njit``; otherwise they run as
plain Python on numpy arrays and give the same numbers, only slower.

Set ``HALFTRUCK_DISABLE_JIT=1`` to force the plain-Python path.
"""

from __future__ import annotations

import os

JIT_ENABLED = False
_numba_njit = None

if os.environ.get("HALFTRUCK_DISABLE_JIT", "0") not in ("1", "true", "yes"):
    try:
        import numba as _numba

        # fastmath stays off: it would let LLVM reorder sums and break equality with the
        # plain-Python path. cache=True keys the on-disk cache by this file's path.
        _numba_njit = _numba.njit
        JIT_ENABLED = True
    except ImportError:  # pragma: no cover - exercised on hosts without numba
        _numba_njit = None


def kernel(func=None, *, inline: bool = False):
    """Compile ``func`` with numba when available; return it unchanged otherwise.

    ``inline=True`` asks numba to inline the function into its callers at the IR level: the
    small per-stage helpers otherwise cost a call with every array argument unpacked.
    """
    def wrap(f):
        if _numba_njit is None:
            return f
        # fastmath stays off: it would let LLVM reorder sums and break equality with the
        # plain-Python path. cache=True keys the on-disk cache by this file's path.
        return _numba_njit(cache=True, nogil=True, fastmath=False, error_model="numpy",
                           inline="always" if inline else "never")(f)
    return wrap if func is None else wrap(func)
