"""Hardening, second round (issue 28), the fast tier: flags that contradict parameters, the
undamped spectral design, build destinations, folder ownership, bounded TOML, and the
smaller messages. Each case failed on the main before it (silently wrong, a traceback, a
replaced user file or an unbounded wait)."""

from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path

import pytest

from cli_checks import one_line as _one_line

from halftruck.cli import main

EXAMPLE = Path(__file__).resolve().parents[1] / "driver" / "halftruck" / "data" / \
    "example_profile.csv"




# -- 3. flags and parameters that contradict each other ---------------------------------------
@pytest.mark.parametrize("argv, needle", [
    (["simulate", "--road", "bump", "--set", "road=3"],
     "--road bump contradicts road = 3 given as a parameter"),
    (["simulate", "--road", "iso:C:7", "--set", "road_seed=8"],
     "--road iso:C:7 contradicts road_seed = 8"),
    (["simulate", "--road", "iso:C", "--set", "iso_class=5"],
     "--road iso:C contradicts iso_class = 5"),
    (["simulate", "--speed", "60", "--set", "V=10"],
     "--speed 60 contradicts V = 10 m/s (36 km/h) given as a parameter"),
    (["simulate", "--set", f"road_file={EXAMPLE}"],
     "is read only on road 5 (profile), and the road here is 1 (sine)"),
    (["simulate", "--set", "road=2", "--set", "iso_class=4"],
     "iso_class = 4 is read only on road 4 (iso), and the road here is 2 (bump)"),
    (["simulate", "--road", f"profile:{EXAMPLE}", "--set", "road_file=/elsewhere.csv"],
     "contradicts road_file = '/elsewhere.csv'"),
    (["speeds", "--set", "V=10"], "--speed 20:100:10 contradicts V = 10 m/s"),
    (["speeds", "--road", "iso:C", "--speed", "50", "--set", "iso_class=2"],
     "--road iso:C contradicts iso_class = 2"),
    (["sensitivity", "--speed", "70", "--set", "V=20"], "--speed 70 contradicts V = 20 m/s"),
    (["spectral", "--setup", "table3", "--speed", "60,80", "--set", "V=10"],
     "--speed 60,80 contradicts V = 10 m/s"),
    (["road-friendly", "--set", "V=3"], "the Annex II test sets V itself"),
    (["road-friendly", "--set", "road=4"], "the Annex II test sets road itself"),
    (["semiactive", "--set", "iso_class=4"], "semiactive sets iso_class itself"),
])
def test_a_flag_that_contradicts_a_parameter_is_one_line(tmp_path, capsys, argv, needle):
    _one_line(capsys, [*argv, "--out", str(tmp_path / "out")], needle)
    assert not (tmp_path / "out").exists()


def test_a_road_in_params_with_another_road_flag_is_refused(tmp_path, capsys):
    params = tmp_path / "p.toml"
    params.write_text(f'road = 5\nroad_file = "{EXAMPLE}"\n')
    _one_line(capsys, ["simulate", "--road", "bump", "--params", str(params), "--out",
                       str(tmp_path / "o")], "--road bump contradicts road = 5")
    params.write_text("V = 10.0\n")
    for command in ("optimize", "sweep"):
        _one_line(capsys, [command, "--out", str(tmp_path / "run"), "--suspension", "linear",
                           "--road", "sine", "--s", "0.2", "--speed", "60", "--params",
                           str(params)], "--speed 60 contradicts V = 10 m/s")


def test_agreeing_flags_and_parameters_pass_and_v_sets_spectral_speed(capsys):
    assert main(["spectral", "--setup", "table3", "--speed", "36", "--set", "V=10"]) == 0
    first = capsys.readouterr().out
    assert main(["spectral", "--setup", "table3", "--set", "V=10"]) == 0
    second = capsys.readouterr().out
    assert first == second and "iso:C     36 " in first  # V = 10 m/s is 36 km/h, not 80


