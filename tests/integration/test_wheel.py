"""The wheel carries the FMU's sources: from the installed package alone, with no checkout,
``halftruck build-fmu`` builds the same FMU (the same code tag) and ``halftruck optimize`` runs."""

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import halftruck
from halftruck.fmu import build as builder

ROOT = Path(__file__).resolve().parents[2]


def test_the_wheel_alone_builds_the_fmu_and_runs_optimize(tmp_path):
    dist = tmp_path / "dist"
    out = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps",
                          "--no-build-isolation", "--no-index", "-q", "-w", str(dist), str(ROOT)],
                         capture_output=True, text=True, env={**os.environ,
                                                              "PIP_NO_INPUT": "1"})
    assert out.returncode == 0, out.stderr[-3000:]
    (wheel,) = dist.glob("*.whl")
    assert wheel.name == f"halftruck-{halftruck.__version__}-py3-none-any.whl"
    names = set(zipfile.ZipFile(wheel).namelist())
    for needed in ("halftruck/fmu/sources/slaves.py", "halftruck/fmu/sources/shim/status_shim.c",
                   "halftruck/fmu/fmi2_master.c", "halftruck/fmu/build.py",
                   "halftruck/data/example_profile.csv", "halftruck_phys/kernel.py"):
        assert needed in names, needed
    assert not any("__pycache__" in n or n.startswith(("tests/", "driver/")) for n in names)

    # "Installed": the wheel unpacked first on the path; the clone is not on it and the work
    # folder is outside it.
    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)
    work = tmp_path / "work"
    work.mkdir()
    # The machine's cache root: a warm-up of the same source tag (asserted below) that another
    # build made is reused, as on a user's machine (halftruck.fmu.build._warmed_cache).
    env = {**os.environ, "PYTHONPATH": str(site)}
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    where = subprocess.run([sys.executable, "-c", "import halftruck, halftruck_phys; "
                            "print(halftruck.__file__); print(halftruck_phys.__file__)"],
                           cwd=work, env=env, capture_output=True, text=True)
    assert where.returncode == 0, where.stderr
    assert all(line.startswith(str(site)) for line in where.stdout.split()), where.stdout

    built = subprocess.run([sys.executable, "-m", "halftruck", "build-fmu"], cwd=work, env=env,
                           capture_output=True, text=True, timeout=600)
    assert built.returncode == 0, built.stderr[-3000:]
    fmu = work / "models" / "HalfTruck.fmu"
    assert fmu.is_file()
    assert f"code tag {builder.source_hash()}" in built.stdout  # the clone's sources, exactly

    opt = subprocess.run([sys.executable, "-m", "halftruck", "optimize", "--suspension",
                          "linear", "--road", "sine", "--s", "0.15", "--population", "6",
                          "--generations", "2", "--no-refine", "--workers", "1", "--out", "o"],
                         cwd=work, env=env, capture_output=True, text=True, timeout=600)
    assert opt.returncode == 0, opt.stderr[-3000:]
    result = json.loads((work / "o" / "result.json").read_text())
    assert result["feasible"] and result["road_damage"] > 0
