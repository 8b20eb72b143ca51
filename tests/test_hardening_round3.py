"""Hardening, third round (issue 34), the fast tier: user files with a record's name, bounded
SSP archives, the SSP reader's checks of a system before it runs, the FMU's own step, and the
flags that were silently ignored. Each case failed on the main before it (a replaced file,
an unbounded inflate, a traceback, a wrong number with fmi2OK or a flag without effect)."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import pytest

from cli_checks import one_line as _one_line

from halftruck.cli import main

ROOT = Path(__file__).resolve().parents[1]




# -- 1. a folder's owner is what the tool recorded, never a file's name ------------------------
#: A record file of each command (for the first nine, the names that once made a folder count
#: as the command's).
RECORDS = {
    "pareto": "front.json", "optimize": "result.json", "sweep": "sweep.json",
    "validate": "metrics.json", "simulate": "indices.json", "speeds": "speeds.json",
    "sensitivity": "sensitivity.json", "road-friendly": "road_friendly.json",
    "spectral": "spectral.json", "export": "HOSTING.md", "cosim": "indices.json",
    "semiactive": "semiactive.json", "compare-suspensions": "comparison.json",
}


@pytest.mark.parametrize("command", sorted(RECORDS))
@pytest.mark.parametrize("name", ["record", "checkpoint.json"])
def test_a_users_file_named_like_a_record_is_kept(tmp_path, command, name):
    from halftruck.storage.files import OutputError
    from halftruck.storage.output_folder import COMMANDS, OutputFolder

    assert set(RECORDS) == set(COMMANDS)  # every command that writes a folder is tested
    name = RECORDS[command] if name == "record" else name
    folder = tmp_path / "mine"
    folder.mkdir()
    (folder / name).write_text("my own notes, not JSON")
    with pytest.raises(OutputError, match=rf"holds files halftruck did not write \({name}\)"):
        OutputFolder(folder, command).check()
    with pytest.raises(OutputError, match="holds files halftruck did not write"):
        with OutputFolder(folder, command):
            pass
    assert (folder / name).read_text() == "my own notes, not JSON"
    assert [p.name for p in folder.iterdir()] == [name]


def test_a_folder_the_command_made_keeps_the_users_other_files(tmp_path, capsys):
    folder = tmp_path / "D"
    argv = ["spectral", "--setup", "table3", "--road", "iso:C", "--speed", "80", "--set",
            "k2=0", "--set", "k4=0", "--out", str(folder)]
    assert main(argv) == 0
    (folder / "my notes.txt").write_text("mine")
    assert main(argv) == 0  # its own folder: written again
    capsys.readouterr()
    assert (folder / "my notes.txt").read_text() == "mine"
    assert json.loads((folder / "spectral.json").read_text())


# -- 6, 7. flags refused before any work, none silently ignored ------------------------------
@pytest.mark.parametrize("argv, needle", [
    (["export", "--ssp", "--stop", "1e12"], "more than 86400000 communication steps"),
    (["export", "--ssp", "--controller", "c_min=30000,c_max=300"],
     "c_min = 30000 N.s/m must not exceed its c_max = 300 N.s/m"),
    (["export", "--ssp", "--controller", "G_gnd_f=5000,G_gnd_f=6000"],
     "--controller gives G_gnd_f twice"),
    (["export", "--ssp", "--controller", ",,,"], "none of them empty"),
    (["export", "--ssp", "--controller", "G_gnd_f=5000,,"], "none of them empty"),
    (["export", "--road", "iso:C"], "--road describes the co-simulated system"),
    (["export", "--controller", "G_gnd_f=5000"], "--controller describes the co-simulated"),
    (["export", "--stop", "3"], "--stop describes the co-simulated system"),
    (["semiactive", "--set", "G_sky_f=5000"], "semiactive sets G_sky_f itself; the GA optimises"),
    (["semiactive", "--set", "c_sf=5000"], "semiactive sets c_sf itself"),
    (["semiactive", "--set", "damping=2"], "semiactive sets damping itself"),
    (["semiactive", "--set", "c_max=9000"], "semiactive sets c_max itself"),
    (["semiactive", "--seeds", "1,2"], "--seeds '1,2': at least 3 distinct seeds"),
    (["semiactive", "--seeds", "1,1,2"], "--seeds '1,1,2': 1 to 10 distinct values"),
    (["semiactive", "--lags", "0,60"], "--lags '0,60': each in [0, 50] ms"),
    (["semiactive", "--map-loads", "half"], "--map-loads 'half': laden and/or unladen"),
    (["semiactive", "--map-roads", "C,Q"], "iso:Q"),
    (["semiactive", "--map-speeds", "40,300"], "--map-speeds 300 km/h is outside"),
    (["semiactive", "--reoptimize", "-1"], "semiactive setting reoptimize = -1 must be in [0, 64]"),
    (["semiactive", "--set", "damper_lag=0.0005"], "damper_lag = 0.0005 s is under 2 solver"),
    (["simulate", "--road", "bump", "--realizations", "3"],
     "--realizations 3 needs a random road"),
    (["speeds", "--road", "bump", "--speed", "50", "--realizations", "3"],
     "--realizations 3 needs a random road"),
    (["optimize", "--suspension", "linear", "--road", "sine", "--s", "0.15", "--realizations",
      "3"], "--realizations 3 needs a random road"),
    (["pareto", "--suspension", "linear", "--road", "bump", "--s", "0.15", "--realizations",
      "2"], "--realizations 2 needs a random road"),
    (["sweep", "--suspension", "linear", "--road", "sine,bump", "--s", "0.15",
      "--realizations", "2"], "--realizations 2 needs a random road"),
])
def test_a_flag_without_effect_or_out_of_bounds_is_refused_first(tmp_path, capsys, argv, needle):
    _one_line(capsys, [*argv, "--out", str(tmp_path / "out")], needle)
    assert not (tmp_path / "out").exists()


# -- 3. every allowed solver_step gives the right figures; a larger one is refused -------------
@pytest.mark.parametrize("road", [1, 2, 4])
def test_the_figures_converge_over_the_whole_solver_step_range(road):
    """The design of the issue (Table 4, preloaded) on the sine, the bump and ISO C, 5 s:
    every index at each allowed step against a 0.1-ms step's. At 5 and 10 ms (allowed
    before) a_w's filter diverged: ride_rms_w 1e20 m/s^2 with fmi2OK after one 1-s step."""
    from halftruck_phys import HalfTruckModel
    from halftruck_phys.model import INDEX_NAMES
    from halftruck_phys.parameters import MAX_SOLVER_STEP, PARAM_BY_NAME, TABLE4_NONLINEAR

    spec = PARAM_BY_NAME["solver_step"]
    assert spec.upper == MAX_SOLVER_STEP == 2e-3

    def indices(h, one_step=False):
        m = HalfTruckModel()
        m.update({**TABLE4_NONLINEAR, "road": road, "gravity": True, "V": 20.0,
                  "solver_step": h})
        m.initialize(0.0, 5.0)
        m.advance(1.0 if one_step else 5.0)
        return m.outputs()

    fine = indices(1e-4)
    for h in (spec.lower * 1000, 5e-4, 1e-3, 1.5e-3, MAX_SOLVER_STEP):
        got = indices(h)
        for name in INDEX_NAMES:
            # A peak is taken at step ends: its error is of order (omega h)^2, 5e-4 at 2 ms.
            rel = 1e-3 if name.startswith(("max_", "crest_factor")) else 1e-4
            if fine[name]:
                assert got[name] == pytest.approx(fine[name], rel=rel), (h, name)
    one = indices(MAX_SOLVER_STEP, one_step=True)  # the one 1-s step
    assert one["ride_rms_w"] == pytest.approx(indices(1e-4, one_step=True)["ride_rms_w"],
                                              rel=1e-4)


