"""Hardening, third round (issue 34), the integration tier: the commands on the built FMUs
(user files kept, the SSP reader against the real FMUs, the FMU's step range, validation
without the co-simulation's FMUs)."""

from __future__ import annotations

import re
import zipfile
from pathlib import Path

import pytest

from cli_checks import one_line as _one_line

from halftruck.cli import main

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(autouse=True)
def _session_cache(monkeypatch, cache_dir):
    """The commands run in this process extract the FMU where the session's runners do: a
    second extraction would import the FMU's physics from another folder under the same name."""
    monkeypatch.setenv("HALFTRUCK_CACHE_DIR", str(cache_dir))




# -- 1. a folder's owner is what the tool recorded, never a file's name ------------------------
@pytest.mark.parametrize("argv, record", [
    (["spectral", "--setup", "table3", "--road", "iso:C", "--speed", "80", "--set", "k2=0",
      "--set", "k4=0"], "spectral.json"),
    (["simulate", "--road", "bump"], "indices.json"),
    (["speeds", "--road", "bump", "--speed", "50"], "speeds.json"),
    (["road-friendly", "--setup", "table3"], "road_friendly.json"),
    (["validate", "--case", "linear_sine"], "metrics.json"),
    (["optimize", "--suspension", "linear", "--road", "sine", "--s", "0.15"], "result.json"),
    (["sensitivity"], "sensitivity.json"),
    (["semiactive"], "semiactive.json"),
    (["cosim", str(ROOT / "pyproject.toml")], "indices.json"),
    (["export"], "HOSTING.md"),
    (["pareto", "--suspension", "linear", "--road", "sine", "--s", "0.15", "--objectives",
      "road_damage,ride_rms_w"], "front.json"),
    (["sweep", "--suspension", "linear", "--road", "sine", "--s", "0.15"], "sweep.json"),
])
def test_the_cli_keeps_a_users_file_named_like_its_record(tmp_path, capsys, fmu_path, argv,
                                                         record):
    """Each command given a folder that holds only a user's file named like its record (for
    the first five, the issue's cases: each exited 0 and replaced the file)."""
    folder = tmp_path / "D"
    folder.mkdir()
    (folder / record).write_text("plain text of mine")
    fmu = [] if argv[0] in ("cosim", "export") else ["--fmu", str(fmu_path)]
    _one_line(capsys, [*argv, "--out", str(folder), *fmu],
              f"holds files halftruck did not write ({record})")
    assert (folder / record).read_text() == "plain text of mine"
    assert [p.name for p in folder.iterdir()] == [record]




# -- 2, 4, 5. SSP archives: bounded, and checked before anything runs ---------------------------
SSD = "SystemStructure.ssd"


def good_system():
    from halftruck.cosim.system import truck_system

    return truck_system({"road": 2, "gravity": True, "V": 15.0},
                        controller={"G_gnd_f": 5000.0, "G_gnd_r": 5000.0})


@pytest.fixture(scope="module")
def good_ssp(component_fmus, tmp_path_factory):
    """The exported truck on the bump with the controller (every element, every wiring)."""
    from halftruck.cosim.ssp import write_ssp

    return write_ssp(good_system(), component_fmus,
                     tmp_path_factory.mktemp("ssp") / "good.ssp", 1.0)


def mutated(good: Path, out: Path, edit=None, *, entries=None, method=zipfile.ZIP_DEFLATED):
    """``good`` rewritten: ``edit(name, data) -> data`` on every entry (None drops it), then
    ``entries`` (name -> bytes) added."""
    with zipfile.ZipFile(good) as z:
        items = [(n, z.read(n)) for n in z.namelist()]
    with zipfile.ZipFile(out, "w", method) as z:
        for name, data in items:
            data = edit(name, data) if edit else data
            if data is not None:
                z.writestr(name, data)
        for name, data in (entries or {}).items():
            z.writestr(name, data)
    return out


def text_edit(name_wanted: str, old: str, new: str, count: int = 1):
    def edit(name, data):
        if name != name_wanted:
            return data
        text = data.decode()
        assert old in text, (name, old)
        return text.replace(old, new, count).encode()
    return edit


def connector_unit(unit: str):
    """The edit that declares the truck's ``y_rf_in`` connector in ``unit``."""
    head = '<ssd:Connector name="y_rf_in" kind="input">\n            '
    return text_edit(SSD, head + '<ssc:Real unit="m" />', head + f'<ssc:Real unit="{unit}" />')


