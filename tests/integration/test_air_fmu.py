"""Air springs and load cases through the built FMU and the command line."""

import json

import pytest

from halftruck.cli import main
from halftruck.fmu.runner import FmuRunner
from halftruck_phys.parameters import G, defaults

from tests.cli_checks import one_line

AIR = ["--set", "spring_f=air", "--set", "spring_r=air"]
TINY = ["--population", "4", "--generations", "1", "--no-refine"]


@pytest.fixture
def in_cache(monkeypatch, cache_dir):
    monkeypatch.setenv("HALFTRUCK_CACHE_DIR", str(cache_dir))


def test_the_air_validation_cases_pass(fmu_path, tmp_path, in_cache):
    out = tmp_path / "val"
    rc = main(["validate", "--fmu", str(fmu_path), "--out", str(out), "--workers", "1",
               "--case", "air_stiffness_closed_forms", "--case", "air_reservoir_bump",
               "--case", "steel_unladen_bump"])
    metrics = json.loads((out / "metrics.json").read_text())
    assert rc == 0 and metrics["passed"], metrics
    report = (out / "report.md").read_text()
    assert "## Air-spring stiffness against its closed forms" in report
    stiffness = next(c for c in metrics["cases"] if c["name"] == "air_stiffness_closed_forms")
    assert len(stiffness["index_rel_diff"]) == 8  # 2 loads x 2 axles x 2 limits
    assert max(abs(v) for v in stiffness["index_rel_diff"].values()) < 1e-6


def test_the_fmu_levels_each_bellows_for_its_load_case(fmu_path):
    runner = FmuRunner(fmu_path)
    try:
        for load in (1.0, 0.0):
            p = {"gravity": True, "spring_f": 1, "spring_r": 1, "load": load, "road": 1,
                 "y_r": 0.0}
            run = runner.run(p, 0.01, output_interval=0.01,
                             outputs=("p_air_f", "p_air_r", "m_s_loaded"))
            d = defaults()
            # The body's weight by the lever rule, tare plus the carried payload: the unladen
            # CG lies m_p x_p / m_e ahead of the laden one.
            m = d["m_s"] - (1 - load) * d["payload"]
            shift = -(1 - load) * d["payload"] * d["payload_x"] / m
            a1, a2 = d["a1"] + shift, d["a2"] - shift
            w_f = m * G * a2 / (a1 + a2)
            w_r = m * G * a1 / (a1 + a2)
            assert run.series["m_s_loaded"][0] == pytest.approx(m, rel=1e-12)
            assert run.series["p_air_f"][0] * d["air_area_f"] == pytest.approx(w_f, rel=1e-12)
            assert run.series["p_air_r"][0] * d["air_area_r"] == pytest.approx(w_r, rel=1e-12)
    finally:
        runner.close()


def test_simulate_takes_a_load_case(fmu_path, tmp_path, in_cache):
    for load in ("laden", "unladen"):
        out = tmp_path / load
        rc = main(["simulate", "--fmu", str(fmu_path), "--road", "bump", *AIR, "--load", load,
                   "--out", str(out)])
        assert rc == 0
    laden = json.loads((tmp_path / "laden" / "indices.json").read_text())
    unladen = json.loads((tmp_path / "unladen" / "indices.json").read_text())
    # The lighter body on re-levelled bellows: a bigger share of its wheel loads is dynamic.
    assert unladen["indices"]["dlc_r"] > laden["indices"]["dlc_r"]


@pytest.mark.parametrize("argv, needle", [
    (["simulate", "--load", "half"], "--load must be laden, unladen or a payload fraction"),
    (["simulate", "--load", "1.5"], "--load must be laden, unladen or a payload fraction"),
    (["simulate", "--load", "unladen", "--set", "load=0.5"], "--load 0 contradicts load = 0.5"),
    (["simulate", "--road", "bump", "--mode", "paper", *AIR],
     "spring_f = 1 (air) needs gravity = true"),
    (["optimize", "--suspension", "linear", "--road", "bump"], "--s is required for the linear"),
    # The probe: a levelled bellows with -359 kN/m and a 97-bar one ran (fail on dc44070).
    (["simulate", "--road", "bump", *AIR, "--set", "air_area_slope_f=-1"],
     "no stable static equilibrium; need air_area_slope_f > -0.3366"),
    (["simulate", "--road", "bump", *AIR, "--set", "air_area_f=0.005"],
     "levelled gauge pressure of 97.47 bar, above the 12.5 bar"),
    (["compare-suspensions", "--load", "unladen"], "--load: the comparison runs both loads"),
    (["compare-suspensions", "--design", "steel=x.json"], "must be KIND=RESULT"),
])
def test_bad_load_and_air_input_is_one_line(capsys, tmp_path, argv, needle, fmu_path,
                                            in_cache):
    one_line(capsys, [*argv, "--fmu", str(fmu_path), "--out", str(tmp_path / "o")], needle)


#: This session's air optimum on ISO C at 80 km/h (docs/optimization.md), the areas a little
#: above the pressure limit: bounds that pin a tiny GA to a design known to be feasible.
AIR_OPTIMUM = {"air_area_f": 0.062, "air_volume_f": 0.12, "air_reservoir_f": 0.092,
               "air_pipe_diameter_f": 0.006, "air_area_r": 0.051, "air_volume_r": 0.12,
               "air_reservoir_r": 0.058, "air_pipe_diameter_r": 0.006, "c_sf": 5000.0,
               "c_sr": 5000.0}


