"""The SSP file in the project's C master (``fmi2_cosim_master.c``): no Python in the master.

:func:`run_system` writes the master's plan (one tab-separated directive per line, see the C
file's header) from a :class:`~halftruck.cosim.system.System` and its FMUs, compiles the master
with ``cc`` once per process, and reads the truck's indices it prints. The FMUs find their
Python as in any C host (``HALFTRUCK_PYTHON``, else ``python3`` on PATH); by default this
process's own interpreter is named, so that the physics runs on the same backend.
"""

from __future__ import annotations

import atexit
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from xml.etree import ElementTree as ET

from halftruck_phys.model import INDEX_NAMES

from halftruck.cosim.master import CosimError, CosimResult, CosimSettings
from halftruck.cosim.system import TRUCK, System, stepping_order
from halftruck.fmu.host_check import binary_path, extract, read_description, resource_uri

SOURCE = Path(__file__).resolve().parent / "fmi2_cosim_master.c"
_compiled: dict = {}
_TYPE = {"Real": "r", "Integer": "i", "Boolean": "b", "String": "s"}


def compile_master(folder: Path | None = None) -> Path:
    """The compiled master (once per process, in a temporary folder unless ``folder``)."""
    key = str(folder)
    if key in _compiled and _compiled[key].exists():
        return _compiled[key]
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if not cc:
        raise CosimError("no C compiler (cc) on PATH for the C co-simulation master")
    if folder is None:
        # Kept for the process's later runs, removed when it exits.
        folder = Path(tempfile.mkdtemp(prefix="halftruck_cmaster_"))
        atexit.register(shutil.rmtree, folder, True)
    folder = Path(folder)
    exe = folder / "fmi2_cosim_master"
    proc = subprocess.run([cc, "-O2", "-std=c99", "-o", str(exe), str(SOURCE), "-ldl", "-lm"],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        raise CosimError(f"compiling fmi2_cosim_master.c failed: {proc.stderr.strip()}")
    _compiled[key] = exe
    return exe


def _value(kind: str, value) -> str:
    if kind == "Boolean":
        return "true" if value else "false"
    if kind == "Real":
        return repr(float(value))
    text = str(int(value)) if kind == "Integer" else str(value)
    if "\t" in text or "\n" in text:
        raise CosimError(f"a parameter value holds a tab or a newline: {text!r}")
    return text


def plan_text(system: System, unzipped: dict, settings: CosimSettings) -> str:
    """The master's plan for ``system`` with its FMUs extracted at ``unzipped``."""
    lines = []
    described = {}
    for name in system.elements:
        folder = unzipped[name]
        md = read_description(folder)
        described[name] = md
        cosim = ET.parse(str(Path(folder) / "modelDescription.xml")).getroot().find("CoSimulation")
        interpolates = int(cosim.get("canInterpolateInputs", "false") == "true")
        order = int(cosim.get("maxOutputDerivativeOrder", "0"))
        lines.append("\t".join(["fmu", name, str(binary_path(folder, md)),
                                resource_uri(folder), md["guid"], str(interpolates), str(order)]))
    for name in system.elements:
        for pname, value in system.parameters[name].items():
            kind, vr = described[name]["variables"][pname]
            lines.append("\t".join(["param", name, _TYPE[kind], str(vr), _value(kind, value)]))
    for c in system.connections:
        lines.append("\t".join(["connect", c.start_element,
                                str(described[c.start_element]["variables"][c.start_connector][1]),
                                c.end_element,
                                str(described[c.end_element]["variables"][c.end_connector][1])]))
    order = stepping_order(system, settings.method)
    lines += ["method\t" + settings.method, "order\t" + "\t".join(order),
              f"step\t{settings.step!r}", f"stop\t{settings.stop!r}",
              f"derivatives\t{int(settings.derivatives)}",
              "result\tHalfTruck\t" + " ".join(str(described[TRUCK]["variables"][n][1])
                                              for n in INDEX_NAMES)]
    return "\n".join(lines) + "\n"


def run_system(system: System, fmus: dict, settings: CosimSettings, *,
               python: str | None = None, timeout: float = 3600.0) -> CosimResult:
    """Co-simulate ``system`` in the C master; return the truck's indices at the stop time."""
    settings.check()
    exe = compile_master()
    with tempfile.TemporaryDirectory(prefix="halftruck_cmaster_run_") as tmp:
        unzipped = {name: extract(Path(fmus[name]), Path(tmp) / name) for name in system.elements}
        plan = Path(tmp) / "plan.txt"
        plan.write_text(plan_text(system, unzipped, settings))
        env = dict(os.environ)
        env.setdefault("HALFTRUCK_PYTHON", python or sys.executable)
        proc = subprocess.run([str(exe), str(plan)], capture_output=True, text=True, env=env,
                              timeout=timeout)
    results = [line for line in proc.stdout.splitlines() if line.startswith("result ")]
    if proc.returncode != 0 or not results:
        why = (proc.stdout.strip().splitlines() or [""])[-1]
        raise CosimError(f"the C master failed (exit status {proc.returncode}): "
                         f"{why or proc.stderr.strip()[-500:] or 'no reason given'}")
    values = [float(v) for v in results[-1].split()[1:]]
    return CosimResult(None, {}, dict(zip(INDEX_NAMES, values)), "c", dict(vars(settings)))
