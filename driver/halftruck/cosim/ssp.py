"""SSP 1.0 (System Structure and Parameterization) of the co-simulated truck.

:func:`write_ssp` writes ``HalfTruck.ssp``, a zip of

* ``SystemStructure.ssd``: the system's elements (each FMU under ``resources/``) with their
  connectors (kind and type, a unit on every Real, its definition in ``ssd:Units``), the
  connections, and one ``ParameterBinding`` per element to its parameter set;
* ``resources/<element>.ssv``: each element's parameter values (the study's Table 4 set-up and
  the chosen road), with units;
* ``resources/<element>.fmu``.

One binding per element because libcosim applies only an element's first binding. The files
validate against the SSP 1.0 schemas shipped with ``pyssp-standard`` (:func:`validate`).
:func:`read_ssp` reads such a file back (every binding, in order) for the project's masters.
"""

from __future__ import annotations

import math
import shutil
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

from halftruck_phys.interfaces import BASE_UNITS, interface

from halftruck.core.errors import HalftruckError
from halftruck.cosim.system import Connection, System

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
NS = {"ssd": SSD, "ssc": SSC, "ssv": SSV}
for _prefix, _uri in NS.items():
    ET.register_namespace(_prefix, _uri)

SSD_NAME = "SystemStructure.ssd"
FMU_TYPE = "application/x-fmu-sharedlibrary"
_KIND_TAG = {"real": "Real", "integer": "Integer", "boolean": "Boolean", "string": "String"}
#: Largest SSP file read (the three FMUs are a few MB).
MAX_SSP_BYTES = 200_000_000


class SspError(HalftruckError, ValueError):
    """An SSP file this tool cannot run; the message names the file and the reason."""


def _q(ns: str, tag: str) -> str:
    return f"{{{NS[ns]}}}{tag}"


def _value_text(kind: str, value) -> str:
    if kind == "real":
        return repr(float(value))
    if kind == "integer":
        return str(int(value))
    if kind == "boolean":
        return "true" if value else "false"
    return str(value)


def _units(parent: ET.Element, ns: str, units: list) -> None:
    """An ``ssd:Units`` / ``ssv:Units`` element of ``units`` with their SI base units."""
    if not units:
        return
    holder = ET.SubElement(parent, _q(ns, "Units"))
    for unit in sorted(set(units)):
        element = ET.SubElement(holder, _q("ssc", "Unit"), name=unit)
        ET.SubElement(element, _q("ssc", "BaseUnit"),
                      {k: str(v) for k, v in (BASE_UNITS[unit] or {}).items()})


