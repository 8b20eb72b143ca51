"""quickstart.py keeps a sweep of another FMU build aside instead of failing on it."""

import hashlib
import json

import quickstart


def _point(folder, name, model):
    point = folder / "points" / name
    point.mkdir(parents=True)
    (point / "result.json").write_text(json.dumps({"model": model}))


def test_a_sweep_of_another_fmu_is_moved_aside_and_nothing_is_lost(tmp_path, monkeypatch):
    monkeypatch.setattr(quickstart, "ROOT", tmp_path)
    fmu = tmp_path / "HalfTruck.fmu"
    fmu.write_bytes(b"the current build")
    current = hashlib.sha256(fmu.read_bytes()).hexdigest()
    sweep = tmp_path / "results" / "sweep"
    _point(sweep, "linear_sine_s0.0500", "0123456789ab" + "0" * 52)
    quickstart.keep_sweep_of_another_fmu(sweep, fmu)
    moved = tmp_path / "results" / "sweep.0123456789ab"
    assert not sweep.exists()
    assert json.loads((moved / "points" / "linear_sine_s0.0500" / "result.json").read_text())
    # A sweep of the current build (finished or checkpointed) is left to resume.
    _point(sweep, "linear_sine_s0.0500", current)
    ckpt = sweep / "points" / "linear_sine_s0.0700"
    ckpt.mkdir(parents=True)
    (ckpt / "checkpoint.json").write_text(json.dumps({"identity": {"model": current}}) + "\n")
    quickstart.keep_sweep_of_another_fmu(sweep, fmu)
    assert sweep.is_dir()
