"""FmuRunner.close from another thread while a run is under way (a Dask worker's plugin tears
down on the worker's event loop while its task thread simulates): the run is not cut short, no
FMI call reaches the freed instance, and a closed runner refuses new runs."""

import threading
import time

import numpy as np
import pytest

from halftruck.fmu.runner import FmuRunError, FmuRunner

#: A traced run of about 0.5 s here (20,000 doStep/getReal pairs): long enough to close under.
LONG = dict(params={"road": 2}, stop_time=20.0, output_interval=1e-3, outputs=("y_s", "theta"))


def _in_thread(runner):
    out = {}

    def target():
        try:
            out["run"] = runner.run(**LONG)
        except Exception as exc:  # noqa: BLE001 - the test asserts there is none
            out["error"] = exc

    thread = threading.Thread(target=target)
    thread.start()
    return thread, out


def _wait_until_running(runner, thread):
    # The run holds the runner's lock from its first FMI call to its last; on the original
    # code (no lock) this is only a short sleep into the run.
    deadline = time.monotonic() + 5.0
    while getattr(runner, "_busy", None) is not None and not runner._busy.locked():
        assert time.monotonic() < deadline and thread.is_alive()
        time.sleep(0.001)
    time.sleep(0.05)  # well inside the run's 20,000 steps
    assert thread.is_alive()


def test_close_waits_for_the_run_under_way_and_frees_after_its_last_call(fmu_path, cache_dir,
                                                                         capfd):
    with FmuRunner(fmu_path, instance_name="undisturbed", cache_dir=cache_dir) as alone:
        expected = alone.run(**LONG)
    runner = FmuRunner(fmu_path, instance_name="closed-under-a-run", cache_dir=cache_dir)
    thread, out = _in_thread(runner)
    _wait_until_running(runner, thread)
    freed = runner.close()
    assert not thread.is_alive()  # close returned after the run's last call, not during it
    thread.join()
    assert "error" not in out, out.get("error")
    assert freed is True
    run = out["run"]
    assert len(run.time) == 20001 and run.time[-1] == pytest.approx(20.0)
    for name in LONG["outputs"]:
        np.testing.assert_array_equal(run.series[name], expected.series[name])
    assert run.indices == expected.indices
    with pytest.raises(FmuRunError, match="runner is closed"):
        runner.run({"road": 2}, 1.0)
    assert runner.close() is True  # twice: nothing is freed again
    assert "no live instance" not in capfd.readouterr().err


def test_close_with_a_timeout_leaves_the_free_to_the_run_under_way(fmu_path, cache_dir,
                                                                   capfd):
    runner = FmuRunner(fmu_path, instance_name="closed-with-timeout", cache_dir=cache_dir)
    thread, out = _in_thread(runner)
    _wait_until_running(runner, thread)
    t0 = time.monotonic()
    assert runner.close(timeout=0.01) is False  # the run goes on and frees the instance itself
    assert time.monotonic() - t0 < 0.3
    thread.join(timeout=30)
    assert not thread.is_alive()
    assert "error" not in out, out.get("error")
    assert len(out["run"].time) == 20001 and np.isfinite(out["run"].series["y_s"]).all()
    with pytest.raises(FmuRunError, match="runner is closed"):
        runner.run({"road": 2}, 1.0)
    assert "no live instance" not in capfd.readouterr().err
