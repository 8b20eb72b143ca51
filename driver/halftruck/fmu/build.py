"""Build ``HalfTruck.fmu``, ``Road.fmu``, ``Controller.fmu`` and the catalogue vehicles'
``Rigid2.fmu``, ``Rigid3.fmu``, ``Artic5.fmu`` (FMI 2.0 co-simulation) with pythonfmu, from the
installed package.

Everything the build needs ships in the wheel: the physics package ``halftruck_phys``, the
slaves ``halftruck/fmu/sources/slaves.py`` and the shim ``halftruck/fmu/sources/shim/status_shim.c``;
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
* Units: every Real variable gets its ``unit`` (and ``V`` its ``displayUnit`` km/h), declared in
  ``UnitDefinitions`` with SI base units, from :mod:`halftruck_phys.interfaces` (pythonfmu 0.7's
  ``Real`` takes no unit).
* Input and output derivatives: with the shim, ``canInterpolateInputs`` (the truck: its road
  inputs) and ``maxOutputDerivativeOrder = 1`` (the road) are declared, because the shim takes
  ``fmi2SetRealInputDerivatives`` / ``fmi2GetRealOutputDerivatives`` to the slave; without it
  both stay false / 0 (pythonfmu's own calls only return fmi2Error).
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

Usage: ``halftruck build-fmu [--out models/HalfTruck.fmu] [--component NAME|all] [--no-shim]
[--if-changed]`` (or ``python build_fmu.py ...`` in a clone).
"""

from __future__ import annotations

import argparse
import hashlib
import importlib.util
import json
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import uuid
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

from halftruck.core.errors import HalftruckError
from halftruck.fmu import DEFAULT_FMU

SOURCES = Path(__file__).resolve().parent / "sources"
#: The physics package as installed (a folder: a clone's ``fmu_src/halftruck_phys`` when the
#: project is installed editable, site-packages from a wheel).
PHYSICS = Path(importlib.util.find_spec("halftruck_phys").submodule_search_locations[0])
SLAVE = SOURCES / "slaves.py"
SHIM = SOURCES / "shim" / "status_shim.c"
#: The FMUs this build makes (model identifiers, the classes of ``slaves.py``); the first is
#: the truck, then its road and its controller, then the catalogue vehicles'
#: (:mod:`halftruck_phys.vehicle_fmu`).
COMPONENTS = ("HalfTruck", "Road", "Controller", "Rigid2", "Rigid3", "Artic5")
MODEL_IDENTIFIER = COMPONENTS[0]
INNER_LIBRARY = "pythonfmu-export.so"


class FmuDestinationError(HalftruckError, ValueError):
    """A build destination that is not a new file nor an FMU this tool wrote; the message
    names it and why (nothing was written)."""


def fmu_destination(out: Path) -> Path:
    """The truck's FMU path of ``--out``: ``out`` itself when it names a ``.fmu`` file,
    ``out/HalfTruck.fmu`` when it is an existing folder.

    Raises
    ------
    FmuDestinationError
        For another name (an FMU's file name ends in ``.fmu``).
    """
    out = Path(out)
    if out.is_dir():
        return out / f"{MODEL_IDENTIFIER}.fmu"
    if out.suffix.lower() != ".fmu":
        raise FmuDestinationError(f"--out {out}: an FMU's file name ends in .fmu; name the "
                                  f"file {out.name}.fmu, or an existing folder to build "
                                  f"{MODEL_IDENTIFIER}.fmu in")
    return out


def is_own_fmu(path: Path, component: str) -> bool:
    """Whether the regular file ``path`` is an FMU this tool built of ``component`` (a zip
    whose model description names it and which ships the slave stub of some source tag)."""
    try:
        with zipfile.ZipFile(path) as z:
            names = z.namelist()
            if "modelDescription.xml" not in names:
                return False
            head = z.read("modelDescription.xml")[:4096].decode("utf-8", "replace")
    except (OSError, zipfile.BadZipFile, RuntimeError, ValueError):
        return False
    stub = f"resources/halftruck_slave_{component.lower()}_"
    return (f'modelName="{component}"' in head
            and any(n.startswith(stub) and n.endswith(".py") for n in names))