# -- 12. road names in a TOML, seeds, duplicate roads, the labelled override ------------------
def test_road_takes_its_name_in_a_toml_file(tmp_path):
    from halftruck.model.param_files import InputFileError, read_params

    f = tmp_path / "p.toml"
    f.write_text('road = "Bump"\ndamping = "controlled"\n')
    assert read_params(f) == {"road": 2, "damping": 2}
    f.write_text('road = "bumpy"\n')
    with pytest.raises(InputFileError, match="or one of the names 'sine', 'bump'"):
        read_params(f)


def test_the_largest_seed_is_printed_as_an_integer(capsys):
    from halftruck.model.realizations import RealizationError, seeds

    with pytest.raises(RealizationError) as info:
        seeds({"road": 4, "road_seed": 2**31 - 1}, 4)
    assert "2147483647" in str(info.value) and "e+09" not in str(info.value)
    assert "at most 2147483644" in str(info.value)


@pytest.mark.parametrize("roads, params, needle", [
    ("iso:C,iso:C:1", {}, "iso:C and iso:C:1 are the same road here"),
    ("iso:C:1,iso:c", {}, "iso:C:1 and iso:C are the same road here"),
    ("iso:B,iso:C", {"road_gd_n0": 1e-4}, r"iso:B and iso:C are the same road here \(Gd\(n0\)"),
])
def test_one_road_named_twice_is_refused(roads, params, needle):
    from halftruck.model.road_spec import RoadSpecError, check_distinct, parse_roads

    with pytest.raises(RoadSpecError, match=needle):
        check_distinct(parse_roads(roads), params)
    check_distinct(parse_roads("iso:C,iso:C:1"), {"road_seed": 5})  # seed 5 and seed 1


def test_a_gd_override_is_labelled_by_its_value_in_spectral(capsys):
    assert main(["spectral", "--setup", "table3", "--set", "road_gd_n0=1e-4"]) == 0
    out = capsys.readouterr().out
    assert "iso:Gd=0.0001" in out and "iso:C " not in out


def test_an_overlong_path_is_one_line_exit_2(capsys):
    _one_line(capsys, ["simulate", "--out", "x" * 5000], "--out: a path of 5000 bytes; at most")
    err = _one_line(capsys, ["simulate", "--out", "d/" + "y" * 300], "a 300-byte name in it")
    assert len(err) < 200


# -- 2. spectral of an undamped or unsupported design ------------------------------------------
@pytest.mark.parametrize("sets, needle", [
    (["c_sf=0", "c_sr=0", "c_tf=0", "c_tr=0"], "is undamped"),
    (["c_sf=1", "c_sr=1", "c_tf=0", "c_tr=0"], "has a damping ratio of"),
    (["k_tf=1e-9"], "no static equilibrium to vibrate about"),
])
def test_spectral_refuses_what_has_no_finite_stationary_figures(capsys, sets, needle):
    argv = ["spectral", "--setup", "table3", "--speed", "79,80,81"]
    for s in sets:
        argv += ["--set", s]
    _one_line(capsys, argv, needle)


def test_the_undamped_mode_is_the_closed_form_one():
    """The modes of an undamped linear truck are those of K and M alone: the check names a
    real frequency of the system (the closed-form heave of the front wheel on its tyre and
    spring, sqrt((k1 + k_tf)/m_uf), is one when the body is held)."""
    import math

    import numpy as np

    from halftruck_phys.parameters import TABLE3_LINEAR, defaults

    from halftruck.model.reference import ReferenceModel
    from halftruck.model.spectral import modes

    p = {**defaults(), **TABLE3_LINEAR, "c_sf": 0.0, "c_sr": 0.0, "c_tf": 0.0, "c_tr": 0.0,
         "gravity": False}
    rm = ReferenceModel(p)
    found = sorted(f for f, _, _ in modes(rm))
    exact = sorted(np.sqrt(np.linalg.eigvals(np.linalg.solve(rm.M, rm.K)).real) / (2 * math.pi))
    assert found == pytest.approx(exact, rel=1e-9)
    assert all(abs(zeta) < 1e-9 for _, zeta, _ in modes(rm))


