"""Docs stay true to the code: the FMU variable tables match the parameter, input and output
tables."""

from pathlib import Path

from halftruck_phys import INPUTS, OUTPUTS
from halftruck_phys.components import CONTROLLER_INPUTS, CONTROLLER_OUTPUTS, ROAD_OUTPUTS
from halftruck_phys.interfaces import interfaces
from halftruck_phys.parameters import PARAM_BY_NAME, PARAMETERS

DOC = (Path(__file__).resolve().parents[1] / "docs" / "fmu.md").read_text()


def _section(title: str) -> str:
    """The part of docs/fmu.md under the heading ``title`` (to the next heading of its level)."""
    start = DOC.index(title)
    level = title.split(" ")[0]
    rest = DOC[start + len(title):]
    ends = [i for i in (rest.find(f"\n{level} "),) if i >= 0]
    return rest[:ends[0]] if ends else rest


def test_every_parameter_is_documented_with_unit_default_and_range():
    for p in PARAMETERS:
        default = f"{p.default:.10g}" if isinstance(p.default, float) else (str(p.default) or "(empty)")
        row = f"| `{p.name}` | parameter | {p.kind} | {p.unit or '-'} | {default} | {p.allowed()} |"
        assert row in DOC, row


def test_every_output_and_input_is_documented_with_unit():
    for name, (unit, _) in OUTPUTS.items():
        assert f"| `{name}` | output | real | {unit} |" in DOC, name
    for name, (unit, _, start) in INPUTS.items():
        assert f"| `{name}` | input | real | {unit} | {start:.10g} |" in DOC, name


def test_the_road_and_controller_fmus_variables_are_documented_in_their_sections():
    road = _section("### Road.fmu")
    controller = _section("### Controller.fmu")
    for name in interfaces()["Road"].variables:
        if name.causality == "parameter":
            assert f"| `{name.name}` | parameter |" in road, name.name
    for name, (unit, _) in ROAD_OUTPUTS.items():
        assert f"| `{name}` | output | real | {unit} |" in road, name
    for name in ("G_sky_f", "G_sky_r", "G_gnd_f", "G_gnd_r", "c_min", "c_max"):
        assert f"| `{name}` | parameter | real | {PARAM_BY_NAME[name].unit} |" in controller
    for name, (unit, _, start) in CONTROLLER_INPUTS.items():
        assert f"| `{name}` | input | real | {unit} | {start:.10g} |" in controller, name
    for name, (unit, _) in CONTROLLER_OUTPUTS.items():
        assert f"| `{name}` | output | real | {unit} |" in controller, name


def test_pyproject_license_is_an_spdx_string():
    # the old `license = { text = ... }` table makes setuptools warn on every install
    import tomllib

    data = tomllib.loads((Path(__file__).resolve().parents[1] / "pyproject.toml").read_text())
    assert data["project"]["license"] == "MIT"


def test_importing_the_driver_leaves_the_matplotlib_backend_alone():
    import os
    import subprocess
    import sys

    code = ("import matplotlib, halftruck.studies.validate, halftruck.reports.plots, halftruck.reports.sweep_report, "
            "halftruck.records.simulation; print(matplotlib.get_backend())")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={**os.environ, "MPLBACKEND": "svg"})
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "svg"


def test_an_interrupted_verify_does_not_claim_a_checkpoint(monkeypatch, tmp_path, capsys):
    import halftruck.cli as cli
    import halftruck.cli.optimization as commands

    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(commands, "cmd_verify", interrupted)
    assert cli.main(["verify", str(tmp_path)]) == 130
    err = capsys.readouterr().err
    assert "keeps no checkpoint" in err and "resume" not in err


def test_objectives_and_default_ranges_are_documented_as_the_code_has_them():
    from halftruck.optim.objectives import OBJECTIVES
    from halftruck.optim.nsga import ParetoSettings
    from halftruck.studies.sensitivity import DEFAULT_RANGES

    doc = (Path(__file__).resolve().parents[1] / "docs" / "optimization.md").read_text()
    for name, o in OBJECTIVES.items():
        row = f"| `{name}` |"
        assert row in doc, name
        line = next(line for line in doc.splitlines() if line.startswith(row))
        assert f"| {o.unit} | {'log10' if o.log else 'as is'} |" in line, line
    for name in DEFAULT_RANGES:
        assert f"`{name}`" in doc, name
    s = ParetoSettings()
    assert f"population {s.population}, at most {s.generations} generations" in doc


def test_every_halftruck_command_in_the_scaling_doc_parses():
    import shlex

    from halftruck.cli import build_parser

    doc = (Path(__file__).resolve().parents[1] / "docs" / "scale.md").read_text()
    commands = [line.split("#")[0].strip() for line in doc.splitlines()
                if line.strip().startswith("halftruck ")]
    assert len(commands) >= 3
    for cmd in commands:
        args = build_parser().parse_args(shlex.split(cmd.replace("$SCRATCH", "/scratch"))[1:])
        assert args.command == "sweep"
        assert args.scheduler or args.executor == "dask"


def test_every_halftruck_command_in_the_readme_and_the_usage_doc_parses():
    """The landing page's and the usage guide's command lines are ones the CLI takes (a flag
    renamed in the code and left in the docs fails here)."""
    import shlex

    from halftruck.cli import build_parser

    root = Path(__file__).resolve().parents[1]
    commands = []
    for name in ("README.md", "docs/usage.md"):
        for line in (root / name).read_text().splitlines():
            line = line.split("  #")[0].strip()
            if line.startswith("halftruck "):
                commands.append(line)
    assert len(commands) >= 25
    for cmd in commands:
        args = build_parser().parse_args(shlex.split(cmd)[1:])
        assert args.command == shlex.split(cmd)[1], cmd


def test_the_vehicle_fmus_outputs_are_documented_with_their_units():
    from halftruck_phys.vehicle_fmu import AXLE_OUTPUTS, SEAT_OUTPUTS

    section = _section("## The vehicles' FMUs")
    for stem, (unit, _) in AXLE_OUTPUTS.items():
        assert f"| `{stem}_<axle>` | output | real | {unit} |" in section, stem
    for name, (unit, _) in SEAT_OUTPUTS.items():
        assert f"`{name}`" in section and f"| output | real | {unit} |" in section, name