def check_replaceable(path: Path, component: str) -> None:
    """Refuse to write ``component``'s FMU at ``path`` unless nothing is there, or an FMU of
    ``component`` this tool built (a device, a link, a folder or a user's file is never
    replaced).

    Raises
    ------
    FmuDestinationError
    """
    import stat

    path = Path(path)
    try:
        info = path.lstat()
    except FileNotFoundError:
        return
    except OSError as exc:
        raise FmuDestinationError(f"{path}: cannot be checked ({exc.strerror or exc})") from None
    if stat.S_ISLNK(info.st_mode):
        raise FmuDestinationError(f"{path} is a symbolic link; it is not replaced (name the "
                                  f"file itself, or another path)")
    if stat.S_ISDIR(info.st_mode):
        raise FmuDestinationError(f"{path} is a folder; it is not replaced")
    if not stat.S_ISREG(info.st_mode):
        raise FmuDestinationError(f"{path} is not a regular file (a device, FIFO or socket); "
                                  f"it is not replaced")
    if not is_own_fmu(path, component):
        raise FmuDestinationError(f"{path} exists and is not a {component}.fmu this tool "
                                  f"built; it is not replaced (move it away, or choose another "
                                  f"path)")


def component_path(out: Path, component: str) -> Path:
    """Where ``component``'s FMU goes when the truck's goes to ``out``: beside it, named
    after its model identifier (the truck's is ``out`` itself)."""
    out = Path(out)
    return out if component == MODEL_IDENTIFIER else out.with_name(f"{component}.fmu")


def source_hash() -> str:
    """Hash of every file that goes into the FMU's Python code, and of this build module
    (12 hex digits); named as in a clone's ``fmu_src/`` before the move, so the tag is a
    function of the sources' content and names only."""
    h = hashlib.sha256()
    for path, name in sorted([(SLAVE, "slaves.py"), (SHIM, "shim/status_shim.c"),
                              *((p, "halftruck_phys/" + p.relative_to(PHYSICS).as_posix())
                                for pattern in ("*.py", "*.toml")  # code and vehicle data
                                for p in PHYSICS.rglob(pattern) if "__pycache__" not in p.parts)],
                             key=lambda item: item[1]):
        h.update(name.encode())
        h.update(path.read_bytes())
    h.update(Path(__file__).read_bytes())
    return h.hexdigest()[:12]


def up_to_date(out: Path, shim: bool, component: str = MODEL_IDENTIFIER) -> bool:
    """Whether ``out`` is the FMU ``component`` this script built from the current sources
    (its physics package carries :func:`source_hash`) with the status shim as asked.

    A build is not byte-for-byte reproducible (pythonfmu draws a new GUID, zip entries carry
    the time), and every run's identity holds the FMU's SHA-256: rebuilding unchanged sources
    would make every checkpoint and finished run folder look foreign.
    """
    try:
        with zipfile.ZipFile(out) as z:
            names = set(z.namelist())
    except (OSError, zipfile.BadZipFile):
        return False
    tag = source_hash()
    package = f"resources/halftruck_phys_{tag}/__init__.py"
    has_shim = f"binaries/linux64/{INNER_LIBRARY}" in names
    return (package in names and f"resources/{_slave_stub_name(component, tag)}.py" in names
            and has_shim == shim)


def _stage(stage: Path, tag: str, component: str) -> tuple[Path, Path]:
    """Stage the physics package, the slaves' module and ``component``'s stub (the script
    pythonfmu builds from and runs at every fmi2Instantiate); return the stub and the
    package folder."""
    package = f"halftruck_phys_{tag}"
    pkg_dir = stage / package
    shutil.copytree(PHYSICS, pkg_dir, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    # The vehicle catalogue as JSON too: the host's Python may have no tomllib (3.10).
    from halftruck_phys.catalogue import CATALOGUE_JSON, catalogue_tables

    (pkg_dir / "vehicles" / CATALOGUE_JSON).write_text(json.dumps(catalogue_tables(), indent=1))
    text = SLAVE.read_text()
    text, n = re.subn(r'^PHYSICS_PACKAGE = "halftruck_phys"$', f'PHYSICS_PACKAGE = "{package}"',
                      text, flags=re.M)
    if n != 1:
        raise RuntimeError("PHYSICS_PACKAGE line not found in slaves.py")
    (stage / f"{_slave_impl(tag)}.py").write_text(text)
    stub = stage / f"{_slave_stub_name(component, tag)}.py"
    stub.write_text(_slave_stub(component, tag))
    return stub, pkg_dir


def _slave_impl(tag: str) -> str:
    """Module name of the slaves inside the FMU (the same in the three FMUs of one build: an
    identical module, so sharing it in one process is harmless)."""
    return f"halftruck_slave_impl_{tag}"


def _slave_stub_name(component: str, tag: str) -> str:
    """Module name of ``component``'s stub (distinct per FMU: pythonfmu imports it by name)."""
    return f"halftruck_slave_{component.lower()}_{tag}"


def _slave_stub(component: str, tag: str) -> str:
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
            f"from {_slave_impl(tag)} import {component}  # noqa: F401\n"
            f'globals().setdefault("_pythonfmu_refs", []).append(globals())\n')