# -- 4. build-fmu never replaces what it did not write -------------------------------------------
def _fake_fmu(path: Path, component="HalfTruck", ours=True):
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("modelDescription.xml", f'<fmiModelDescription fmiVersion="2.0" '
                                           f'modelName="{component}"/>')
        if ours:
            z.writestr(f"resources/halftruck_slave_{component.lower()}_abc.py", "")


def test_build_destinations_are_new_files_or_our_own_fmus(tmp_path):
    from halftruck.fmu.build import FmuDestinationError, check_replaceable, fmu_destination

    assert fmu_destination(tmp_path) == tmp_path / "HalfTruck.fmu"
    assert fmu_destination(tmp_path / "x.fmu") == tmp_path / "x.fmu"
    for bad in ("/dev/null", tmp_path / "notes", tmp_path / "HalfTruck.zip"):
        with pytest.raises(FmuDestinationError, match="ends in .fmu"):
            fmu_destination(bad)
    check_replaceable(tmp_path / "new.fmu", "HalfTruck")  # nothing there
    own = tmp_path / "own.fmu"
    _fake_fmu(own)
    check_replaceable(own, "HalfTruck")
    with pytest.raises(FmuDestinationError, match="not a Road.fmu this tool built"):
        check_replaceable(own, "Road")
    theirs = tmp_path / "theirs.fmu"
    _fake_fmu(theirs, ours=False)
    (tmp_path / "notes.fmu").write_text("my notes")
    fifo = tmp_path / "pipe.fmu"
    os.mkfifo(fifo)
    link = tmp_path / "link.fmu"
    link.symlink_to("/dev/null")
    (tmp_path / "dir.fmu").mkdir()
    for path, needle in ((theirs, "not a HalfTruck.fmu this tool built"),
                         (tmp_path / "notes.fmu", "not a HalfTruck.fmu this tool built"),
                         (fifo, "not a regular file"), (link, "is a symbolic link"),
                         (tmp_path / "dir.fmu", "is a folder")):
        with pytest.raises(FmuDestinationError, match=needle):
            check_replaceable(path, "HalfTruck")
    assert (tmp_path / "notes.fmu").read_text() == "my notes"


def test_build_fmu_refuses_before_building(tmp_path, capsys):
    (tmp_path / "notes.fmu").write_text("my notes")
    _one_line(capsys, ["build-fmu", "--out", str(tmp_path / "notes.fmu")],
              "is not a HalfTruck.fmu this tool built; it is not replaced")
    _one_line(capsys, ["build-fmu", "--out", "/dev/null"], "an FMU's file name ends in .fmu")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.fmu"]


# -- 5. every command's folder: new, empty, or the tool's own ------------------------------------
@pytest.mark.parametrize("command, files", [
    ("simulate", ["outputs.csv"]),
    ("export", ["HOSTING.md", "check_host.py"]),
    ("spectral", ["notes.txt"]),
    ("cosim", ["outputs.csv"]),
    ("semiactive", ["report.md"]),
    ("speeds", ["speeds.csv"]),
    ("validate", ["report.md"]),
    ("road-friendly", ["road_friendly.png"]),
    ("sensitivity", [".hidden"]),
    ("optimize", ["result.csv"]),
    ("pareto", ["front.csv"]),
    ("sweep", ["points"]),
])
def test_a_users_folder_is_refused_and_kept(tmp_path, command, files):
    from halftruck.storage.files import OutputError
    from halftruck.storage.output_folder import OutputFolder

    folder = tmp_path / "mine"
    folder.mkdir()
    for name in files:
        (folder / name).write_text("the user's")
    with pytest.raises(OutputError, match="holds files halftruck did not write"):
        OutputFolder(folder, command).check()
    with pytest.raises(OutputError, match="holds files halftruck did not write"):
        with OutputFolder(folder, command):
            pass
    assert all((folder / n).read_text() == "the user's" for n in files)
    assert sorted(p.name for p in folder.iterdir()) == sorted(files)