def pinned_bounds(folder):
    """A --bounds file whose [air] box is the single design :data:`AIR_OPTIMUM`."""
    path = folder / "air_bounds.toml"
    path.write_text("[air]\n" + "".join(f"{k} = [{v!r}, {v!r}]\n"
                                        for k, v in AIR_OPTIMUM.items()))
    return path


def test_optimize_air_then_compare_with_the_given_designs(fmu_path, tmp_path, in_cache):
    bounds = pinned_bounds(tmp_path)
    results = {}
    for kind in ("linear", "nonlinear", "air"):
        out = tmp_path / kind
        s = ["--bounds", str(bounds)] if kind == "air" else ["--s", "0.15"]
        rc = main(["optimize", "--fmu", str(fmu_path), "--suspension", kind, "--road", "bump",
                   *s, *TINY, "--out", str(out)])
        assert rc == 0
        results[kind] = json.loads((out / "result.json").read_text())
    air = results["air"]
    assert air["feasible"] and air["road_friendly"]["passed"], air["message"]
    assert set(air["constraints"]) >= {"pressure_front", "travel_front", "rf_frequency"}
    assert air["problem"]["s"] is None  # levelled: no static deflection to limit
    out = tmp_path / "cmp"
    rc = main(["compare-suspensions", "--fmu", str(fmu_path), "--road", "iso:C", "--speed",
               "80", "--realizations", "2", "--workers", "2", "--out", str(out),
               *[f for kind in results for f in ("--design",
                                                  f"{kind}={tmp_path / kind / 'result.json'}")]])
    assert rc == 0
    cmp = json.loads((out / "comparison.json").read_text())
    assert set(cmp["studies"]) == {"linear", "nonlinear", "air"}
    for kind in cmp["studies"]:
        assert set(cmp["studies"][kind]) == {"laden", "unladen"}
        assert set(cmp["annex"][kind]) == {"laden", "unladen"}
    report = (out / "report.md").read_text()
    assert "Unladen, over every road and speed" in report
    assert "about half" in report and "This model agrees" in report
    # The judging runs are fresh: none of the seeds an optimiser trained on.
    point = cmp["studies"]["air"]["laden"]["points"][0]
    assert point["dlc_r"]["realizations"] == 2
    assert cmp["studies"]["air"]["laden"]["params"]["road_seed"] >= 10_000


def test_pareto_and_the_annex_test_take_an_air_design(fmu_path, tmp_path, in_cache):
    bounds = pinned_bounds(tmp_path)
    out = tmp_path / "front"
    rc = main(["pareto", "--fmu", str(fmu_path), "--suspension", "air", "--road", "bump",
               "--bounds", str(bounds), "--population", "4", "--generations", "1",
               "--out", str(out)])
    assert rc == 0
    front = json.loads((out / "front.json").read_text())
    assert front["problem"]["suspension"] == "air" and front["problem"]["s"] is None
    assert "levelled air springs (no static deflection" in (out / "report.md").read_text()
    rf = tmp_path / "rf"
    rc = main(["road-friendly", "--fmu", str(fmu_path), *AIR,
               *[f for k, v in AIR_OPTIMUM.items() for f in ("--set", f"{k}={v}")],
               "--out", str(rf)])
    verdict = json.loads((rf / "road_friendly.json").read_text())
    # The design the optimiser found passes, as its result said (docs/optimization.md).
    assert rc == 0 and verdict["passed"], verdict["checks"]


def test_the_fmu_refuses_an_unstable_bellows_and_stops_at_the_end_of_travel(fmu_path,
                                                                           cache_dir):
    """fmi2Error with the logged reason (each failed silently or wrongly on dc44070)."""
    from halftruck.fmu.runner import FmuRunError

    runner = FmuRunner(fmu_path, cache_dir=cache_dir)
    air = {"gravity": True, "spring_f": 1, "spring_r": 1, "road": 2}
    with pytest.raises(FmuRunError, match="air_area_slope_f = -1 .* no stable static"):
        runner.run({**air, "air_area_slope_f": -1.0}, 0.1)
    with pytest.raises(FmuRunError, match="air_pipe_diameter_f = 1e-300 is outside"):
        runner.run({**air, "air_reservoir_f": 0.02, "air_pipe_diameter_f": 1e-300}, 0.1)
    # The front bellows held 0.5 m down: beyond its 0.04 / 0.09 = 0.444-m stroke.
    with pytest.raises(FmuRunError, match="front air spring reached the end of its travel "
                                          "at t = 0 s: compression 0.5 m against its stroke "
                                          "of 0.4444 m") as err:
        runner.run({**air, "y_s0": -0.5 * 2.885 / 5.225, "theta0": -0.5 / 5.225}, 0.1)
    assert err.value.diverged and "solver_step" not in str(err.value)
    with pytest.raises(FmuRunError, match="lead_in = 1000 m .* at or after the stop time 2 s"):
        runner.run({"road": 2, "lead_in": 1000.0}, 2.0)
