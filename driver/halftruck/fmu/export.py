"""``halftruck export``: the FMU for another machine, with what that machine needs to know.

:func:`export` builds the FMU from this source tree into a folder, beside it a ``HOSTING.md``
(what a host needs, how to check it, every failure message with its fix) and the host check
(``check_host.py`` and ``fmi2_master.c``, standard library and plain C only), so that the target
machine can be checked before the FMU is wired into a tool.
"""

from __future__ import annotations

import hashlib
import sys
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree as ET

from halftruck.fmu import build as builder
from halftruck.fmu import host_check

@dataclass(frozen=True)
class Failure:
    """One way a host can fail to run the FMU: what is seen, and what fixes it."""

    situation: str
    message: str  # a fragment of the exact message the FMU logs (tests check it is real)
    fix: str


#: The failures a host can meet, with the FMU's own words. The integration tests provoke each
#: one that can be provoked here and check that the FMU's message contains ``message``.
FAILURES = (
    Failure("no Python on the machine, or none on PATH",
            "no Python found: this process has no libpython, HALFTRUCK_PYTHON and "
            "HALFTRUCK_LIBPYTHON are unset and there is no python3 on PATH",
            "install Python 3.10+ (with its shared library), or set HALFTRUCK_PYTHON="
            "/path/to/python3"),
    Failure("a python3 without its shared library (static build, or Debian/Ubuntu without "
            "the libpython3.X package)",
            "but its shared library libpython",
            "`apt-get install libpython3.X` (Debian/Ubuntu), or HALFTRUCK_LIBPYTHON=/path/to/"
            "libpython3.X.so.1.0, or HALFTRUCK_PYTHON naming a Python built with --enable-shared"),
    Failure("HALFTRUCK_PYTHON set to something that is not a program",
            "is not an executable file",
            "point HALFTRUCK_PYTHON at a python3 executable"),
    Failure("HALFTRUCK_LIBPYTHON and the python3 found are different versions",
            "they must be the same Python",
            "set HALFTRUCK_PYTHON to the python of that library's version (or unset "
            "HALFTRUCK_LIBPYTHON)"),
    Failure("the resource URI names a folder that is not there",
            "does not exist",
            "pass the URI of the extracted FMU's resources folder (any RFC 8089 form works)"),
    Failure("the resource URI names another machine",
            "names a remote host",
            "extract the FMU locally; only file:///p, file:/p and file://localhost/p load"),
    Failure("modelDescription.xml and binary from different builds",
            "does not match this binary's",
            "re-extract the FMU from one .fmu file"),
    Failure("a parameter out of its range (fmi2Error at the fmi2Set* call)",
            "is outside the allowed range",
            "set a value inside the range the message gives, then fmi2Reset (or free) the "
            "instance"),
)

#: What hosts saw before the shim; they mean the binary lacks it (built without a C compiler).
OLD_SYMPTOMS = (
    ("`cannot load .../pythonfmu-export.so: undefined symbol: _Py_NoneStruct`, "
     "fmi2Instantiate returns NULL", "no libpython in the process"),
    ("`free(): corrupted unsorted chunks` or `corrupted double-linked list`, SIGABRT (status "
     "134) at exit or after free + re-instantiate", "pythonfmu's PyState used after its "
     "destructor"),
    ("SIGSEGV in fmi2Instantiate with `file:/p` or `file://localhost/p` URIs, or folder names "
     "with `+`, `#` or non-ASCII characters", "pythonfmu decodes only `%20`"),
)


def fmu_facts(fmu: Path) -> dict:
    """Size, hash, GUID and binaries of a built FMU, for HOSTING.md."""
    data = Path(fmu).read_bytes()
    with zipfile.ZipFile(fmu) as z:
        names = z.namelist()
        guid = ET.fromstring(z.read("modelDescription.xml")).get("guid")
        shim = "binaries/linux64/pythonfmu-export.so" in names
        jit = sorted(n for n in names if n.endswith(".nbi"))
    return {"size_bytes": len(data), "sha256": hashlib.sha256(data).hexdigest(), "guid": guid,
            "binaries": sorted({n.split("/")[1] for n in names if n.startswith("binaries/")}),
            "shim": shim, "jit_cache_files": len(jit),
            "build_python": ".".join(map(str, sys.version_info[:2]))}


