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
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree as ET

from halftruck_phys.interfaces import BASE_UNITS, interface
from halftruck_phys.parameters import PARAM_BY_NAME

from halftruck.core.errors import HalftruckError
from halftruck.cosim.system import Connection, System, check_truck_system
from halftruck.fmu.runner import check_fmu
from halftruck.storage.archives import (MAX_XML_BYTES, SSP_BOUNDS, ZIP_ERRORS, check_bounds,
                                        copy_entry, read_entry)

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
        check_bounds(z, str(ssp), SSP_BOUNDS)
        for name in z.namelist():
            kind = "ssd" if name.endswith(".ssd") else "ssv" if name.endswith(".ssv") else None
            if kind is None:
                continue
            for error in compiled[kind].iter_errors(read_entry(z, name, str(ssp),
                                                               MAX_XML_BYTES)):
                found.append(f"{name}: {error.reason} (at {error.path})")
    return found


#: The SI base units of SSP 1.0's ``ssc:BaseUnit`` (and FMI 2.0's ``BaseUnit``), in order.
_BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
#: ``ssc:`` type element -> the FMI type it holds.
_FMI_TYPE = {"Real": "Real", "Integer": "Integer", "Boolean": "Boolean", "String": "String"}


@dataclass(frozen=True)
class _Unit:
    """A unit as its SI base: exponents of :data:`_BASE`, ``SI = factor x value + offset``."""

    exponents: tuple
    factor: float = 1.0
    offset: float = 0.0

    def to(self, other: "_Unit", value: float) -> float:
        return ((value * self.factor + self.offset) - other.offset) / other.factor


def _unit_table(parent, ns: str, label: str) -> dict:
    """The ``Units`` of an SSD (``ns`` ssd) or SSV (ssv) element: name -> :class:`_Unit`."""
    table = {}
    for u in parent.findall(f"{ns}:Units/ssc:Unit", NS):
        name, base = u.get("name"), u.find("ssc:BaseUnit", NS)
        try:
            attrs = base.attrib if base is not None else {}
            table[name] = _Unit(tuple(int(attrs.get(k, 0)) for k in _BASE),
                                float(attrs.get("factor", 1.0)), float(attrs.get("offset", 0.0)))
        except ValueError:
            raise SspError(f"{label}: unit {name!r} has an unreadable BaseUnit") from None
        if not (math.isfinite(table[name].factor) and table[name].factor != 0.0
                and math.isfinite(table[name].offset)):
            raise SspError(f"{label}: unit {name!r} has factor {table[name].factor!r} and "
                           f"offset {table[name].offset!r}; need a finite factor other than 0")
    return table


class _Fmu:
    """What the reader checks an element against: its FMU's variables and units."""

    def __init__(self, element: str, path: Path):
        md = check_fmu(path)
        self.element = element
        self.identifier = md.coSimulation.modelIdentifier
        self.variables = {v.name: v for v in md.modelVariables}
        self.units = {}
        for u in md.unitDefinitions:
            b = u.baseUnit
            self.units[u.name] = (_Unit(tuple(int(getattr(b, k)) for k in _BASE),
                                        float(b.factor), float(b.offset))
                                  if b is not None else _Unit((0,) * len(_BASE)))

    def unit_of(self, name: str) -> tuple[str, _Unit]:
        unit = self.variables[name].unit or "1"
        return unit, self.units.get(unit, _Unit((0,) * len(_BASE)))


def _resolve(unit: str, tables: list, label: str) -> _Unit:
    for table in tables:
        if unit in table:
            return table[unit]
    raise SspError(f"{label}: unit {unit!r} has no definition (ssc:Unit) in the file, so its "
                   f"value cannot be converted")


def _converted(fmu: _Fmu, name: str, value: float, unit: str | None, tables: list,
               label: str) -> float:
    """``value`` [``unit``] in the FMU's unit of ``name`` (SSP: a value without a unit is in
    the FMU's)."""
    own, own_unit = fmu.unit_of(name)
    if unit is None or unit == own and not any(unit in t for t in tables[:-1]):
        return value
    given = _resolve(unit, tables, label)
    if given.exponents != own_unit.exponents:
        raise SspError(f"{label}: {fmu.element}.{name} is given in {unit!r}, which is not a "
                       f"unit of {own!r} (its FMU's): refused, not converted")
    return given.to(own_unit, value)