def refused(path: Path, tmp_path: Path, needle: str):
    """read_ssp refuses ``path`` with one line naming ``needle``; so does `cosim` (exit 2)."""
    from halftruck.cosim.ssp import SspError, read_ssp

    unpacked = tmp_path / "unpacked"
    unpacked.mkdir(exist_ok=True)
    with pytest.raises(SspError) as info:
        read_ssp(path, unpacked)
    assert "\n" not in str(info.value) and needle in str(info.value), str(info.value)
    return str(info.value)


def test_the_good_ssp_reads_back(good_ssp, tmp_path):
    from halftruck.cosim.ssp import read_ssp

    system, fmus, stop = read_ssp(good_ssp, tmp_path)
    written = good_system()
    assert system.parameters == written.parameters
    assert system.connections == written.connections
    assert stop == 1.0 and sorted(fmus) == ["Controller", "HalfTruck", "Road"]
    assert isinstance(system.parameters["HalfTruck"]["road"], int)
    assert system.parameters["Road"]["V"] == 15.0
    assert len({p.parent for p in fmus.values()}) == 3  # each element its own file


def test_a_zip_bomb_fmu_is_refused_before_anything_is_written(good_ssp, tmp_path):
    bomb = b"\0" * 20_000_000  # deflates about 1000:1
    path = mutated(good_ssp, tmp_path / "bomb.ssp",
                   lambda n, d: bomb if n == "resources/Road.fmu" else d)
    with zipfile.ZipFile(path) as z:
        assert z.getinfo("resources/Road.fmu").compress_size < 100_000  # 20 MB from 20 kB
    refused(path, tmp_path, "a zip bomb")
    assert list((tmp_path / "unpacked").iterdir()) == []  # refused before it was unpacked


def test_an_xml_bomb_ssd_or_ssv_is_refused(good_ssp, tmp_path):
    pad = "<!--" + " " * 5_000_000 + "-->"
    for name in (SSD, "resources/Road.ssv"):
        edit = text_edit(name, "?>", "?>" + pad)
        stored = mutated(good_ssp, tmp_path / "xml.ssp", edit, method=zipfile.ZIP_STORED)
        refused(stored, tmp_path, f"{name} inflates to")  # stored: no ratio, only the size
        deflated = mutated(good_ssp, tmp_path / "xmlz.ssp", edit)
        refused(deflated, tmp_path, "inflates")


def test_the_archive_bounds_hold_for_an_fmu_too(tmp_path):
    from halftruck.fmu.runner import FmuFileError, check_fmu

    path = tmp_path / "bomb.fmu"
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("modelDescription.xml", "<fmiModelDescription/>")
        z.writestr("binaries/linux64/x.so", b"\0" * 20_000_000)
    with pytest.raises(FmuFileError, match="a zip bomb"):
        check_fmu(path)


