"""Integration tier: build the FMU once per session into a temp dir.

``HALFTRUCK_TEST_NO_SHIM=1`` builds it without the C status shim, as on a machine without a C
compiler (the README's optional part): tests that need the shim then skip, saying why.
"""

import os
import shutil
import zipfile
from pathlib import Path

import pytest

from halftruck.fmu import host_check

from tests.conftest import FMU_DIR_ENV
from tests.integration import shared_build

NO_SHIM = shared_build.NO_SHIM


@pytest.fixture(scope="session")
def cache_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("fmu_cache")


@pytest.fixture(scope="session")
def component_fmus(tmp_path_factory, worker_id):
    """The three FMUs of one build (one staging, one JIT warm-up): name -> path.

    One build per test session, shared by the xdist workers (:mod:`shared_build`): started by
    the controller at the session's start into ``$HALFTRUCK_TEST_FMU_DIR``, or else built by
    the first worker to get here into the session's common temp folder."""
    if worker_id == "master":  # not under xdist
        return shared_build.build_all(tmp_path_factory.mktemp("fmu"))
    folder = os.environ.get(FMU_DIR_ENV)
    return shared_build.shared_fmus(Path(folder) if folder else
                                    tmp_path_factory.getbasetemp().parent / "shared_fmu")


@pytest.fixture(scope="session")
def fmu_path(component_fmus):
    return component_fmus["HalfTruck"]


@pytest.fixture(scope="session")
def has_shim(fmu_path):
    with zipfile.ZipFile(fmu_path) as z:
        return any(n.startswith("binaries/linux64/") and n.endswith("pythonfmu-export.so")
                   for n in z.namelist())


@pytest.fixture
def shim(has_shim):
    """Skip a test that needs the status shim when the FMU was built without it."""
    if not has_shim:
        pytest.skip("FMU built without the status shim (no C compiler): it then runs only in "
                    "Python hosts, reports failures as fmi2Discard, decodes only %20 in its "
                    "resource URI, and a process that loaded it can abort at exit "
                    "(pythonfmu's use-after-free, docs/fmu.md)")


@pytest.fixture(scope="session")
def runner(fmu_path, cache_dir):
    from halftruck.fmu.runner import FmuRunner

    r = FmuRunner(fmu_path, cache_dir=cache_dir)
    yield r
    r.close()


class _RunnerExecutor:
    """The session's runner as an executor (runs and traces in this process)."""

    runs_traces = True

    def __init__(self, runner):
        self.runner = runner
        self.model_id = runner.sha256

    def map_runs(self, runs, stop_time):
        return [(self.runner.run(p, stop_time, outputs=()).indices, "") for p in runs]

    def map_traces(self, jobs, interval, outputs):
        out = []
        for params, stop in jobs:
            run = self.runner.run(params, stop, output_interval=interval, outputs=outputs)
            out.append(({"time": run.time, "series": run.series, "indices": run.indices}, ""))
        return out


@pytest.fixture(scope="session")
def runner_executor(runner):
    """:func:`runner` behind the executor interface (``map_runs``, ``map_traces``)."""
    return _RunnerExecutor(runner)


def _clean_python_available() -> bool:
    return shutil.which("python3", path=host_check.CLEAN_PATH) is not None


@pytest.fixture(scope="session")
def master(tmp_path_factory, has_shim):
    if not has_shim:
        pytest.skip("FMU built without the status shim (no C compiler): only Python hosts "
                    "can run it")
    exe, reason = host_check.compile_master(tmp_path_factory.mktemp("master"))
    if exe is None:
        pytest.skip(f"C master not built: {reason}")
    if not _clean_python_available():
        pytest.skip(f"no python3 on {host_check.CLEAN_PATH}: nothing for the FMU to host "
                    f"itself in")
    return exe


@pytest.fixture(scope="session")
def unzip(fmu_path, tmp_path_factory):
    return host_check.extract(fmu_path, tmp_path_factory.mktemp("plain") / "fmu")


@pytest.fixture(scope="session")
def md(unzip):
    return host_check.read_description(unzip)


def pytest_collection_modifyitems(items):
    for item in items:
        if "integration" in str(item.fspath):
            item.add_marker(pytest.mark.integration)
