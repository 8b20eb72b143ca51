"""What ``halftruck export`` writes beside the FMU: ``HOSTING.md`` (what a host needs, this
machine's checks, every failure message with its fix) and the host check itself."""

from __future__ import annotations

from pathlib import Path

from halftruck.fmu import host_check
from halftruck.fmu.export import hosting_text
from halftruck.storage.files import atomic_write


def write_hosting(out_dir: Path, facts: dict) -> None:
    """HOSTING.md of an :func:`~halftruck.fmu.export.export`'s facts, with ``check_host.py``
    and ``fmi2_master.c`` for the target machine."""
    atomic_write(out_dir / "HOSTING.md", hosting_text(facts, facts["checks"]))
    atomic_write(out_dir / "check_host.py", Path(host_check.__file__).read_bytes())
    atomic_write(out_dir / "fmi2_master.c", Path(host_check.MASTER_SOURCE).read_bytes())
