"""``halftruck export --ssp``: the co-simulated truck as one SSP file, checked in each host.

:func:`export_ssp` builds the three FMUs from this source tree, writes ``HalfTruck.ssp`` for
the study's Table 4 set-up on the chosen road (with the controller when given), checks it
against the SSP 1.0 schemas and runs it in the Python master, the C master and libcosim
beside HalfTruck.fmu alone on its internal road: each host's coupling error is in the result.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from halftruck.cosim import hosts
from halftruck.cosim.master import CosimError, CosimSettings
from halftruck.cosim.ssp import validate, write_ssp
from halftruck.cosim.system import System
from halftruck.fmu import build as builder

SSP_NAME = "HalfTruck.ssp"
#: The communication step [s] each host runs the exported system with.
SSP_STEP = 1e-3


def export_ssp(out_dir: Path, system: System, stop: float, step: float = SSP_STEP,
               check: bool = True) -> dict:
    """Write ``out_dir/HalfTruck.ssp`` of ``system``; return its path, schema problems and,
    with ``check``, each host's indices and coupling error (``hosts``)."""
    out_dir = Path(out_dir)
    with tempfile.TemporaryDirectory(prefix="halftruck_ssp_build_") as tmp:
        fmus = builder.build_components({n: Path(tmp) / f"{n}.fmu" for n in system.elements},
                                        quiet=True)
        ssp = write_ssp(system, fmus, out_dir / SSP_NAME, stop)
        problems = validate(ssp)
        facts = {"ssp": str(ssp), "schema_problems": problems, "stop": stop, "step": step,
                 "elements": system.elements, "hosts": []}
        if not check:
            return facts
        reference = hosts.internal_reference(system, fmus["HalfTruck"], stop)
        facts["internal"] = reference
        settings = CosimSettings(stop=stop, step=step)
        for host in hosts.HOSTS:
            row = {"host": host}
            try:
                result = hosts.run_ssp_in_host(host, ssp, settings)
                row.update(ok=True, indices=result.indices,
                           coupling_error=hosts.coupling_error(result.indices, reference))
            except CosimError as exc:
                row.update(ok=False, detail=str(exc))
            facts["hosts"].append(row)
    return facts


def format_ssp_report(facts: dict) -> str:
    """Lines for the terminal: the schema check and each host's run against the truck alone."""
    lines = [f"{facts['ssp']}: SSP 1.0 schema "
             + ("ok" if not facts["schema_problems"] else
                f"{len(facts['schema_problems'])} problem(s): {facts['schema_problems'][0]}")]
    for row in facts["hosts"]:
        if row["ok"]:
            worst = max(row["coupling_error"].items(), key=lambda kv: abs(kv[1]))
            lines.append(f"  {row['host']:9s} ok: road damage {row['indices']['road_damage']:.4e} "
                         f"N^4, largest coupling error {worst[1] * 100:+.3f} % ({worst[0]}) "
                         f"against HalfTruck.fmu alone, {facts['step'] * 1e3:g} ms steps")
        else:
            lines.append(f"  {row['host']:9s} FAILED: {row['detail']}")
    return "\n".join(lines)
