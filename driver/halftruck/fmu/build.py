"""Build ``HalfTruck.fmu`` (FMI 2.0 co-simulation) with pythonfmu, from the installed package.

Everything the build needs ships in the wheel: the physics package ``halftruck_phys``, the slave
``halftruck/fmu/sources/HalfTruck.py`` and the shim ``halftruck/fmu/sources/shim/status_shim.c``;
so ``halftruck build-fmu`` works in a fresh venv without a checkout (with pythonfmu, installed as
a dependency, and a C compiler for the shim). ``build_fmu.py`` at the top of a clone is a thin
entry point to :func:`main`.

What this adds to a plain ``pythonfmu build``:

* The physics package and the slave module get content-hashed import names
  (``halftruck_phys_<hash>``, ``halftruck_slave_<hash>``). pythonfmu imports them by name and
  Python caches modules for the whole process, so two different builds loaded in one process (or
  this source tree imported by the host) would otherwise silently share the first one's code.
* ``ModelStructure/InitialUnknowns`` is written (pythonfmu omits it), so that
  ``fmpy.validation.validate_fmu`` reports no problem.
* On Linux, the status shim (``sources/shim/status_shim.c``) is compiled and becomes
  ``binaries/linux64/HalfTruck.so``; pythonfmu's own library sits beside it. It turns the
  slave's logged failures into fmi2Error. Without a C compiler the FMU is still built, with a
  warning, and reports such failures as fmi2Discard.
* ``canGetAndSetFMUstate`` is declared: the slave snapshots its whole integrator state.
* numba's on-disk cache of the kernels is compiled at build time and shipped in the FMU.
  numba (>= 0.59) keys a cache entry by the source file's content, the numba version and the
  CPU, and finds it in ``__pycache__`` beside the source: so an FMU extracted to a fresh temp
  folder on the build machine starts without the JIT compile (about 3 s here). On another CPU
  or numba version the kernels are simply compiled at first use.

Usage: ``halftruck build-fmu [--out models/HalfTruck.fmu] [--no-shim] [--if-changed]`` (or
``python build_fmu.py ...`` in a clone).
"""

from __future__ import annotations

import argparse
import hashlib
import importlib.util
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

from halftruck.fmu import DEFAULT_FMU

SOURCES = Path(__file__).resolve().parent / "sources"
#: The physics package as installed (a folder: a clone's ``fmu_src/halftruck_phys`` when the
#: project is installed editable, site-packages from a wheel).
PHYSICS = Path(importlib.util.find_spec("halftruck_phys").submodule_search_locations[0])
SLAVE = SOURCES / "HalfTruck.py"
SHIM = SOURCES / "shim" / "status_shim.c"
MODEL_IDENTIFIER = "HalfTruck"
INNER_LIBRARY = "pythonfmu-export.so"


def source_hash() -> str:
    """Hash of every file that goes into the FMU's Python code, and of this build module
    (12 hex digits); named as in a clone's ``fmu_src/`` before the move, so the tag is a
    function of the sources' content and names only."""
    h = hashlib.sha256()
    for path, name in sorted([(SLAVE, "HalfTruck.py"), (SHIM, "shim/status_shim.c"),
                              *((p, "halftruck_phys/" + p.relative_to(PHYSICS).as_posix())
                                for p in PHYSICS.rglob("*.py") if "__pycache__" not in p.parts)],
                             key=lambda item: item[1]):
        h.update(name.encode())
        h.update(path.read_bytes())
    h.update(Path(__file__).read_bytes())
    return h.hexdigest()[:12]


def up_to_date(out: Path, shim: bool) -> bool:
    """Whether ``out`` is an FMU this script built from the current sources (its physics
    package carries :func:`source_hash`) with the status shim as asked.

    A build is not byte-for-byte reproducible (pythonfmu draws a new GUID, zip entries carry
    the time), and every run's identity holds the FMU's SHA-256: rebuilding unchanged sources
    would make every checkpoint and finished run folder look foreign.
    """
    try:
        with zipfile.ZipFile(out) as z:
            names = set(z.namelist())
    except (OSError, zipfile.BadZipFile):
        return False
    package = f"resources/halftruck_phys_{source_hash()}/__init__.py"
    has_shim = f"binaries/linux64/{INNER_LIBRARY}" in names
    return package in names and has_shim == shim