def test_new_empty_and_own_folders_are_taken_and_the_root_never(tmp_path):
    from halftruck.storage.files import OutputError
    from halftruck.storage.output_folder import OWNER_FILE, OutputFolder

    (tmp_path / "empty").mkdir()
    for path in (tmp_path / "new" / "deep", tmp_path / "empty"):
        with OutputFolder(path, "simulate"):
            (path / "outputs.csv").write_text("ours")
        assert json.loads((path / OWNER_FILE).read_text())["command"] == "simulate"
        OutputFolder(path, "simulate").check()  # its own command writes there again
    for root in ("/", "//", "/tmp/.."):
        with pytest.raises(OutputError, match="the file system's root"):
            OutputFolder(root, "simulate").check()


def test_the_cli_refuses_a_users_folder_for_simulate(tmp_path, capsys):
    folder = tmp_path / "mine"
    folder.mkdir()
    (folder / "outputs.csv").write_text("the user's")
    _one_line(capsys, ["simulate", "--out", str(folder), "--fmu", str(tmp_path / "none.fmu")],
              "holds files halftruck did not write (outputs.csv)")
    _one_line(capsys, ["spectral", "--setup", "table3", "--out", "/"],
              "the file system's root")
    assert (folder / "outputs.csv").read_text() == "the user's"


# -- 10. a huge TOML is refused before it is parsed -----------------------------------------------
def test_a_huge_toml_is_refused_at_once(tmp_path):
    from halftruck.model.param_files import MAX_TOML_BYTES, InputFileError, read_params

    f = tmp_path / "huge.toml"
    with open(f, "w") as fh:
        for k in range(2_000_000):
            fh.write(f"unknown_{k} = 1\n")
    with pytest.raises(InputFileError, match=f"at most {MAX_TOML_BYTES} are read"):
        read_params(f)  # refused by its size, before any parsing
    f.write_text("".join(f"unknown_{k} = 1\n" for k in range(40_000)))  # under the bound
    with pytest.raises(InputFileError, match="unknown parameter 'unknown_0'"):
        read_params(f)


# -- special files as inputs: named for what they are, never read -------------------------------
@pytest.mark.parametrize("argv, needle", [
    (["cosim", "/dev/zero", "--out", "OUT"], "/dev/zero: not a regular file"),
    (["cosim", "FIFO", "--out", "OUT"], "not a regular file"),
    (["simulate", "--out", "OUT", "--fmu", "/dev/zero"], "/dev/zero: not a regular file"),
    (["check-host", "/dev/null"], "/dev/null: not a regular file"),
    (["spectral", "--result", "/dev/zero"], "--result /dev/zero: not a regular file"),
    (["spectral", "--params", "FIFO"], "not a regular file"),
    (["sensitivity", "--out", "OUT", "--ranges", "/dev/urandom"], "not a regular file"),
    (["simulate", "--out", "OUT", "--road", "profile:/dev/zero"], "not a regular file"),
    (["simulate", "--out", "OUT", "--road", "profile:FIFO"], "not a regular file"),
])
def test_special_files_as_inputs_are_refused_at_once(tmp_path, capsys, argv, needle):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    argv = [a.replace("FIFO", str(fifo)) if "FIFO" in a else str(tmp_path / "out")
            if a == "OUT" else a for a in argv]
    _one_line(capsys, argv, needle)


# -- 8. a study's size, before it starts ----------------------------------------------------------
@pytest.mark.parametrize("argv, needle", [
    # The case: 81 speeds x 4096 realisations x 80 000 s.
    (["speeds", "--road", "iso:C", "--speed", "20:100:1", "--duration", "80000",
      "--realizations", "4096"], "this speed study would be 331776 runs, 2.66e+10 s of driving"),
    (["simulate", "--road", "iso:C", "--duration", "80000", "--interval", "1",
      "--realizations", "4096"], "this simulation would be 4096 runs"),
    (["sensitivity", "--n", "65536", "--realizations", "64"], "this sensitivity study would be"),
    (["speeds", "--road", "iso:C", "--speed", "50", "--realizations", "2", "--max-simulated",
      "100"], "the limit is 100 s of driving"),
])
def test_a_study_too_large_is_refused_before_it_starts(tmp_path, capsys, argv, needle):
    err = _one_line(capsys, [*argv, "--out", str(tmp_path / "out"), "--fmu",
                             str(tmp_path / "none.fmu")], needle)
    assert "--max-simulated" in err
    assert not (tmp_path / "out").exists()