@pytest.mark.parametrize("case, edit, needle", [
    ("long road_file", text_edit("resources/Road.ssv", "</ssv:Parameters>",
                                 '<ssv:Parameter name="road_file"><ssv:String value="'
                                 + "x" * 5000 + '"/></ssv:Parameter></ssv:Parameters>'),
     "road_file"),
    ("binding without source or values",
     text_edit(SSD, '<ssd:ParameterBinding source="resources/Road.ssv" />',
               "<ssd:ParameterBinding />"),
     "has neither a source nor inline ParameterValues"),
    ("road element renamed", text_edit(SSD, 'name="Road"', 'name="Street"'),
     "element 'Street' is 'resources/Road.fmu', the FMU of 'Road'"),
    ("stop time not a number", text_edit(SSD, 'stopTime="1.0"', 'stopTime="abc"'),
     "stopTime='abc' is not a number"),
    ("start time not 0", text_edit(SSD, 'startTime="0.0"', 'startTime="5"'),
     "starts every run at 0 s"),
    ("V in km/h without a definition",
     text_edit("resources/Road.ssv", 'unit="m/s"', 'unit="km/h"'),
     "unit 'km/h' has no definition"),
    ("a connector in mm", connector_unit("mm"), "unit 'mm' has no definition"),
    ("a connector in mm with its definition",
     lambda n, d: text_edit(SSD, "<ssd:Units>", '<ssd:Units><ssc:Unit name="mm"><ssc:BaseUnit '
                            'm="1" factor="0.001"/></ssc:Unit>')(n, connector_unit("mm")(n, d)),
     "connector HalfTruck.y_rf_in is in 'mm', its FMU's variable in 'm': this master does not "
     "convert connector units"),
    ("a connector in N", connector_unit("N"),
     "connector HalfTruck.y_rf_in is in 'N', its FMU's variable in 'm'"),
    ("a connector of the wrong kind",
     text_edit(SSD, '<ssd:Connector name="y_rf_in" kind="input">',
               '<ssd:Connector name="y_rf_in" kind="output">'),
     "connector HalfTruck.y_rf_in is declared 'output', its FMU's variable is 'input'"),
    ("a connector of the wrong type",
     text_edit(SSD, '<ssd:Connector name="road" kind="parameter">\n            <ssc:Integer />',
               '<ssd:Connector name="road" kind="parameter">\n            <ssc:Real />'),
     "connector Road.road is declared Real, its FMU's variable is Integer"),
    ("a binding that is not a parameter set",
     lambda n, d: (b"<?xml version='1.0'?><notes>mine</notes>" if n == "resources/Road.ssv"
                   else d),
     "is a 'notes', not an ssv:ParameterSet"),
    ("geometry that differs", text_edit("resources/Road.ssv", "</ssv:Parameters>",
                                        '<ssv:Parameter name="a1"><ssv:Real value="5.0" '
                                        'unit="m"/></ssv:Parameter></ssv:Parameters>'),
     "Road.a1 = 5 m but HalfTruck.a1 = 2.34 m"),
    ("two connections into one input",
     text_edit(SSD, 'endConnector="y_rr_in"', 'endConnector="y_rf_in"'),
     "HalfTruck.y_rf_in is connected 2 times"),
    ("an input left unconnected",
     lambda n, d: d if n != SSD else re.sub(
         rb'<ssd:Connection startElement="Road" startConnector="v_rr"[^>]*/>', b"", d),
     "HalfTruck.v_rr_in is not connected"),
    ("no connections at all",
     lambda n, d: d if n != SSD else re.sub(rb"<ssd:Connection [^>]*/>", b"", d),
     "is not connected"),
    ("an element named twice", text_edit(SSD, 'name="Controller"', 'name="Road"'),
     "element 'Road' is defined twice"),
    ("a Real bound to an Integer",
     text_edit("resources/Road.ssv", '<ssv:Integer value="2" />', '<ssv:Real value="6.7" />'),
     "Road.road is Integer in its FMU, the file gives it as Real ('6.7')"),
    ("an unknown parameter",
     text_edit("resources/Road.ssv", '<ssv:Parameter name="y_r">', '<ssv:Parameter name="y_q">'),
     "'y_q' is not a parameter of Road.fmu"),
])
def test_a_malformed_ssp_is_refused_in_one_line(good_ssp, tmp_path, case, edit, needle):
    refused(mutated(good_ssp, tmp_path / "bad.ssp", edit), tmp_path, needle)


