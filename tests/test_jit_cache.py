"""numba's on-disk cache saves one entry at a time across processes (halftruck_phys._jit): two
saves of different variants of one function at the same moment each keep their own data."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

numba = pytest.importorskip("numba")

SAVER = textwrap.dedent("""
    import sys, time
    from numba.core import caching
    if sys.argv[4] == "locked":
        sys.path.insert(0, sys.argv[5])
        import halftruck_phys._jit  # noqa: F401  installs the lock around save
    load = caching.IndexDataCacheFile._load_index

    def slow_load(self):  # both savers read the index before either writes it back
        out = load(self)
        time.sleep(0.5)
        return out

    caching.IndexDataCacheFile._load_index = slow_load
    f = caching.IndexDataCacheFile(sys.argv[1], "kernel.f-1.py311", ("stamp", 1))
    f.save(sys.argv[2], sys.argv[3])
""")


def _race(folder, mode):
    import os

    src = os.path.join(os.path.dirname(__file__), "..", "fmu_src")
    procs = [subprocess.Popen([sys.executable, "-c", SAVER, str(folder), key, data, mode, src])
             for key, data in (("float64", "code for float64"), ("int64", "code for int64"))]
    assert [p.wait(timeout=60) for p in procs] == [0, 0]
    from numba.core import caching

    f = caching.IndexDataCacheFile(str(folder), "kernel.f-1.py311", ("stamp", 1))
    return {key: f.load(key) for key in ("float64", "int64")}


def test_two_processes_saving_variants_at_once_each_keep_their_own(tmp_path):
    assert _race(tmp_path, "locked") == {"float64": "code for float64",
                                         "int64": "code for int64"}


def test_without_the_lock_the_same_race_loses_a_variant_or_swaps_its_code(tmp_path):
    """The race the lock removes (numba issue #10128), shown on numba's own cache file: the
    savers both take data file 1, one index entry survives, and the data may be the other's."""
    assert _race(tmp_path, "plain") != {"float64": "code for float64",
                                        "int64": "code for int64"}