WARM_UP = """
import importlib, sys
sys.path.insert(0, sys.argv[1])
phys = importlib.import_module(sys.argv[2])
part = sys.argv[3] if len(sys.argv) > 3 else "all"
if not phys._jit.JIT_ENABLED:
    raise SystemExit(0)


def steel():
    for road in (1, 2, 3):
        m = phys.HalfTruckModel()
        m.set("road", road)
        m.initialize(0.0, 0.5)
        m.outputs()  # the signals before the first step (the road from road_table)
        for t in (0.25, 0.5):
            m.advance(t)
        m.outputs()  # and after a step (the road from the step's plan)
    m = phys.HalfTruckModel()  # the linear twin, with a stationary start
    m.update({"road": 4, "twin": True, "lead_in": 20.0, "twin_lead_in": 10.0})
    m.initialize(0.0, 3.0)
    m.advance(3.0)
    m.outputs()
    m = phys.HalfTruckModel()  # the Annex II free-decay trace and its analysis
    m.update({"decay_interval": 2e-3, "y_s0": -0.01})
    m.initialize(0.0, 0.5)
    m.advance(0.5)
    m.outputs()
    m = phys.HalfTruckModel()  # a semi-active truck (lagged, saturating valves), road input
    m.update({"gravity": True, "damping": 2, "road": 6})
    m.initialize(0.0, 0.5)
    m.advance(0.5)
    m.outputs()
    for road in (1, 2, 3, 4):  # the road and the controller components
        r = phys.RoadModel()
        r.set("road", road)
        r.initialize(0.0, 0.5)
        r.output_values(("y_rf", "v_rf"))
        r.output_derivative("v_rf")
    c = phys.ControllerModel()
    c.initialize(0.0, 0.5)
    c.output_values(("c_sf", "c_sr"))


def air():
    # The air springs' steps are their own compilation of the kernels (a steel truck's prune
    # the air branch): without them here every process that runs an air truck compiled for
    # ~20 s. (Each run's lead-in ends before its stop time: a later window is refused.)
    for extra in ({"road": 2}, {"road": 4, "twin": True, "lead_in": 5.0, "twin_lead_in": 2.5},
                  {"road": 1, "decay_interval": 2e-3, "y_s0": -0.01},
                  {"road": 2, "damping": 2, "spring_r": 0}):
        m = phys.HalfTruckModel()
        m.update({"gravity": True, "spring_f": 1, "spring_r": 1, **extra})
        m.initialize(0.0, 0.5)
        m.advance(0.5)
        m.outputs()


if part in ("steel", "all"):
    steel()
if part in ("air", "all"):
    air()
"""


