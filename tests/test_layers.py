"""The package's shape: imports point down the layers and close no circle (import-linter's
contracts in pyproject.toml), and the command line's start loads no heavy library."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ("matplotlib", "scipy", "pymoo", "SALib", "dask", "distributed", "numba", "fmpy",
         "pygad")


def test_the_import_contracts_hold():
    exe = shutil.which("lint-imports", path=str(Path(sys.executable).parent)) or "lint-imports"
    out = subprocess.run([exe, "--config", str(ROOT / "pyproject.toml")], cwd=ROOT,
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stdout[-4000:] + out.stderr[-2000:]
    assert "2 kept, 0 broken" in out.stdout


def test_a_contract_breach_is_caught(tmp_path):
    # The check can fail: a records module that imports the CLI breaks the layers contract.
    bad = ROOT / "driver" / "halftruck" / "records" / "_breach_probe.py"
    bad.write_text("import halftruck.cli\n")
    try:
        exe = shutil.which("lint-imports", path=str(Path(sys.executable).parent))
        out = subprocess.run([exe, "--config", str(ROOT / "pyproject.toml"), "--no-cache"],
                             cwd=ROOT, capture_output=True, text=True)
    finally:
        bad.unlink()
    assert out.returncode != 0
    assert "halftruck.records is not allowed to import halftruck.cli" in out.stdout


def _loaded_after(argv: list[str]) -> list[str]:
    code = ("import sys\nfrom halftruck.cli import main\ntry:\n    main(sys.argv[1:])\n"
            "except SystemExit:\n    pass\n"
            f"print('LOADED:' + ','.join(m for m in {HEAVY!r} if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True,
                         env={**os.environ, "COLUMNS": "100"})
    assert out.returncode == 0, out.stderr
    line = out.stdout.strip().splitlines()[-1]
    assert line.startswith("LOADED:"), out.stdout[-500:]
    return [m for m in line[len("LOADED:"):].split(",") if m]


def test_help_and_argument_errors_load_no_heavy_library():
    for argv in (["--help"], ["optimize", "--help"], ["sensitivity", "--help"],
                 ["optimize", "--suspension", "bogus"], ["sweep", "--s", "x", "--out", "o"]):
        assert _loaded_after(argv) == [], argv