def test_the_workload_counts_runs_and_driving():
    from halftruck_phys.parameters import defaults

    from halftruck.model.road_spec import parse_roads, parse_speeds
    from halftruck.studies.speeds import speed_plans, speeds_workload

    roads, speeds = parse_roads("bump,iso:C"), parse_speeds("36,72")
    plans = speed_plans({}, roads, speeds, length=720.0, lead_in=0.0, realizations_per_point=3)
    size = speeds_workload(defaults(), roads, speeds, plans, 3)
    # bump: one run per speed; iso: three. 720 m at 10 and 20 m/s: 72 s and 36 s.
    assert size.runs == 2 + 6
    assert size.simulated_s == pytest.approx((72 + 36) * (1 + 3))


def test_a_long_optimisation_is_warned_of_not_refused(capsys):
    from halftruck.cli.inputs import check_optimisation_size
    from halftruck.optim.problem import SuspensionProblem

    problem = SuspensionProblem("linear", "sine", 0.15)
    size = check_optimisation_size([problem], 1000, 10000, 150, "this optimisation")
    assert size.runs == 1000 * 10000 + 150
    assert size.simulated_s == pytest.approx(size.runs * problem.duration)
    assert "warning: at most, this optimisation is 10000150 runs" in capsys.readouterr().err
    check_optimisation_size([problem], 10, 10, 0, "this optimisation")
    assert capsys.readouterr().err == ""


# -- the Annex II test of a design at the bounds' corner ----------------------------------------
def test_an_annex_excitation_outside_the_model_is_not_applicable_not_a_crash():
    """The linear problem's stiffest rear spring (1500 kN/m): extending it by 80 mm takes
    120 kN, whose held state would lift the wheel 1.19 m (y_ur0 outside [-1, 1] m: pareto
    and optimize --road-friendly crashed there). The drop is not applicable; the Annex asks
    for one of its three methods."""
    from halftruck_phys.parameters import defaults
    from halftruck_phys.statics import rear_held_deviation, rear_lift_force

    from halftruck.standards.road_friendly import NotApplicable, _test_setup, _verdict

    p = {**defaults(), "k1": 1.5e6, "k2": 0.0, "k3": 1.5e6, "k4": 0.0, "c_sf": 5e3,
         "c_sr": 5e3, "gravity": True}
    lift = rear_lift_force(p, 0.080)
    assert lift == pytest.approx(1.5e6 * 0.080)  # a linear spring: k e
    assert rear_held_deviation(p, lift)["y_ur0"] == pytest.approx(lift / p["k_tr"])
    with pytest.raises(NotApplicable, match=r"drop: its initial deviation would be y_ur0 = "
                                            r"1\.18\d* m, outside \[-1, 1\] m"):
        _test_setup(p, "drop", {})
    _test_setup(p, "pull-down", {})  # the others stay
    _test_setup(p, "step", {})
    from halftruck.standards.road_friendly import DecayTest

    tests = [DecayTest(m, d, 1.2, 0.25, 0.25, 5) for m in ("step", "pull-down")
             for d in ("fitted", "removed")]
    result = _verdict(p, tests, {"drop": "drop: its initial deviation would be y_ur0 = 1.19 m"})
    assert "not applicable, drop" in result.note and result.frequency_hz == 1.2


def test_an_overlong_road_is_one_short_line(capsys):
    err = _one_line(capsys, ["simulate", "--out", "o", "--road", "profile:" + "x" * 5000],
                    "[...]")
    assert len(err) < 700 and "File name too long" in err