def _parameter_values(pset, fmu: _Fmu, ssd_units: dict, label: str) -> dict:
    """The values of ``ssv:ParameterSet`` ``pset`` for element ``fmu``, each checked against its
    FMU variable (a parameter, of its type) and converted into its unit."""
    tables = [_unit_table(pset, "ssv", label), ssd_units, fmu.units]
    values = {}
    for p in pset.findall("ssv:Parameters/ssv:Parameter", NS):
        name = p.get("name")
        var = fmu.variables.get(name)
        if var is None or var.causality != "parameter":
            raise SspError(f"{label}: {name!r} is not a parameter of {fmu.element}.fmu")
        typed = next(iter(p), None)
        tag = typed.tag.split("}")[-1] if typed is not None else ""
        text = typed.get("value") if typed is not None else None
        if tag not in _FMI_TYPE or text is None:
            raise SspError(f"{label}: parameter {fmu.element}.{name} has no readable typed "
                           f"value")
        if not (tag == var.type or (tag == "Integer" and var.type == "Real")):
            raise SspError(f"{label}: {fmu.element}.{name} is {var.type} in its FMU, the file "
                           f"gives it as {tag} ({text!r}): refused, not rounded")
        try:
            value = _typed(tag, text)
        except (ValueError, TypeError):
            raise SspError(f"{label}: parameter {fmu.element}.{name} has no readable {tag} "
                           f"value ({text[:40]!r})") from None
        if var.type == "Real":
            if not math.isfinite(value):
                raise SspError(f"{label}: {fmu.element}.{name} = {text!r} is not a finite "
                               f"number")
            value = _converted(fmu, name, float(value), typed.get("unit"), tables, label)
        spec = PARAM_BY_NAME.get(name)
        problem = spec.check(value) if spec is not None else None
        if problem:
            raise SspError(f"{label}: {fmu.element}: {problem}")
        values[name] = value
    return values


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


def _time(experiment, attribute: str, label: str) -> float | None:
    text = None if experiment is None else experiment.get(attribute)
    if text is None:
        return None
    try:
        value = float(text)
    except ValueError:
        raise SspError(f"{label}: DefaultExperiment {attribute}={text[:40]!r} is not a "
                       f"number") from None
    if not math.isfinite(value) or value < 0:
        raise SspError(f"{label}: DefaultExperiment {attribute} = {value!r} s must be a "
                       f"finite time >= 0 s")
    return value


def _check_connectors(comp, fmu: _Fmu, ssd_units: dict, label: str) -> None:
    """Each declared connector is a variable of its FMU of the same kind and type, in the
    FMU's unit: this master does not convert units, so a connector in another refuses."""
    for c in comp.findall("ssd:Connectors/ssd:Connector", NS):
        name, kind = c.get("name"), c.get("kind")
        var = fmu.variables.get(name)
        where = f"{label}: connector {fmu.element}.{name}"
        if var is None:
            raise SspError(f"{where} is not a variable of {fmu.element}.fmu")
        if kind != var.causality:
            raise SspError(f"{where} is declared {kind!r}, its FMU's variable is "
                           f"{var.causality!r}")
        typed = next(iter(c), None)
        tag = typed.tag.split("}")[-1] if typed is not None else None
        if tag is not None and tag != var.type:
            raise SspError(f"{where} is declared {tag}, its FMU's variable is {var.type}")
        unit = typed.get("unit") if typed is not None else None
        if unit is not None and var.type == "Real":
            own, own_unit = fmu.unit_of(name)
            if unit != own or unit in ssd_units:
                given = _resolve(unit, [ssd_units, fmu.units], label)
                if given != own_unit:
                    raise SspError(f"{where} is in {unit!r}, its FMU's variable in {own!r}: "
                                   f"this master does not convert connector units")