def _warm_jit_cache(stage: Path, package: str) -> list[Path]:
    """Compile the kernels in clean processes; return the numba cache files they wrote.

    The steel and the air trucks' variants (about 40 s of one core each) compile in two
    processes at once into the stage's ``__pycache__``. Two saves into one function's index
    at the same instant used to lose an entry (or swap two variants' code), which a third,
    serial pass over every variant made up for; the physics package now saves one entry at
    a time across processes (``halftruck_phys._jit``, numba issue #10128), so the two
    processes' saves all stand and that pass is gone."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("NUMBA_CACHE_DIR", "NUMBA_DISABLE_JIT", "HALFTRUCK_DISABLE_JIT")}
    command = [sys.executable, "-c", WARM_UP, str(stage), package]
    parts = [subprocess.Popen([*command, part], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for part in ("steel", "air")]
    failed = []
    for proc in parts:
        _, err = proc.communicate()
        if proc.returncode != 0:
            failed.append(err.strip())
    if failed:
        print(f"warning: JIT warm-up failed, the FMU will compile at first use:\n"
              f"{failed[0]}", file=sys.stderr)
        return []
    cache = stage / package / "__pycache__"
    return sorted(p for p in cache.glob("*") if p.suffix in (".nbi", ".nbc"))


#: The numba cache of a source tag this process warmed already: (file name, bytes) per file.
#: The staged sources keep their files' times (copytree copies them), so a later build of the
#: same tag stages the very sources the cache was compiled from.
_warmed: dict = {}


def _jit_store(tag: str) -> Path | None:
    """Where the warm-up's numba cache of source tag ``tag`` is kept between processes: under
    the FMU cache root (:func:`halftruck.fmu.runner.cache_root`), keyed by the tag (every
    source and this module), the Python and the numba version (numba's own index also checks
    the CPU, and recompiles at first use on another). None without numba."""
    from importlib.metadata import PackageNotFoundError, version

    from halftruck.fmu.runner import cache_root

    try:
        numba = version("numba")
    except PackageNotFoundError:
        return None
    return cache_root() / "jit" / f"{tag}-{sys.implementation.cache_tag}-numba{numba}"


def _warmed_cache(stage: Path, package: str, tag: str, tmp: Path) -> list[Path]:
    """:func:`_warm_jit_cache`, once per source tag and machine: later builds, in this process
    or another (a rebuild, a test session's second build), reuse its files. The warm-up
    compiles every variant of the kernels, about a minute of one core."""
    if tag not in _warmed:
        store = _jit_store(tag)
        if store is not None and (store / "complete").is_file():
            _warmed[tag] = [(f.name, f.read_bytes()) for f in sorted(store.iterdir())
                            if f.suffix in (".nbi", ".nbc")]
        else:
            _warmed[tag] = [(f.name, f.read_bytes()) for f in _warm_jit_cache(stage, package)]
            if store is not None and _warmed[tag]:
                part = store.with_name(f"{store.name}.{uuid.uuid4().hex}.part")
                part.mkdir(parents=True)
                for name, data in _warmed[tag]:
                    (part / name).write_bytes(data)
                (part / "complete").write_text("")
                try:
                    part.rename(store)
                except OSError:  # another build stored the same files first
                    shutil.rmtree(part, ignore_errors=True)
    folder = tmp / f"jit_{tag}"
    folder.mkdir(exist_ok=True)
    files = []
    for name, data in _warmed[tag]:
        (folder / name).write_bytes(data)
        files.append(folder / name)
    return files


def _fix_model_description(xml: bytes, component: str) -> tuple[bytes, int, str]:
    """Add InitialUnknowns for every output and the units of every Real variable; return the
    XML, error_code's value reference and the GUID."""
    from halftruck_phys.interfaces import (BASE_UNITS, DISPLAY_UNITS, VARIABLE_DISPLAY_UNITS,
                                           interface)

    units = {v.name: v.unit for v in interface(component).variables if v.kind == "real"}
    root = ET.fromstring(xml)
    variables = root.find("ModelVariables")
    outputs_idx = []
    error_vr = None
    used = []
    for i, sv in enumerate(variables.findall("ScalarVariable"), start=1):
        if sv.get("causality") == "output":
            outputs_idx.append(i)
        if sv.get("name") == "error_code":
            error_vr = int(sv.get("valueReference"))
        real = sv.find("Real")
        if real is not None:
            unit = units.get(sv.get("name"))
            if not unit:
                raise RuntimeError(f"Real variable {sv.get('name')!r} of {component} has no unit")
            real.set("unit", unit)
            display = VARIABLE_DISPLAY_UNITS.get(sv.get("name"))
            if display is not None:
                real.set("displayUnit", display)
            if unit not in used:
                used.append(unit)
    if error_vr is None:
        raise RuntimeError("error_code variable missing from the model description")
    # UnitDefinitions sits right after the CoSimulation element (the schema's order).
    for old in root.findall("UnitDefinitions"):
        root.remove(old)
    definitions = ET.Element("UnitDefinitions")
    for unit in sorted(used):
        element = ET.SubElement(definitions, "Unit", name=unit)
        exponents = BASE_UNITS[unit]
        if exponents is not None:
            ET.SubElement(element, "BaseUnit", {k: str(v) for k, v in exponents.items()})
        for name, factor in DISPLAY_UNITS.get(unit, {}).items():
            ET.SubElement(element, "DisplayUnit", name=name, factor=repr(factor))
    cosim = root.find("CoSimulation")
    root.insert(list(root).index(cosim) + 1, definitions)
    structure = root.find("ModelStructure")
    for child in list(structure):
        if child.tag == "InitialUnknowns":
            structure.remove(child)
    initial = ET.SubElement(structure, "InitialUnknowns")
    for i in outputs_idx:
        ET.SubElement(initial, "Unknown", index=str(i))
    cosim.set("canGetAndSetFMUstate", "true")
    cosim.set("canSerializeFMUstate", "false")  # the shim refuses it (see its note 9)
    # A GUID of this FMU's own: pythonfmu writes the slave module's, which the three FMUs of a
    # build share when that module was already loaded in this process (a host's FMU), and
    # hosts key their FMU caches by GUID (libcosim took Controller.fmu for HalfTruck.fmu).
    root.set("guid", str(uuid.uuid4()))
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True), error_vr, root.get("guid")


