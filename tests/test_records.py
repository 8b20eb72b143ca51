"""Records (de)serialise through one rule: every field by its annotation, JSON-safe."""

import json
import math

import numpy as np
import pytest

from halftruck.records.design import Design
from halftruck.records.front import FrontPoint, ParetoResult
from halftruck.records.profile import RoadProfile
from halftruck.records.results import GARun, Refinement
from halftruck.records.serial import jsonable


def _design(**kw):
    base = dict(x=[np.float64(1.5), 2.0], params={"k1": np.float64(2e5)},
                road_damage=math.nan, indices={"ride_rms": np.float32(0.5), "vdv": math.inf},
                static_deflection={"front": 0.1}, constraints={"g": -0.2}, violation=0.0,
                error="")
    return Design(**{**base, **kw})


def test_a_design_round_trips_through_json_with_its_non_finite_values_as_null():
    d = _design()
    data = json.loads(json.dumps(d.to_dict(), allow_nan=False))
    assert data["road_damage"] is None and data["indices"]["vdv"] is None
    assert data["feasible"] is True  # derived values a reader wants beside the fields
    back = Design.from_dict(data)
    assert math.isnan(back.road_damage) and math.isnan(back.indices["vdv"])
    assert back.x == [1.5, 2.0] and back.params == {"k1": 2e5}
    assert type(back.x[0]) is float and back.indices["ride_rms"] == 0.5


def test_nested_records_and_lists_of_them_come_back_as_records():
    ga = GARun(design=_design(road_damage=3.0), generations_run=4, evaluations=80, stalled=True,
               history=[{"generation": 1}])
    back = GARun.from_dict(json.loads(json.dumps(ga.to_dict())))
    assert isinstance(back.design, Design) and back.design.road_damage == 3.0
    assert back.generations_run == 4 and back.stalled is True

    point = FrontPoint(design=_design(road_damage=1.0), objectives={"road_damage": 1.0},
                       road_friendly={"passed": True})
    front = ParetoResult(message="m", front=[point], knee=0, extremes={}, history=[], scale={},
                         generations_run=1, evaluations=2, stalled=False,
                         problem={"mode": "preloaded", "objectives": ["road_damage", "ride"]},
                         settings={}, model="abc")
    data = json.loads(json.dumps(front.to_dict()))
    assert data["mode"] == "preloaded" and data["objectives"] == ["road_damage", "ride"]
    again = ParetoResult.from_dict(data)
    assert isinstance(again.front[0], FrontPoint) and isinstance(again.front[0].design, Design)
    assert again.knee == 0 and again.annex == {} and again.wall_time_s == 0.0


def test_a_missing_field_or_a_wrong_shape_is_refused_and_a_null_can_mean_a_default():
    with pytest.raises(KeyError):
        Refinement.from_dict({"design": _design().to_dict(), "accepted": True})
    with pytest.raises(TypeError):
        GARun.from_dict(["not", "an", "object"])
    with pytest.raises(ValueError):
        GARun.from_dict({"design": _design().to_dict(), "generations_run": 1.5,
                         "evaluations": 3})
    r = Refinement.from_dict({"design": _design().to_dict(), "accepted": False,
                              "method": "cobyla", "evaluations": 0, "improvement_pct": None})
    assert r.improvement_pct == 0.0


def test_a_profile_by_value_is_written_as_the_path_it_came_from(tmp_path):
    path = tmp_path / "road.csv"
    path.write_text("0,0\n1,0.01\n")
    profile = RoadProfile.read(path, 1000)
    assert jsonable({"road_file": profile}) == {"road_file": str(path)}
    assert profile.sha256 == RoadProfile(path.read_text(), "other name").sha256
    with pytest.raises(ValueError, match="at most 5"):
        RoadProfile.read(path, 5)


def test_a_profile_by_value_gets_one_content_addressed_local_copy(tmp_path, monkeypatch):
    import tempfile

    from halftruck.storage.inputs import local_road_file, with_local_files

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    profile = RoadProfile("0,0\n10,0.02\n", "measured.csv")
    path = local_road_file(profile)
    assert path.endswith(f"{profile.sha256}.csv") and open(path).read() == profile.text
    open(path, "w").write("0,0\n10,9\n")  # a tampered copy is written again, never trusted
    assert local_road_file(profile) == path and open(path).read() == profile.text
    assert with_local_files({"road_file": profile, "V": 1.0}) == {"road_file": path, "V": 1.0}
    assert local_road_file("/a/path.csv") == "/a/path.csv"


def test_a_results_top_level_is_its_fresh_figure_and_its_training_figure_is_kept_as_such():
    from halftruck.records.results import OptimizationResult

    design = _design(road_damage=3.68e14, indices={"road_damage": 3.68e14, "dlc_f": 0.05})
    fresh = {"road_damage": {"mean": 4.22e14, "ci95": [4.1e14, 4.3e14], "realizations": 128},
             "dlc_f": {"mean": 0.055, "ci95": [0.054, 0.056], "realizations": 128}}
    result = OptimizationResult(suspension="linear", road="iso:C", s=0.15, message="ok",
                                design=design, problem={"realizations": 8}, settings={},
                                fresh_realizations=fresh)
    data = json.loads(json.dumps(result.to_dict()))
    # A program reading the top level gets the out-of-sample figure, not the selected one.
    assert data["road_damage"] == 4.22e14 and data["road_damage_ci95"] == [4.1e14, 4.3e14]
    assert data["indices"] == {"road_damage": 4.22e14, "dlc_f": 0.055}
    assert data["training"] == {"road_damage": 3.68e14, "realizations": 8,
                                "indices": {"road_damage": 3.68e14, "dlc_f": 0.05}}
    back = OptimizationResult.from_dict(data)
    assert back.design.road_damage == 3.68e14  # the record is the optimiser's own
    assert back.to_dict() == result.to_dict()
    # Without fresh figures (a deterministic road) the top level is the design's.
    plain = OptimizationResult(suspension="linear", road="sine", s=0.15, message="ok",
                               design=design, problem={}, settings={})
    assert plain.to_dict()["road_damage"] == 3.68e14 and "training" not in plain.to_dict()