def read_ssp(path: Path, folder: Path) -> tuple[System, dict, float | None]:
    """Read the SSP ``path`` into ``folder``: its :class:`System` (every element's bindings
    applied in order), element -> extracted ``.fmu`` path, and the default stop time.

    The archive's entries are bounded before anything is inflated (:mod:`halftruck.storage.archives`);
    every element, connector, connection and parameter value is checked against its FMU, and
    the system against the truck's (:func:`~halftruck.cosim.system.check_truck_system`), so a
    malformed file is refused with one line before anything runs.
    """
    path = Path(path)
    label = str(path)
    try:
        if path.stat().st_size > MAX_SSP_BYTES:
            raise SspError(f"{path}: larger than {MAX_SSP_BYTES} bytes")
        with zipfile.ZipFile(path) as z:
            check_bounds(z, label, SSP_BOUNDS)
            names = set(z.namelist())
            if SSD_NAME not in names:
                raise SspError(f"{path}: no {SSD_NAME} (not an SSP file)")
            root = ET.fromstring(read_entry(z, SSD_NAME, label, MAX_XML_BYTES))
            sys_el = root.find("ssd:System", NS)
            if sys_el is None:
                raise SspError(f"{path}: {SSD_NAME} has no ssd:System")
            ssd_units = _unit_table(root, "ssd", label)
            experiment = root.find("ssd:DefaultExperiment", NS)
            start = _time(experiment, "startTime", label)
            if start:
                raise SspError(f"{path}: DefaultExperiment startTime = {start:g} s; this master "
                               f"starts every run at 0 s")
            stop = _time(experiment, "stopTime", label)
            parameters, fmus, checked = {}, {}, {}
            for i, comp in enumerate(sys_el.findall("ssd:Elements/ssd:Component", NS)):
                name, source = comp.get("name"), comp.get("source", "")
                if name in parameters:
                    raise SspError(f"{path}: element {name!r} is defined twice")
                if source not in names or not source.endswith(".fmu"):
                    raise SspError(f"{path}: element {name!r} names {source!r}, which the "
                                   f"file does not hold")
                # One folder per element: two sources of one base name stay two files.
                target = Path(folder) / f"element{i}"
                target.mkdir()
                fmus[name] = copy_entry(z, source, target / Path(source).name)
                fmu = checked[name] = _Fmu(name, fmus[name])
                if fmu.identifier != name:
                    raise SspError(f"{path}: element {name!r} is {source!r}, the FMU of "
                                   f"{fmu.identifier!r}; each element of the truck's system is "
                                   f"the FMU of its name")
                _check_connectors(comp, fmu, ssd_units, label)
                values = {}
                for binding in comp.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS):
                    if binding.get("prefix"):
                        raise SspError(f"{path}: element {name!r} binds with prefix "
                                       f"{binding.get('prefix')!r}, which this reader does "
                                       f"not apply")
                    ssv = binding.get("source")
                    if ssv is None:
                        pset = binding.find("ssd:ParameterValues/ssv:ParameterSet", NS)
                        if pset is None:
                            raise SspError(f"{path}: a ParameterBinding of element {name!r} has "
                                           f"neither a source nor inline ParameterValues")
                    else:
                        if ssv not in names:
                            raise SspError(f"{path}: element {name!r} binds {ssv!r}, which "
                                           f"the file does not hold")
                        pset = ET.fromstring(read_entry(z, ssv, label, MAX_XML_BYTES))
                        if pset.tag != _q("ssv", "ParameterSet"):
                            raise SspError(f"{path}: {ssv} (bound to element {name!r}) is a "
                                           f"{pset.tag.split('}')[-1]!r}, not an "
                                           f"ssv:ParameterSet")
                    values.update(_parameter_values(pset, fmu, ssd_units,
                                                    f"{path} ({ssv or 'inline values'})"))
                parameters[name] = values
            connections = [Connection(c.get("startElement"), c.get("startConnector"),
                                      c.get("endElement"), c.get("endConnector"))
                           for c in sys_el.findall("ssd:Connections/ssd:Connection", NS)]
    except (HalftruckError, ValueError) as exc:  # SspError, ArchiveError, FmuFileError
        raise SspError(str(exc) if str(path) in str(exc) else f"{path}: {exc}") from None
    except (OSError, *ZIP_ERRORS, ET.ParseError) as exc:
        raise SspError(f"{path}: not a readable SSP file: {exc}") from None
    system = System(parameters, connections, sys_el.get("name", "system"))
    for c in connections:
        for element, connector, causality in ((c.start_element, c.start_connector, "output"),
                                              (c.end_element, c.end_connector, "input")):
            if element not in checked:
                raise SspError(f"{path}: a connection names element {element!r}, which the "
                               f"system does not have")
            var = checked[element].variables.get(connector)
            if var is None or var.causality != causality or var.type != "Real":
                raise SspError(f"{path}: connection {c.start_element}.{c.start_connector} -> "
                               f"{c.end_element}.{c.end_connector}: {element}.{connector} is "
                               f"not a Real {causality} of {element}.fmu")
        (u_start, a), (u_end, b) = (checked[c.start_element].unit_of(c.start_connector),
                                    checked[c.end_element].unit_of(c.end_connector))
        if a != b:
            raise SspError(f"{path}: connection {c.start_element}.{c.start_connector} "
                           f"[{u_start}] -> {c.end_element}.{c.end_connector} [{u_end}]: the "
                           f"units differ, and this master does not convert")
    defaults = {name: {v: var.start for v, var in fmu.variables.items()
                       if var.causality == "parameter"} for name, fmu in checked.items()}
    try:
        check_truck_system(system, defaults)
    except HalftruckError as exc:
        raise SspError(f"{path}: {exc}") from None
    return system, fmus, stop