def _declare_derivatives(md: bytes, component: str) -> bytes:
    """``canInterpolateInputs`` and ``maxOutputDerivativeOrder`` as the shim honours them."""
    from halftruck_phys.interfaces import interface

    root = ET.fromstring(md)
    cosim = root.find("CoSimulation")
    spec = interface(component)
    if spec.takes_input_derivatives:
        cosim.set("canInterpolateInputs", "true")
    if spec.gives_output_derivatives:
        cosim.set("maxOutputDerivativeOrder", "1")
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def vars_header(md_xml: bytes, component: str = MODEL_IDENTIFIER) -> str:
    """The shim's table of the model's variables (C): type letter, whether a host may set it
    (a parameter or an input), causality, whether its first derivative is honoured (an
    input's) or given (an output's), and name, indexed by value reference."""
    from halftruck_phys.interfaces import interface

    derivative = {v.name for v in interface(component).variables if v.derivative}
    root = ET.fromstring(md_xml)
    table = {}
    for sv in root.find("ModelVariables").findall("ScalarVariable"):
        kind = next(child.tag for child in sv)
        causality = sv.get("causality", "local")
        table[int(sv.get("valueReference"))] = (
            {"Real": "R", "Integer": "I", "Boolean": "B", "String": "S"}.get(kind, "?"),
            int(causality in ("parameter", "input")), causality,
            int(sv.get("name") in derivative), sv.get("name"))
    n = max(table) + 1
    rows = []
    for vr in range(n):
        kind, settable, causality, deriv, name = table.get(vr, ("\\0", 0, "none", 0, ""))
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_.]*|", name):
            raise RuntimeError(f"unexpected variable name {name!r} in the model description")
        rows.append(f"    {{'{kind}', {settable}, \"{causality}\", {deriv}, \"{name}\"}},")
    return ("/* Generated by halftruck.fmu.build from modelDescription.xml. */\n"
            "static const struct { char type; int settable; const char* causality; "
            "int derivative; const char* name; } VARS[] = {\n" + "\n".join(rows) + "\n};\n"
            f"#define N_VARS {n}\n")


def _compile_shim(error_vr: int, guid: str, md_xml: bytes, out_so: Path,
                  component: str = MODEL_IDENTIFIER) -> str | None:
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
    header.write_text(vars_header(md_xml, component))
    from halftruck_phys.interfaces import DERIVATIVE_VR_OFFSET

    cmd = [cc, "-shared", "-fPIC", "-O2", "-std=c99", "-Wall", "-Wextra", "-pthread",
           f"-I{include}", f"-DERROR_CODE_VR={error_vr}", f'-DINNER_LIBRARY="{INNER_LIBRARY}"',
           f'-DMODEL_GUID="{guid}"', f'-DVARS_HEADER="{header}"',
           f'-DMODEL_IDENTIFIER="{component}"', f"-DDERIVATIVE_VR_OFFSET={DERIVATIVE_VR_OFFSET}u",
           str(SHIM), "-o", str(out_so), "-ldl", "-lm"]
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