def test_a_flipped_byte_is_one_line(good_ssp, tmp_path):
    data = bytearray(good_ssp.read_bytes())
    with zipfile.ZipFile(good_ssp) as z:
        for name in (SSD, "resources/Road.fmu"):
            info = z.getinfo(name)
            bad = bytearray(data)
            # The entry's data start after its 30-byte local header, name and extra field.
            start = info.header_offset + 30 + len(info.filename.encode()) + len(info.extra)
            bad[start + info.compress_size // 2] ^= 0x5A
            path = tmp_path / "flipped.ssp"
            path.write_bytes(bytes(bad))
            refused(path, tmp_path, "not a readable SSP file")


def test_a_binding_in_km_h_with_its_definition_is_converted(good_ssp, tmp_path):
    from halftruck.cosim.ssp import read_ssp

    edit = text_edit("resources/Road.ssv", '<ssv:Real value="15.0" unit="m/s" />',
                     '<ssv:Real value="54" unit="km/h" />')
    ssv_units = ('<ssc:Unit name="km/h"><ssc:BaseUnit m="1" s="-1" factor="0.2777777777777778"'
                 '/></ssc:Unit></ssv:Units>')

    def both(name, data):
        data = edit(name, data)
        return data.replace(b"</ssv:Units>", ssv_units.encode()) if name.endswith(
            "Road.ssv") else data

    path = mutated(good_ssp, tmp_path / "kmh.ssp", both)
    system, _, _ = read_ssp(path, tmp_path)
    assert system.parameters["Road"]["V"] == pytest.approx(15.0, rel=1e-15)  # 54 km/h


def test_two_sources_of_one_base_name_stay_two_models(good_ssp, tmp_path):
    from halftruck.cosim.ssp import read_ssp

    def move(name, data):
        if name == SSD:
            return (data.replace(b'source="resources/Road.fmu"', b'source="resources/a/m.fmu"')
                    .replace(b'source="resources/HalfTruck.fmu"', b'source="resources/b/m.fmu"'))
        return None if name in ("resources/Road.fmu", "resources/HalfTruck.fmu") else data

    with zipfile.ZipFile(good_ssp) as z:
        extra = {"resources/a/m.fmu": z.read("resources/Road.fmu"),
                 "resources/b/m.fmu": z.read("resources/HalfTruck.fmu")}
    (tmp_path / "out").mkdir()
    system, fmus, _ = read_ssp(mutated(good_ssp, tmp_path / "same.ssp", move, entries=extra),
                               tmp_path / "out")
    assert fmus["Road"] != fmus["HalfTruck"]
    assert fmus["Road"].read_bytes() == extra["resources/a/m.fmu"]


def test_cosim_refuses_a_miswired_ssp_with_exit_2(good_ssp, tmp_path, capsys):
    path = mutated(good_ssp, tmp_path / "bad.ssp",
                   text_edit(SSD, 'endConnector="y_rr_in"', 'endConnector="y_rf_in"'))
    _one_line(capsys, ["cosim", str(path), "--out", str(tmp_path / "out")],
              "HalfTruck.y_rf_in is connected 2 times")
    assert not (tmp_path / "out").exists()


# -- beside the probe: validate without the co-simulation's FMUs writes what ran -------------
def test_validate_without_road_fmu_reports_the_case_not_run_and_writes_the_rest(
        fmu_path, tmp_path, capsys):
    import json
    import shutil

    alone = tmp_path / "models"
    alone.mkdir()
    shutil.copy(fmu_path, alone / "HalfTruck.fmu")  # what `python build_fmu.py` leaves
    out = tmp_path / "validation"
    rc = main(["validate", "--case", "linear_sine", "--case", "cosim_ssp_bump", "--fmu",
               str(alone / "HalfTruck.fmu"), "--out", str(out)])
    printed = capsys.readouterr().out
    assert rc == 1 and "1 case(s) not run: needs" in printed and "Road.fmu" in printed
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["passed"] is False
    assert [c["name"] for c in metrics["cases"]] == ["linear_sine"] and metrics["cases"][0]["passed"]
    assert [c["name"] for c in metrics["not_run"]] == ["cosim_ssp_bump"]
    report = (out / "report.md").read_text()
    assert "**cosim_ssp_bump**: NOT RUN: needs" in report and "linear_sine" in report


def test_an_ssv_solver_step_beyond_the_range_is_refused_not_run(good_ssp, tmp_path):
    edit = text_edit("resources/HalfTruck.ssv", "</ssv:Parameters>",
                     '<ssv:Parameter name="solver_step"><ssv:Real value="0.01" unit="s"/>'
                     '</ssv:Parameter></ssv:Parameters>')
    refused(mutated(good_ssp, tmp_path / "step.ssp", edit), tmp_path,
            "solver_step = 0.01 is outside the allowed range [1e-06, 0.002] s")


def test_speeds_of_an_undamped_design_with_its_lead_in_given_writes_its_report(
        fmu_path, tmp_path, capsys):
    out = tmp_path / "speeds"
    rc = main(["speeds", "--road", "iso:C", "--speed", "60", "--set", "c_sf=0", "--set",
               "c_sr=0", "--set", "c_tf=0", "--set", "c_tr=0", "--realizations", "2",
               "--lead-in", "100", "--length", "200", "--fmu", str(fmu_path), "--out", str(out)])
    capsys.readouterr()
    assert rc == 0  # a TypeError writing the report before
    assert "a mode that does not decay" in (out / "report.md").read_text()