def test_a_solver_step_beyond_the_stable_range_is_refused_with_its_reason():
    from halftruck_phys import HalfTruckModel
    from halftruck_phys.model import ModelError

    for h in (0.005, 0.01):
        with pytest.raises(ModelError, match=r"outside the allowed range \[1e-06, 0.002\] s: "
                                             r"the ISO 2631-1 Wk filter"):
            HalfTruckModel().update({"solver_step": h})


# -- 8. the controller's law at the ends of the floating-point range -------------------------
@pytest.mark.parametrize("v_s, v_u, expected", [
    (1.7e308, -1.7e308, (1000.0 + 5000.0) / 2),  # the issue's: NaN with fmi2OK before
    (-1.7e308, 1.7e308, 3000.0),
    (1.7e308, 1.7e308, 300.0),  # no relative motion: the least the damper does
    (1e308, -1e-308, 1000.0),  # the body alone moves: sky-hook's G_sky
    (0.3, -0.1, (1000.0 * 0.3 + 5000.0 * 0.1) / 0.4),  # an ordinary point, unchanged
])
def test_the_controller_gives_a_finite_coefficient_for_every_finite_input(v_s, v_u, expected):
    """c = clip((G_sky v_s - G_gnd v_u) / (v_s - v_u), c_min, c_max), whose ratio exists for
    every finite pair even where the difference overflows."""
    from halftruck_phys.components import ControllerModel

    c = ControllerModel()
    c.update({"G_sky_f": 1000.0, "G_gnd_f": 5000.0, "c_min": 300.0, "c_max": 20000.0})
    c.initialize(0.0, 1.0)
    c.set_input("v_sf", v_s)
    c.set_input("v_uf", v_u)
    value, = c.output_values(["c_sf"])
    assert value == pytest.approx(expected, rel=1e-12)


# -- 9. no compiled master left behind -----------------------------------------------------------
def test_the_compiled_c_master_is_removed_when_the_process_exits():
    import shutil
    import subprocess
    import sys

    if not (shutil.which("cc") or shutil.which("gcc")):
        pytest.skip("no C compiler")
    code = ("from halftruck.cosim.c_master import compile_master; "
            "exe = compile_master(); assert exe.is_file(); print(exe.parent)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True)
    folder = Path(proc.stdout.strip())
    assert folder.name.startswith("halftruck_cmaster_") and not folder.exists()
