"""Docs stay true to the code: the FMU variable table matches the parameter table."""

from pathlib import Path

from halftruck_phys import OUTPUTS
from halftruck_phys.parameters import PARAMETERS

DOC = (Path(__file__).resolve().parents[1] / "docs" / "fmu.md").read_text()


def test_every_parameter_is_documented_with_unit_default_and_range():
    for p in PARAMETERS:
        default = f"{p.default:.10g}" if isinstance(p.default, float) else str(p.default)
        row = f"| `{p.name}` | parameter | {p.kind} | {p.unit or '-'} | {default} | {p.allowed()} |"
        assert row in DOC, row


def test_every_output_is_documented_with_unit():
    for name, (unit, _) in OUTPUTS.items():
        assert f"| `{name}` | output | real | {unit} |" in DOC, name
