"""The road-profile file format (halftruck_phys.profile_file): what is a profile, and that
everything else is refused with the line and the reason instead of being read in part."""

from __future__ import annotations

import os
import threading

import pytest

from halftruck_phys.files import FileReadError
from halftruck_phys.profile_file import parse_profile, read_profile

ROWS = [(float(k), 0.01 * ((k * 7919) % 13 - 6)) for k in range(300)]


def _dots(sep=",", header="distance_m,elevation_m") -> str:
    return "\n".join([header, *(f"{x:.4f}{sep}{z:.4f}" for x, z in ROWS)]) + "\n"


def test_the_documented_format_is_read_exactly(tmp_path):
    text = "\ufeff# a comment\n\n" + _dots().replace("\n", "\r\n") + "  # trailing comment\n"
    f = tmp_path / "p.csv"
    f.write_text(text, encoding="utf-8")
    xs, zs = read_profile(f)
    assert xs == [x for x, _ in ROWS]
    assert zs == [round(z, 4) for _, z in ROWS]
    # Without a header, with blanks around the fields and exponents.
    assert parse_profile(" 0 , 1.5e-3\n1.0,  -2E-3 \n", "x") == ([0.0, 1.0], [0.0015, -0.002])


def _european(sep: str) -> str:
    return "\n".join(["distance_m" + sep + "elevation_m",
                      *(f"{x:.0f}{sep}{z:.4f}".replace(".", ",") for x, z in ROWS)]) + "\n"


@pytest.mark.parametrize("text, line, reason", [
    # The case: semicolons and decimal commas were read as a flat road.
    (_european(";"), 1, "a semicolon separates the fields"),
    (_european("\t"), 1, "a tab separates the fields"),
    ("0;0\n1;0.1\n", 1, "a semicolon"),
    # Decimal commas with a comma separator: three or four fields, never a part of one.
    ("0,0,0000\n1,0,0129\n", 1, "3 comma-separated fields, not 2"),
    ("0,5,1,25\n", 1, "4 comma-separated fields"),
    # A third column is refused, not dropped.
    ("distance_m,elevation_m,grade\n0,0,0\n1,0.1,0\n", 1, "3 comma-separated fields"),
    ("0,0\n1,0.1,0.2\n", 2, "3 comma-separated fields"),
    # Space-separated, thousands separators, words, hexadecimal, nan/inf, underscores.
    ("0 0\n1 0.1\n", 1, "1 comma-separated fields"),
    ("0,0\n1 000.5,0.1\n", 2, "not a decimal number"),
    ("0,0\n1'000.5,0.1\n", 2, "not a decimal number"),
    ("0,0\n0x10,0.1\n", 2, "not a decimal number"),
    ("0,0\n1,nan\n", 2, "not a decimal number"),
    ("0,0\n1,inf\n", 2, "not a decimal number"),
    ("0,0\n1_0,0.1\n", 2, "not a decimal number"),
    ("0,0\n1,\n", 2, "not a decimal number"),
    ("0,0\n1,1e999\n", 2, "a value is not finite"),
    # A header only first, and only names.
    ("0,0\ndistance_m,elevation_m\n1,0\n", 2, "not a decimal number"),
    ("a,b\nc,d\n0,0\n1,0\n", 2, "not a decimal number"),
    ("distance,1\n0,0\n1,0\n", 1, "not a decimal number"),
])
def test_anything_else_is_refused_with_the_line_and_the_reason(text, line, reason):
    with pytest.raises(FileReadError) as info:
        parse_profile(text, "road_file 'eu.csv'")
    message = str(info.value)
    assert message.startswith(f"road_file 'eu.csv' line {line}: "), message
    assert reason in message and "point as the decimal mark" in message


def test_too_few_points_and_order_are_refused():
    with pytest.raises(FileReadError, match="holds 1 point"):
        parse_profile("distance_m,elevation_m\n0,0\n", "f")
    with pytest.raises(FileReadError, match="line 3: distance 1 m does not increase"):
        parse_profile("0,0\n1,0\n1,0.1\n", "f")


def test_special_files_are_refused_at_once_and_size_is_bounded(tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    done = threading.Event()

    def read_fifo():
        with pytest.raises(FileReadError, match="not a regular file"):
            read_profile(fifo)
        done.set()

    worker = threading.Thread(target=read_fifo, daemon=True)
    worker.start()
    worker.join(10.0)
    assert done.is_set(), "opening a FIFO blocked"
    for device in ("/dev/zero", "/dev/null", "/dev/urandom"):
        with pytest.raises(FileReadError, match="not a regular file"):
            read_profile(device)
    with pytest.raises(FileReadError, match="is a folder"):
        read_profile(tmp_path)
    with pytest.raises(FileReadError, match="file not found"):
        read_profile(tmp_path / "missing.csv")
    big = tmp_path / "big.csv"
    big.write_text(_dots())
    with pytest.raises(FileReadError, match=r"bytes; at most 100 are read"):
        read_profile(big, max_bytes=100)
    latin = tmp_path / "latin.csv"
    latin.write_bytes("# h\xf6he\n0,0\n1,0\n".encode("latin-1"))
    with pytest.raises(FileReadError, match="not UTF-8 text"):
        read_profile(latin)


@pytest.mark.parametrize("model", ["HalfTruckModel", "RoadModel"])
def test_the_fmus_models_guard_road_file_alike(tmp_path, model):
    import halftruck_phys as phys

    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    eu = tmp_path / "eu.csv"
    eu.write_text(_european(";"))
    for path, needle in (("/dev/zero", "not a regular file"), (fifo, "not a regular file"),
                         (eu, "line 1: a semicolon separates the fields")):
        m = getattr(phys, model)()
        m.update({"road": 5, "road_file": str(path)})
        with pytest.raises(phys.ModelError, match=needle):
            m.initialize(0.0, 10.0)


def test_a_profile_is_checked_before_its_copy_and_the_copies_are_bounded(tmp_path, monkeypatch):
    import tempfile

    from halftruck.model.road_spec import RoadSpecError, parse_road
    from halftruck.records.profile import RoadProfile
    from halftruck.storage import inputs

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    eu = tmp_path / "eu.csv"
    eu.write_text(_european(";"))
    for spec, needle in ((f"profile:{eu}", f"road_file '{eu}' line 1: a semicolon"),
                         ("profile:/etc/passwd", "road_file '/etc/passwd' line 1"),
                         ("profile:/dev/zero", "not a regular file")):
        with pytest.raises(RoadSpecError, match=needle):
            parse_road(spec)
    assert list((tmp_path / "tmp").iterdir()) == []  # nothing copied
    with pytest.raises(FileReadError, match="road_file 'made by a test' line 1"):
        inputs.local_road_file(RoadProfile("0;0\n1;0\n", "made by a test"))
    paths = [inputs.local_road_file(RoadProfile(f"0,0\n{k + 1},0.01\n", f"p{k}"))
             for k in range(inputs.MAX_COPIES + 5)]
    kept = sorted((tmp_path / "tmp").glob("halftruck-roads-*/*.csv"))
    assert len(kept) == inputs.MAX_COPIES
    assert paths[-1] in map(str, kept) and paths[0] not in map(str, kept)
