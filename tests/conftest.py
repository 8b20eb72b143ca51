import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import halftruck  # noqa: E402,F401  before any test module imports numpy: one numeric thread
#                  per process (halftruck.NUMERIC_THREAD_VARIABLES says why)

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))  # for build_fmu.py

#: The folder the controller's background build writes the session's FMUs into; its xdist
#: workers inherit the variable and read the FMUs there (tests/integration/shared_build.py).
FMU_DIR_ENV = "HALFTRUCK_TEST_FMU_DIR"
INTEGRATION = ROOT / "tests" / "integration"


def _runs_integration(config) -> bool:
    """Whether the session's paths include the integration tier (the default ones do)."""
    for arg in config.args or [str(ROOT / "tests")]:
        path = Path(arg.split("::")[0]).resolve()
        if path == INTEGRATION or INTEGRATION in path.parents or path in INTEGRATION.parents:
            return True
    return False


def _one_compile_per_kernel_across_processes() -> None:
    """Let one process at a time compile (or load) each numba kernel of the physics: the two
    xdist workers otherwise compile the same kernels of ``fmu_src`` at the same moment (about
    20 s of a core each), and numba's on-disk cache (``cache=True``) only serves the one that
    comes second. With a file lock per kernel around numba's compile entry, the second worker
    waits and then loads what the first saved. Compiling an outer kernel compiles its callees
    through another path, so a process holds one of these locks at a time: no deadlock."""
    try:
        import fcntl
        from numba.core import dispatcher
    except ImportError:  # no numba (the plain-Python backend) or no fcntl: nothing to share
        return
    folder = Path(tempfile.gettempdir()) / f"halftruck-numba-locks-{os.getuid()}"
    folder.mkdir(exist_ok=True)
    compile_for_args = dispatcher.Dispatcher._compile_for_args
    if getattr(compile_for_args, "_halftruck_locked", False):
        return

    def locked(self, *args, **kws):
        func = self.py_func
        name = hashlib.sha256(f"{func.__module__}.{func.__qualname__}".encode()).hexdigest()
        with open(folder / name[:24], "a") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            try:
                return compile_for_args(self, *args, **kws)
            finally:
                fcntl.flock(lock, fcntl.LOCK_UN)

    locked._halftruck_locked = True
    dispatcher.Dispatcher._compile_for_args = locked


def pytest_configure(config):
    """On an xdist controller whose session runs integration tests: start the FMU build in a
    process of its own, so it runs beside the unit tests instead of holding up the first worker
    that needs an FMU (the other one then waited on its lock)."""
    if hasattr(config, "workerinput"):
        _one_compile_per_kernel_across_processes()
        if os.environ.get(FMU_DIR_ENV):
            # A worker yields to the build while both want a core (CFS weights 335 against
            # 1024): the build then has a core to itself and is done when the unit tier is,
            # instead of the first FMU test waiting about two minutes for it.
            os.nice(5)
        return
    if (not config.getoption("numprocesses", None) or os.environ.get(FMU_DIR_ENV)
            or not _runs_integration(config)):
        return
    folder = Path(tempfile.mkdtemp(prefix="halftruck-test-fmus-"))
    os.environ[FMU_DIR_ENV] = str(folder)
    config._halftruck_build = (folder, subprocess.Popen(
        [sys.executable, str(INTEGRATION / "shared_build.py"), str(folder)], cwd=ROOT))


def pytest_unconfigure(config):
    started = getattr(config, "_halftruck_build", None)
    if started is not None:
        folder, proc = started
        if proc.poll() is None:  # the session ended before the build did (-x, Ctrl-C)
            proc.kill()
        proc.wait()
        os.environ.pop(FMU_DIR_ENV, None)
        shutil.rmtree(folder, ignore_errors=True)


def pytest_collection_modifyitems(config, items):
    """The unit tier first, the integration tier last (a stable sort: each file's order kept).

    A serial run (``-n 0``) runs them in this order. Under xdist's ``--dist loadfile`` the
    scheduler hands out the files with the most tests first and keeps this order only among
    files of equal count, so unit and integration files mix. On 2 cores that mix ran faster
    (9 min 41 s) than this order kept with ``--no-loadscope-reorder`` (10 min 56 s and, a few
    tests more, 10 min 39 s): one run each, and runs here vary by about a minute. The
    integration tests' waits on subprocesses, signals and clusters then overlap the unit
    tier's compilation."""
    items.sort(key=lambda item: INTEGRATION in Path(str(item.fspath)).resolve().parents)
