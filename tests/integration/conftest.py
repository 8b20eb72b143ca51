"""Integration tier: build the FMU once per session into a temp dir."""

import pytest

import build_fmu


@pytest.fixture(scope="session")
def cache_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("fmu_cache")


@pytest.fixture(scope="session")
def fmu_path(tmp_path_factory, cache_dir):
    out = tmp_path_factory.mktemp("fmu") / "HalfTruck.fmu"
    return build_fmu.build(out, quiet=True)


@pytest.fixture(scope="session")
def runner(fmu_path, cache_dir):
    from halftruck.fmu_runner import FmuRunner

    r = FmuRunner(fmu_path, cache_dir=cache_dir)
    yield r
    r.close()


def pytest_collection_modifyitems(items):
    for item in items:
        if "integration" in str(item.fspath):
            item.add_marker(pytest.mark.integration)