def build(out: Path = DEFAULT_FMU, *, shim: bool = True, quiet: bool = False,
          component: str = MODEL_IDENTIFIER) -> Path:
    """Build the FMU ``component`` at ``out`` and return its path.

    Parameters
    ----------
    out : Path
        Destination ``.fmu`` file; its folder is created.
    shim : bool
        Compile and install the status shim (Linux; needs a C compiler).
    quiet : bool
        Print nothing but warnings.
    component : str
        One of :data:`COMPONENTS`.
    """
    return build_components({component: Path(out)}, shim=shim, quiet=quiet)[component]


def build_components(outs: dict, *, shim: bool = True, quiet: bool = False) -> dict:
    """Build each FMU of ``outs`` (component -> destination ``.fmu``) from one staging and one
    JIT warm-up; return component -> path."""
    from pythonfmu import FmuBuilder

    unknown = [c for c in outs if c not in COMPONENTS]
    if unknown:
        raise ValueError(f"unknown component {unknown[0]!r}; known: {', '.join(COMPONENTS)}")
    for component, out in outs.items():  # before anything is built
        check_replaceable(out, component)
    tag = source_hash()
    built = {}
    reasons = {}
    with tempfile.TemporaryDirectory(prefix="halftruck_build_") as tmp:
        tmp = Path(tmp)
        jit_files = None
        for component, out in outs.items():
            out = Path(out).resolve()
            try:
                out.parent.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise FmuDestinationError(f"{out.parent}: cannot be made "
                                          f"({exc.strerror or exc})") from None
            stage = tmp / f"stage_{component}"
            stage.mkdir()
            stub, pkg_dir = _stage(stage, tag, component)
            impl = stage / f"{_slave_impl(tag)}.py"
            raw = tmp / f"{component}.raw.fmu"
            sys.path.insert(0, str(stage))
            loaded = set(sys.modules)
            try:
                FmuBuilder.build_FMU(stub, dest=raw, project_files=[pkg_dir, impl])
            finally:
                sys.path.remove(str(stage))
                # Forget the staged modules the builder imported, and only those: an FMU of
                # the same sources already running in this process keeps its own.
                for name in [m for m in sys.modules if m not in loaded and (
                        m.endswith(tag) or m.startswith(f"halftruck_phys_{tag}."))]:
                    del sys.modules[name]
            with zipfile.ZipFile(raw) as zin:
                if f"binaries/linux64/{component}.so" not in zin.namelist() \
                        and sys.platform.startswith("linux"):
                    import pythonfmu

                    # pythonfmu copies its binaries from its own folder; a copy an FMU ships
                    # (imported in a process that loaded one of our FMUs before pythonfmu
                    # itself) has none.
                    raise RuntimeError(f"pythonfmu (imported from {pythonfmu.__file__}) built "
                                       f"{component}.fmu without a linux64 binary: build in a "
                                       f"process that imports pythonfmu before loading an FMU")
            if jit_files is None:  # one warm-up: the FMUs of one source tag ship one cache
                jit_files = _warmed_cache(stage, pkg_dir.name, tag, tmp)
            with zipfile.ZipFile(raw) as zin:
                md, error_vr, guid = _fix_model_description(zin.read("modelDescription.xml"),
                                                            component)
                shim_so = tmp / f"{component}.shim.so"
                reason = (_compile_shim(error_vr, guid, md, shim_so, component) if shim
                          else "disabled by --no-shim")
                if reason is None:
                    md = _declare_derivatives(md, component)
                # A fresh name in the destination's folder (never a planted link, never a
                # name of the user's), renamed over the checked destination, removed on failure.
                fd, tmp_name = tempfile.mkstemp(prefix=f".{out.name}.", suffix=".part",
                                                dir=out.parent)
                os.close(fd)
                tmp_out = Path(tmp_name)
                try:
                    with zipfile.ZipFile(tmp_out, "w", zipfile.ZIP_DEFLATED) as zout:
                        for item in zin.infolist():
                            name = item.filename
                            if name == "modelDescription.xml":
                                zout.writestr(name, md)
                            elif name == f"binaries/linux64/{component}.so" and reason is None:
                                zout.writestr(f"binaries/linux64/{INNER_LIBRARY}",
                                              zin.read(name))
                                zout.write(shim_so, name)
                            else:
                                zout.writestr(item, zin.read(name))
                        for f in jit_files:
                            zout.write(f, f"resources/{pkg_dir.name}/__pycache__/{f.name}")
                    os.chmod(tmp_out, 0o644)
                    check_replaceable(out, component)  # still so, just before the rename
                    os.replace(tmp_out, out)
                except BaseException:
                    tmp_out.unlink(missing_ok=True)
                    raise
            built[component] = out
            reasons[component] = reason
    for component, reason in reasons.items():
        if reason is not None:
            print(f"warning: {component}: {reason}; failures will be reported as fmi2Discard, "
                  f"not fmi2Error", file=sys.stderr)
        if not quiet:
            print(f"wrote {built[component]} (code tag {tag}"
                  f"{', status shim' if reason is None else ''})")
    return built