def hosting_text(facts: dict, checks: list[dict] | None = None) -> str:
    """The HOSTING.md of an exported FMU; ``checks``: :func:`host_check.check_host` results
    on the build machine, quoted as measured."""
    size_kib = facts["size_bytes"] / 1024
    lines = [
        "# Hosting HalfTruck.fmu",
        "",
        f"`HalfTruck.fmu`: FMI 2.0 co-simulation, {size_kib:.0f} KiB, sha256 "
        f"`{facts['sha256'][:16]}...`, GUID `{facts['guid']}`, binaries "
        f"{', '.join(facts['binaries'])}.",
        "",
        "## What the target machine needs",
        "",
        "- **Linux x86-64** (`binaries/linux64`). The `win64` binary is pythonfmu's own, without "
        "this project's shim: untested, it needs the host process to provide Python and "
        "reports failures as fmi2Discard." if "win64" in facts["binaries"] else
        "- **Linux x86-64** (`binaries/linux64`).",
        "- **A Python 3, 3.10 or newer, with its shared library** (`libpython3.X.so.1.0`). No "
        "packages: without numpy the physics runs as plain Python (same numbers, slower). In a Python host (fmpy, libcosimpy, a Jupyter kernel) the "
        "FMU runs in that interpreter. In any other host (a C or C++ master, FMI Library tools, "
        "OMSimulator, Simulink) the FMU finds a Python itself: `HALFTRUCK_PYTHON` if set, "
        "else `python3` on `PATH`, and loads its shared library (or `HALFTRUCK_LIBPYTHON`).",
        "- **Optional: numpy and numba** in that Python (e.g. put a venv's `bin` first on "
        "`PATH`, or set `HALFTRUCK_PYTHON=/venv/bin/python`): the kernels are then compiled. "
        + (f"The FMU ships numba's cache ({facts['jit_cache_files']} kernels) for the build "
           f"machine's CPU and Python {facts['build_python']}; elsewhere they compile at first "
           "use." if facts["jit_cache_files"] else ""),
        "- A writable extraction folder, any name (spaces, `+`, `#`, non-ASCII are fine); "
        "any FMI 2.0 resource URI form (`file:///p`, `file:/p`, `file://localhost/p`, "
        "percent-encoded).",
        "",
        "## Checking a machine",
        "",
        "```bash",
        "python3 check_host.py HalfTruck.fmu   # standard library only",
        "```",
        "",
        "runs a 10-s simulation in a C host (it compiles `fmi2_master.c` with `cc`), once in the "
        "current environment and once with only `PATH=/usr/bin:/bin`, and in a Python host "
        "without packages (`python3 -I -S`), and prints for each whether it ran, its time, the "
        "physics backend used and the road damage, which must agree. Without `cc`, compile the "
        "master elsewhere (`cc -O2 -o fmi2_master fmi2_master.c -ldl`); its commands are "
        "described at the top of `fmi2_master.c`. With the project installed, "
        "`halftruck check-host HalfTruck.fmu` does the same.",
        "",
    ]
    if checks:
        lines += ["On the machine that built this FMU, the check gave:", "", "```",
                  host_check.format_report(checks), "```", ""]
    lines += [
        "Messages reach the host's logger when it instantiates with `loggingOn = true`; "
        "otherwise errors and warnings are written to stderr, prefixed `HalfTruck.fmu`.",
        "",
        "## Failures and their fixes",
        "",
        "| situation | the FMU says (fragment) | fix |",
        "|---|---|---|",
    ]
    for f in FAILURES:
        lines.append(f"| {f.situation} | `{f.message}` | {f.fix} |")
    lines += [
        "",
        "Symptoms of a binary built **without** the shim (no C compiler when it was built); "
        "this build's shim cures each. Rebuild with `cc` present:",
        "",
        "| symptom | cause |",
        "|---|---|",
    ]
    for symptom, cause in OLD_SYMPTOMS:
        lines.append(f"| {symptom} | {cause} |")
    lines.append("")
    return "\n".join(lines)


def export(out_dir: Path) -> dict:
    """Build the FMU into ``out_dir`` and check it in this machine's hosts; return its facts
    and the checks' results (``checks``). HOSTING.md and the host check's files are
    :func:`halftruck.reports.hosting.write_hosting`'s to write."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    fmu = builder.build(out_dir / "HalfTruck.fmu", quiet=True)
    facts = fmu_facts(fmu)
    if not facts["shim"]:
        raise RuntimeError("the FMU was built without its linux64 shim (no C compiler?): it "
                           "would not run in non-Python hosts; install cc and export again")
    checks = host_check.check_host(fmu)
    return {**facts, "checks": checks}