def parameter_set(element: str, values: dict) -> bytes:
    """The ``.ssv`` of one element's parameter values (units from its interface)."""
    variables = {v.name: v for v in interface(element).variables}
    root = ET.Element(_q("ssv", "ParameterSet"), version="1.0", name=element)
    params = ET.SubElement(root, _q("ssv", "Parameters"))
    units = []
    for name, value in values.items():
        var = variables.get(name)
        if var is None or var.causality != "parameter":
            raise HalftruckError(f"{name!r} is not a parameter of {element}.fmu")
        p = ET.SubElement(params, _q("ssv", "Parameter"), name=name)
        attrs = {"value": _value_text(var.kind, value)}
        if var.kind == "real":
            if not math.isfinite(float(value)):
                raise HalftruckError(f"{element}.{name} = {value!r} is not a finite number")
            attrs["unit"] = var.unit
            units.append(var.unit)
        ET.SubElement(p, _q("ssv", _KIND_TAG[var.kind]), attrs)
    _units(root, "ssv", units)
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def system_description(system: System, stop_time: float) -> bytes:
    """``SystemStructure.ssd`` of ``system``: elements, connectors, connections, bindings."""
    root = ET.Element(_q("ssd", "SystemStructureDescription"), version="1.0", name=system.name)
    sys_el = ET.SubElement(root, _q("ssd", "System"), name=system.name,
                           description="The half truck on its road (and with its semi-active "
                           "damper controller): HalfTruck.fmu with road = 6 (external) driven "
                           "by Road.fmu; see docs/fmu.md")
    elements = ET.SubElement(sys_el, _q("ssd", "Elements"))
    units = []
    for name in system.elements:
        spec = interface(name)
        comp = ET.SubElement(elements, _q("ssd", "Component"), name=name, type=FMU_TYPE,
                             source=f"resources/{name}.fmu")
        connectors = ET.SubElement(comp, _q("ssd", "Connectors"))
        bound = system.parameters[name]
        for v in spec.variables:
            if v.causality == "parameter" and v.name not in bound:
                continue  # the FMU's own default: no connector, no value
            c = ET.SubElement(connectors, _q("ssd", "Connector"), name=v.name, kind=v.causality)
            attrs = {"unit": v.unit} if v.kind == "real" else {}
            ET.SubElement(c, _q("ssc", _KIND_TAG[v.kind]), attrs)
            if v.kind == "real":
                units.append(v.unit)
        bindings = ET.SubElement(comp, _q("ssd", "ParameterBindings"))
        ET.SubElement(bindings, _q("ssd", "ParameterBinding"), source=f"resources/{name}.ssv")
    connections = ET.SubElement(sys_el, _q("ssd", "Connections"))
    for c in system.connections:
        ET.SubElement(connections, _q("ssd", "Connection"), startElement=c.start_element,
                      startConnector=c.start_connector, endElement=c.end_element,
                      endConnector=c.end_connector)
    _units(root, "ssd", units)
    ET.SubElement(root, _q("ssd", "DefaultExperiment"), startTime="0.0",
                  stopTime=repr(float(stop_time)))
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def write_ssp(system: System, fmus: dict, out: Path, stop_time: float = 5.0) -> Path:
    """Write ``system`` with its FMUs (element -> ``.fmu``) as the SSP file ``out``."""
    out = Path(out)
    part = out.with_name(out.name + ".part")
    with zipfile.ZipFile(part, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr(SSD_NAME, system_description(system, stop_time))
        for name in system.elements:
            z.writestr(f"resources/{name}.ssv", parameter_set(name, system.parameters[name]))
            z.write(fmus[name], f"resources/{name}.fmu")
    part.replace(out)
    return out


def schemas() -> dict:
    """The SSP 1.0 schemas (XSD) pyssp-standard ships: ``ssd`` and ``ssv``."""
    from pyssp_standard.standard import ModelicaStandard

    return {"ssd": ModelicaStandard.schemas["ssd"], "ssv": ModelicaStandard.schemas["ssv"]}


def validate(ssp: Path) -> list[str]:
    """Problems of ``ssp`` against the SSP 1.0 schemas (its SSD and every SSV); empty: valid."""
    import xmlschema

    found = []
    compiled = {k: xmlschema.XMLSchema10(str(v)) for k, v in schemas().items()}
    with zipfile.ZipFile(ssp) as z:
        for name in z.namelist():
            kind = "ssd" if name.endswith(".ssd") else "ssv" if name.endswith(".ssv") else None
            if kind is None:
                continue
            for error in compiled[kind].iter_errors(z.read(name)):
                found.append(f"{name}: {error.reason} (at {error.path})")
    return found


def _typed(kind_tag: str, text: str):
    if kind_tag == "Real":
        return float(text)
    if kind_tag == "Integer":
        return int(text)
    if kind_tag == "Boolean":
        if text not in ("true", "false", "1", "0"):
            raise ValueError(text)
        return text in ("true", "1")
    return text


def read_ssp(path: Path, folder: Path) -> tuple[System, dict, float | None]:
    """Read the SSP ``path`` into ``folder``: its :class:`System` (every element's bindings
    applied in order), element -> extracted ``.fmu`` path, and the default stop time."""
    path = Path(path)
    try:
        if path.stat().st_size > MAX_SSP_BYTES:
            raise SspError(f"{path}: larger than {MAX_SSP_BYTES} bytes")
        with zipfile.ZipFile(path) as z:
            names = set(z.namelist())
            if SSD_NAME not in names:
                raise SspError(f"{path}: no {SSD_NAME} (not an SSP file)")
            root = ET.fromstring(z.read(SSD_NAME))
            sys_el = root.find("ssd:System", NS)
            if sys_el is None:
                raise SspError(f"{path}: {SSD_NAME} has no ssd:System")
            parameters, fmus = {}, {}
            for comp in sys_el.findall("ssd:Elements/ssd:Component", NS):
                name, source = comp.get("name"), comp.get("source", "")
                if source not in names or not source.endswith(".fmu"):
                    raise SspError(f"{path}: element {name!r} names {source!r}, which the "
                                   f"file does not hold")
                target = Path(folder) / Path(source).name
                with z.open(source) as src, open(target, "wb") as dst:
                    shutil.copyfileobj(src, dst)
                fmus[name] = target
                values = {}
                for binding in comp.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS):
                    ssv = binding.get("source")
                    if ssv is None:
                        pset = binding.find("ssd:ParameterValues/ssv:ParameterSet", NS)
                    else:
                        if ssv not in names:
                            raise SspError(f"{path}: element {name!r} binds {ssv!r}, which "
                                           f"the file does not hold")
                        pset = ET.fromstring(z.read(ssv))
                    for p in pset.findall("ssv:Parameters/ssv:Parameter", NS):
                        typed = next(iter(p), None)
                        tag = typed.tag.split("}")[-1] if typed is not None else ""
                        try:
                            values[p.get("name")] = _typed(tag, typed.get("value"))
                        except (ValueError, TypeError, AttributeError):
                            raise SspError(f"{path}: parameter {name}.{p.get('name')} has no "
                                           f"readable {tag or 'typed'} value") from None
                parameters[name] = values
            connections = [Connection(c.get("startElement"), c.get("startConnector"),
                                      c.get("endElement"), c.get("endConnector"))
                           for c in sys_el.findall("ssd:Connections/ssd:Connection", NS)]
            experiment = root.find("ssd:DefaultExperiment", NS)
            stop = None if experiment is None or experiment.get("stopTime") is None \
                else float(experiment.get("stopTime"))
    except (OSError, zipfile.BadZipFile, ET.ParseError) as exc:
        raise SspError(f"{path}: not a readable SSP file: {exc}") from None
    for c in connections:
        for element in (c.start_element, c.end_element):
            if element not in parameters:
                raise SspError(f"{path}: a connection names element {element!r}, which the "
                               f"system does not have")
    return System(parameters, connections, sys_el.get("name", "system")), fmus, stop