def build_if_changed(out: Path = DEFAULT_FMU, *, shim: bool = True, if_changed: bool = False,
                     components: tuple = (MODEL_IDENTIFIER,)) -> str:
    """Build the FMUs ``components`` (the truck at ``out``, the others beside it, see
    :func:`component_path`) unless ``if_changed`` and they are :func:`up_to_date`; return the
    lines to print."""
    lines, todo = [], {}
    out = fmu_destination(out)
    for component in components:
        path = component_path(out, component)
        if if_changed and up_to_date(path, shim=shim, component=component):
            lines.append(f"{path} is up to date (code tag {source_hash()}); kept")
        else:
            todo[component] = path
    for component, path in build_components(todo, shim=shim, quiet=True).items():
        with zipfile.ZipFile(path) as z:
            has_shim = f"binaries/linux64/{INNER_LIBRARY}" in z.namelist()
        lines.append(f"wrote {path} (code tag {source_hash()}"
                     f"{', status shim' if has_shim else ''})")
    return "\n".join(lines)


def selected_components(choice: str) -> tuple:
    """The components ``--component`` names (``all``: every one)."""
    return COMPONENTS if choice == "all" else (choice,)


def _out_path(text: str) -> Path:
    """``--out`` of a build: a path the system can take."""
    from halftruck.core.paths import path_length_problem

    problem = path_length_problem(text) if text.strip() else "empty; name the .fmu file"
    if problem is not None:
        raise argparse.ArgumentTypeError(problem)
    return Path(text)


def add_build_flags(parser) -> None:
    """``--out``, ``--component``, ``--no-shim``, ``--if-changed``: the build's flags, for
    :func:`main` and ``halftruck build-fmu``."""
    parser.add_argument("--out", type=_out_path, default=DEFAULT_FMU,
                        help=f"destination of the truck's .fmu (default: {DEFAULT_FMU}), or an "
                        "existing folder to build HalfTruck.fmu in; the road's, the "
                        "controller's and the catalogue vehicles' go beside it as Road.fmu, "
                        "Controller.fmu, Rigid2.fmu, Rigid3.fmu and Artic5.fmu. Only a new file "
                        "or an FMU this tool built is replaced")
    parser.add_argument("--component", choices=(*COMPONENTS, "all"), default="all",
                        help="which FMU to build: all (default: every FMU the project ships, so "
                        "that validate's co-simulated cases run), or only the truck, its road "
                        "source, its damper controller or one catalogue vehicle's")
    parser.add_argument("--no-shim", action="store_true",
                        help="do not compile the fmi2Error status shim")
    parser.add_argument("--if-changed", action="store_true",
                        help="keep an existing FMU built from the same sources (its SHA-256, "
                        "part of every run's identity, then stays the same)")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Build the HalfTruck FMI 2.0 co-simulation FMU "
                                     "(and its Road and Controller FMUs, and the catalogue "
                                     "vehicles' Rigid2, Rigid3 and Artic5).")
    add_build_flags(parser)
    args = parser.parse_args(argv)
    try:
        print(build_if_changed(args.out, shim=not args.no_shim, if_changed=args.if_changed,
                               components=selected_components(args.component)))
    except FmuDestinationError as exc:
        print(f"build_fmu: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
