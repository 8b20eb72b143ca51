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
    text = hosting_text(facts, facts["checks"])
    if facts.get("ssp"):
        from halftruck.cosim.export import format_ssp_report

        text += ("\n## The co-simulated system (HalfTruck.ssp)\n\n"
                 "`HalfTruck.ssp` (SSP 1.0) holds HalfTruck.fmu with `road = 6`, driven by "
                 "Road.fmu" + (" and Controller.fmu" if "Controller" in facts["ssp"]["elements"]
                               else "")
                 + ", with one parameter set per element. Run it with `halftruck cosim "
                 "HalfTruck.ssp --out DIR` (the project's Python master), libcosim "
                 "(`libcosimpy.CosimExecution.from_ssp_file`) or any SSP host that applies "
                 "every element's parameter binding. On the machine that built it (each host "
                 "against HalfTruck.fmu alone on its internal road):\n\n```\n"
                 + format_ssp_report(facts["ssp"]) + "\n```\n")
    atomic_write(out_dir / "HOSTING.md", text)
    atomic_write(out_dir / "check_host.py", Path(host_check.__file__).read_bytes())
    atomic_write(out_dir / "fmi2_master.c", Path(host_check.MASTER_SOURCE).read_bytes())