def _stage(stage: Path, tag: str) -> tuple[Path, Path]:
    package = f"halftruck_phys_{tag}"
    pkg_dir = stage / package
    shutil.copytree(PHYSICS, pkg_dir, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    text = SLAVE.read_text()
    text, n = re.subn(r'^PHYSICS_PACKAGE = "halftruck_phys"$', f'PHYSICS_PACKAGE = "{package}"',
                      text, flags=re.M)
    if n != 1:
        raise RuntimeError("PHYSICS_PACKAGE line not found in HalfTruck.py")
    slave = stage / f"halftruck_slave_{tag}.py"
    slave.write_text(text)
    return slave, pkg_dir


def _slave_impl(tag: str) -> str:
    """Module name of the slave itself inside the FMU (see :func:`_slave_stub`)."""
    return f"halftruck_slave_impl_{tag}"


def _slave_stub(tag: str) -> str:
    """The file pythonfmu runs at every fmi2Instantiate: one import of the slave, so that
    what pythonfmu leaks per run of it (what it makes of each class defined there) is one
    class, not the whole slave.

    pythonfmu 0.7's findClass also releases a reference to this module's namespace that it
    never took (``Py_DECREF`` of ``PyModule_GetDict``'s borrowed result), once per
    fmi2Instantiate. The whole slave's leaked functions used to hold that namespace up; this
    file gives the reference back explicitly, 8 bytes a cycle, or the namespace would be freed
    under the module after a few cycles.
    """
    return (f'"""pythonfmu runs this file at every fmi2Instantiate; the slave is '
            f'{_slave_impl(tag)}.py (see halftruck.fmu.build._slave_stub)."""\n'
            f"from {_slave_impl(tag)} import HalfTruck  # noqa: F401\n"
            f'globals().setdefault("_pythonfmu_refs", []).append(globals())\n')


WARM_UP = """
import importlib, sys
sys.path.insert(0, sys.argv[1])
phys = importlib.import_module(sys.argv[2])
if not phys._jit.JIT_ENABLED:
    raise SystemExit(0)
for road in (1, 2, 3):
    m = phys.HalfTruckModel()
    m.set("road", road)
    m.initialize(0.0, 0.5)
    m.outputs()  # the signals before the first step (the road from road_table)
    for t in (0.25, 0.5):
        m.advance(t)
    m.outputs()  # and after a step (the road from the step's plan)
m = phys.HalfTruckModel()  # the Annex II free-decay trace and its analysis
m.update({"decay_interval": 2e-3, "y_s0": -0.01})
m.initialize(0.0, 0.5)
m.advance(0.5)
m.outputs()
"""


def _warm_jit_cache(stage: Path, package: str) -> list[Path]:
    """Compile the kernels in a clean process; return the numba cache files it wrote."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("NUMBA_CACHE_DIR", "NUMBA_DISABLE_JIT", "HALFTRUCK_DISABLE_JIT")}
    result = subprocess.run([sys.executable, "-c", WARM_UP, str(stage), package], env=env,
                            capture_output=True, text=True)
    if result.returncode != 0:
        print(f"warning: JIT warm-up failed, the FMU will compile at first use:\n"
              f"{result.stderr.strip()}", file=sys.stderr)
        return []
    cache = stage / package / "__pycache__"
    return sorted(p for p in cache.glob("*") if p.suffix in (".nbi", ".nbc"))


def _fix_model_description(xml: bytes) -> tuple[bytes, int, str]:
    """Add InitialUnknowns for every output; return the XML, error_code's value reference and
    the GUID."""
    root = ET.fromstring(xml)
    variables = root.find("ModelVariables")
    outputs_idx = []
    error_vr = None
    for i, sv in enumerate(variables.findall("ScalarVariable"), start=1):
        if sv.get("causality") == "output":
            outputs_idx.append(i)
        if sv.get("name") == "error_code":
            error_vr = int(sv.get("valueReference"))
    if error_vr is None:
        raise RuntimeError("error_code variable missing from the model description")
    structure = root.find("ModelStructure")
    for child in list(structure):
        if child.tag == "InitialUnknowns":
            structure.remove(child)
    initial = ET.SubElement(structure, "InitialUnknowns")
    for i in outputs_idx:
        ET.SubElement(initial, "Unknown", index=str(i))
    cosim = root.find("CoSimulation")
    cosim.set("canGetAndSetFMUstate", "true")
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True), error_vr, root.get("guid")


def vars_header(md_xml: bytes) -> str:
    """The shim's table of the model's variables (C): type letter, whether a host may set it
    (a parameter or an input), causality and name, indexed by value reference."""
    root = ET.fromstring(md_xml)
    table = {}
    for sv in root.find("ModelVariables").findall("ScalarVariable"):
        kind = next(child.tag for child in sv)
        causality = sv.get("causality", "local")
        table[int(sv.get("valueReference"))] = (
            {"Real": "R", "Integer": "I", "Boolean": "B", "String": "S"}.get(kind, "?"),
            int(causality in ("parameter", "input")), causality, sv.get("name"))
    n = max(table) + 1
    rows = []
    for vr in range(n):
        kind, settable, causality, name = table.get(vr, ("\\0", 0, "none", ""))
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_.]*|", name):
            raise RuntimeError(f"unexpected variable name {name!r} in the model description")
        rows.append(f"    {{'{kind}', {settable}, \"{causality}\", \"{name}\"}},")
    return ("/* Generated by halftruck.fmu.build from modelDescription.xml. */\n"
            "static const struct { char type; int settable; const char* causality; "
            "const char* name; } VARS[] = {\n" + "\n".join(rows) + "\n};\n"
            f"#define N_VARS {n}\n")


def _compile_shim(error_vr: int, guid: str, md_xml: bytes, out_so: Path) -> str | None:
    """Compile the status shim; return None on success or the reason it was skipped."""
    if not sys.platform.startswith("linux"):
        return f"status shim is built for linux only (this is {sys.platform})"
    cc = os.environ.get("CC") or (sysconfig.get_config_var("CC") or "cc").split()[0]
    if shutil.which(cc) is None:
        cc = "cc" if shutil.which("cc") else None
    if cc is None:
        return "no C compiler found (set CC)"
    import fmpy

    include = Path(fmpy.__file__).parent / "c-code"
    if not re.fullmatch(r"[0-9A-Za-z{}-]+", guid or ""):
        return f"unexpected GUID {guid!r} in the model description"
    header = out_so.parent / "halftruck_vars.h"
    header.write_text(vars_header(md_xml))
    cmd = [cc, "-shared", "-fPIC", "-O2", "-std=c99", "-Wall", "-Wextra", "-pthread",
           f"-I{include}", f"-DERROR_CODE_VR={error_vr}", f'-DINNER_LIBRARY="{INNER_LIBRARY}"',
           f'-DMODEL_GUID="{guid}"', f'-DVARS_HEADER="{header}"', str(SHIM), "-o",
           str(out_so), "-ldl", "-lm"]
    try:
        result = subprocess.run(cmd, capture_output=True, text=True)
    except OSError as exc:
        return f"compiling the status shim failed: {cc} cannot run ({exc.strerror or exc})"
    if result.returncode != 0:
        why = result.stderr.strip() or f"{cc} exited with status {result.returncode} and no message"
        return f"compiling the status shim failed: {why}"
    if result.stderr.strip():
        print(f"warning: the status shim compiled with warnings:\n{result.stderr.strip()}",
              file=sys.stderr)
    return None


def build(out: Path = DEFAULT_FMU, *, shim: bool = True, quiet: bool = False) -> Path:
    """Build the FMU at ``out`` and return its path.

    Parameters
    ----------
    out : Path
        Destination ``.fmu`` file; its folder is created.
    shim : bool
        Compile and install the status shim (Linux; needs a C compiler).
    quiet : bool
        Print nothing but warnings.
    """
    from pythonfmu import FmuBuilder

    out = Path(out).resolve()
    out.parent.mkdir(parents=True, exist_ok=True)
    tag = source_hash()
    with tempfile.TemporaryDirectory(prefix="halftruck_build_") as tmp:
        tmp = Path(tmp)
        stage = tmp / "stage"
        stage.mkdir()
        slave, pkg_dir = _stage(stage, tag)
        raw = tmp / "raw.fmu"
        sys.path.insert(0, str(stage))
        loaded = set(sys.modules)
        try:
            FmuBuilder.build_FMU(slave, dest=raw, project_files=[pkg_dir])
        finally:
            sys.path.remove(str(stage))
            # Forget the staged modules the builder imported, and only those: an FMU of the
            # same sources already running in this process keeps its own.
            for name in [m for m in sys.modules if m not in loaded and (
                    m.endswith(tag) or m.startswith(f"halftruck_phys_{tag}."))]:
                del sys.modules[name]
        jit_files = _warm_jit_cache(stage, pkg_dir.name)
        with zipfile.ZipFile(raw) as zin:
            md, error_vr, guid = _fix_model_description(zin.read("modelDescription.xml"))
            shim_so = tmp / "shim.so"
            reason = (_compile_shim(error_vr, guid, md, shim_so) if shim
                      else "disabled by --no-shim")
            tmp_out = out.with_suffix(".fmu.part")
            with zipfile.ZipFile(tmp_out, "w", zipfile.ZIP_DEFLATED) as zout:
                for item in zin.infolist():
                    name = item.filename
                    if name == "modelDescription.xml":
                        zout.writestr(name, md)
                    elif name == f"resources/{slave.name}":
                        # pythonfmu compiles and runs the slave module's file again at every
                        # fmi2Instantiate, leaking what it makes of each class there (~34 KB
                        # a cycle for the whole slave); the file it runs only imports it.
                        zout.writestr(name, _slave_stub(tag))
                        zout.writestr(f"resources/{_slave_impl(tag)}.py", zin.read(name))
                    elif name == f"binaries/linux64/{MODEL_IDENTIFIER}.so" and reason is None:
                        zout.writestr(f"binaries/linux64/{INNER_LIBRARY}", zin.read(name))
                        zout.write(shim_so, name)
                    else:
                        zout.writestr(item, zin.read(name))
                for f in jit_files:
                    zout.write(f, f"resources/{pkg_dir.name}/__pycache__/{f.name}")
        os.replace(tmp_out, out)
    if reason is not None:
        print(f"warning: {reason}; failures will be reported as fmi2Discard, not fmi2Error",
              file=sys.stderr)
    if not quiet:
        print(f"wrote {out} (code tag {tag}{', status shim' if reason is None else ''})")
    return out


def build_if_changed(out: Path = DEFAULT_FMU, *, shim: bool = True,
                     if_changed: bool = False) -> str:
    """Build the FMU at ``out`` unless ``if_changed`` and it is :func:`up_to_date`; return the
    line to print."""
    if if_changed and up_to_date(out, shim=shim):
        return f"{out} is up to date (code tag {source_hash()}); kept"
    built = build(out, shim=shim, quiet=True)
    with zipfile.ZipFile(built) as z:
        has_shim = f"binaries/linux64/{INNER_LIBRARY}" in z.namelist()
    return f"wrote {built} (code tag {source_hash()}{', status shim' if has_shim else ''})"


def add_build_flags(parser) -> None:
    """``--out``, ``--no-shim``, ``--if-changed``: the build's flags, for :func:`main` and
    ``halftruck build-fmu``."""
    parser.add_argument("--out", type=Path, default=DEFAULT_FMU,
                        help=f"destination .fmu (default: {DEFAULT_FMU})")
    parser.add_argument("--no-shim", action="store_true",
                        help="do not compile the fmi2Error status shim")
    parser.add_argument("--if-changed", action="store_true",
                        help="keep an existing FMU built from the same sources (its SHA-256, "
                        "part of every run's identity, then stays the same)")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Build the HalfTruck FMI 2.0 co-simulation FMU.")
    add_build_flags(parser)
    args = parser.parse_args(argv)
    print(build_if_changed(args.out, shim=not args.no_shim, if_changed=args.if_changed))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
