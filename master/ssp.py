"""SSP 1.0 (System Structure and Parameterization): import an ``.ssp`` / ``.ssd`` as a runnable
system (the export is :mod:`master.ssp_export`).

Reading goes through fmpy's SSD reader (:func:`fmpy.ssp.ssd.read_ssd`, which validates the
file against the SSP 1.0 schema); nested systems are flattened, a component ``c`` inside
system ``s`` becoming ``s/c``. Connections are traced through the connectors of subsystems
to the FMU that drives them, composing on the way each connection's unit conversion and
transformation (:mod:`master.transform`; read from the XML, which fmpy's reader skips).
Parameter bindings (inline ``ssv:ParameterSet`` or ``.ssv``
files, on components or on systems with dotted names; renamed and transformed by their
``ssm:ParameterMapping``, inline or an ``.ssm`` file) become start values; where several
bind the same parameter, the outermost one wins (the integrator configures the parts).

SSP 1.0 has no field for the communication step or the master algorithm: they are written
in, and read from, an annotation of ``DefaultExperiment`` of type :data:`ANNOTATION`
(``<cosim:Experiment step=... algorithm=... record=.../>``), which other tools ignore.
An SSD from another tool without it needs the step from the caller (``cosim run --step``).
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

from fmpy import read_model_description
from fmpy.ssp.ssd import Component as SSDComponent
from fmpy.ssp.ssd import System as SSDSystem
from fmpy.ssp.ssd import read_ssd

from master.cosim import Settings
from master.errors import ConfigurationError
from master.fmu import load_fmu
from master.system import System
from master.transform import (
    Linear,
    Mapping,
    NamedMapping,
    Unit,
    UnmappedValueError,
    conversion,
)

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "ssm": "http://ssp-standard.org/SSP1/SystemStructureParameterMapping",
    "cosim": "https://orftpc-cosim.org/ssp/experiment",
}
#: Annotation type carrying the master's experiment settings.
ANNOTATION = "org.orftpc-cosim.experiment"
#: Bytes an archive may unpack in all (the FMUs its SSD references), unless raised.
MAX_EXTRACT = 2 * 1024**3
#: FMI variable type -> SSP connector / parameter type element.
SSP_TYPES = {"Real": "Real", "Float64": "Real", "Float32": "Real", "Integer": "Integer",
             "Int8": "Integer", "Int16": "Integer", "Int32": "Integer", "Int64": "Integer",
             "UInt8": "Integer", "UInt16": "Integer", "UInt32": "Integer", "UInt64": "Integer",
             "Enumeration": "Integer", "Boolean": "Boolean", "String": "String",
             "Binary": "Binary"}
FMU_TYPE = "application/x-fmu-sharedlibrary"


@dataclass
class SSPSystem:
    """A flattened SSD: FMU components (name -> source path and start values), connections
    ``("a.y", "b.u")`` and the experiment found in the file."""

    components: dict[str, tuple[Path, dict]]
    connections: list[tuple[str, str]]
    experiment: dict


def _value(kind: str | None, text: str):
    if kind == "Real":
        return float(text)
    if kind in ("Integer", "Enumeration"):
        return int(text)
    if kind == "Boolean":
        return text.strip().lower() in ("true", "1")
    if kind == "Binary":
        return bytes.fromhex(text)
    return text


def _archive(path: Path, tmp: Path) -> Path:
    """``path`` itself for an ``.ssp``; for a bare ``.ssd``, an archive holding it (as
    ``SystemStructure.ssd``) and the ``.ssv`` and ``.ssm`` files it references in its
    folder or below, for fmpy's reader."""
    if zipfile.is_zipfile(path):
        return path
    archive = tmp / "system.ssp"
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as e:
        raise ConfigurationError(f"SSD file {str(path)!r} is not valid XML: {e}") from None
    with zipfile.ZipFile(archive, "w") as zf:
        zf.write(path, "SystemStructure.ssd")
        for b in [*root.iter(f"{{{NS['ssd']}}}ParameterBinding"),
                  *root.iter(f"{{{NS['ssd']}}}ParameterMapping")]:
            src = b.get("source")
            here = path.parent.resolve()
            if src and (here / src).resolve().is_relative_to(here) and (here / src).is_file():
                zf.write(here / src, src)
    return archive


def _transformation(c: ET.Element, where: str, problems: list[str]):
    """The ``ssc:*Transformation`` of a connection element (fmpy's reader keeps the linear
    one only): a :mod:`master.transform` object, or ``None``."""
    for child in c:
        kind = child.tag.split("}")[-1]
        if kind == "LinearTransformation":
            try:
                return Linear(float(child.get("factor", 1.0)), float(child.get("offset", 0.0)))
            except (ValueError, ConfigurationError) as e:
                problems.append(f"{where}: {kind}: {e}")
                return None
        if kind in ("BooleanMappingTransformation", "IntegerMappingTransformation",
                    "EnumerationMappingTransformation"):
            read = {"Boolean": lambda v: {"true": True, "1": True, "false": False,
                                          "0": False}[v.strip()],
                    "Integer": int, "Enumeration": str}[kind[:-len("MappingTransformation")]]
            table = {}
            for entry in child.iterfind("ssc:MapEntry", NS):
                try:
                    source, target = read(entry.get("source")), read(entry.get("target"))
                except (KeyError, ValueError, TypeError, AttributeError):
                    problems.append(f"{where}: {kind} MapEntry source={entry.get('source')!r} "
                                    f"target={entry.get('target')!r}; expected values of its "
                                    "type")
                    return None
                if source in table:
                    problems.append(f"{where}: {kind} maps the source {source!r} twice; "
                                    "expected each source once")
                    return None
                table[source] = target
            if kind.startswith("Enumeration"):
                return NamedMapping(table)
            return Mapping("boolean" if kind.startswith("Boolean") else "integer", table)
    return None


def _composed(steps: list):
    """One function of a path's unit conversions and transformations, in order (``None`` for
    none): linear ones fold into one; a mapping may not meet another step."""
    if not steps:
        return None
    if all(isinstance(s, Linear) for s in steps):
        out = steps[0]
        for s in steps[1:]:
            out = out.then(s)
        return out
    if len(steps) > 1:
        raise ConfigurationError("a mapping transformation meets a unit conversion or another "
                                 "transformation on its way; expected one mapping alone")
    return steps[0]


def _unit_name(connector: ET.Element) -> str | None:
    """The unit a connector's ``ssc:Real`` declares, or ``None``."""
    real = connector.find("ssc:Real", NS)
    return real.get("unit") if real is not None and real.get("unit") else None


def _wiring(root: ET.Element) -> tuple[dict, dict]:
    """Read from the XML (fmpy's reader skips both): each connection's transformation element
    and ``suppressUnitConversion`` by its end connector, and each connector's declared unit,
    connectors keyed as :func:`read_ssp` keys them."""
    hops: dict[tuple, tuple] = {}
    units: dict[tuple, str | None] = {}

    def walk(system: ET.Element, prefix: tuple) -> None:
        for c in system.iterfind("ssd:Connectors/ssd:Connector", NS):
            units[(prefix, c.get("name"))] = _unit_name(c)
        for el in system.iterfind("ssd:Elements/*", NS):
            path = prefix + (el.get("name"),)
            if el.tag.split("}")[-1] == "System":
                walk(el, path)
            else:
                for c in el.iterfind("ssd:Connectors/ssd:Connector", NS):
                    units[(path, c.get("name"))] = _unit_name(c)
        for c in system.iterfind("ssd:Connections/ssd:Connection", NS):
            end = (prefix + ((c.get("endElement"),) if c.get("endElement") else ()),
                   c.get("endConnector"))
            hops[end] = (c, c.get("suppressUnitConversion") in ("true", "1"))

    walk(root.find("ssd:System", NS), ())
    return hops, units


def _units(root: ET.Element, descriptions: list) -> dict[str, Unit]:
    """The unit definitions by name: the SSD's ``ssd:Units``, then those of the FMUs' model
    descriptions that the SSD does not define."""
    out = {}
    for u in root.iterfind("ssd:Units/ssc:Unit", NS):
        base = u.find("ssc:BaseUnit", NS)
        attrs = {k: float(v) if k in ("factor", "offset") else int(v)
                 for k, v in (base.attrib if base is not None else {}).items()}
        out[u.get("name")] = Unit.of(u.get("name"), type("Base", (), attrs))
    for md in descriptions:
        for u in md.unitDefinitions or []:
            if u.baseUnit is not None and u.name not in out:
                out[u.name] = Unit.of(u.name, u.baseUnit)
    return out


def _variable_units(md) -> dict[str, str]:
    """The units an FMU's model description gives its variables (or their declared types)."""
    out = {}
    for v in md.modelVariables:
        unit = getattr(v, "unit", None) or getattr(getattr(v, "declaredType", None), "unit", None)
        if unit:
            out[v.name] = unit
    return out


def _experiment(root: ET.Element) -> dict:
    """``DefaultExperiment`` times and the master's annotation (step, algorithm, record)."""
    exp: dict = {}
    de = root.find("ssd:DefaultExperiment", NS)
    if de is None:
        return exp
    def number(text: str, where: str) -> float:
        try:
            return float(text)
        except ValueError:
            raise ConfigurationError(f"{where} = {text!r} is not a number; expected seconds") \
                from None

    for key, attr in (("start_time", "startTime"), ("stop_time", "stopTime")):
        if de.get(attr) is not None:
            exp[key] = number(de.get(attr), f"DefaultExperiment {attr}")
    for ann in de.iterfind("ssd:Annotations/ssc:Annotation", NS):
        node = ann.find("cosim:Experiment", NS)
        if ann.get("type") == ANNOTATION and node is not None:
            if node.get("step"):
                exp["step"] = number(node.get("step"), "the cosim annotation's step")
            if node.get("algorithm"):
                exp["algorithm"] = node.get("algorithm")
            if node.get("record"):
                exp["record"] = node.get("record").split()
    return exp


def read_ssp(path: str | Path, extract_to: str | Path,
             max_extract: int = MAX_EXTRACT) -> SSPSystem:
    """Read and flatten an ``.ssp`` archive or a bare ``.ssd`` file.

    Archives stay archives: the FMU sources of an archive are resolved inside it and only
    they are extracted (to ``extract_to``, at most ``max_extract`` bytes in all); those of a
    bare ``.ssd`` are resolved in its folder or below, never above it.

    Raises
    ------
    ConfigurationError
        Listing every problem: a file that is not valid SSP 1.0 (with the schema errors),
        components that are not FMUs, two components of one name, a name that is not safe
        as a trace column or a file name, a source outside the archive (or above the
        ``.ssd``), missing sources, more to extract than ``max_extract``, transformations or
        units that do not apply (:mod:`master.transform`), system inputs that nothing
        drives.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigurationError(f"SSP file {str(path)!r} does not exist")
    extract_to = Path(extract_to)
    archive = _archive(path, extract_to)
    try:
        ssd = read_ssd(str(archive))
    except Exception as e:  # noqa: BLE001 - fmpy raises plain Exception for schema errors
        raise ConfigurationError(f"{path.name} is not a valid SSP 1.0 system: {e}") from None
    problems: list[str] = []
    inside = (extract_to if archive is path else path.parent).resolve()
    members: dict[str, str] = {}  # component -> the archive member it runs
    components: dict[str, tuple[Path, dict]] = {}
    # a connector is (element path, connector name): names may hold dots and brackets
    # (Modelica's "body.frame_a.f[1]"), so they are never joined to one string and split
    edges: dict[tuple, tuple] = {}  # end connector -> start connector
    inputs: list[tuple[str, str]] = []  # (component name, connector) of FMU inputs
    system_connectors: set[tuple] = set()
    bindings: list[tuple[str, dict]] = []  # (element path prefix, {name: value})

    def connector(prefix: tuple, element: str | None, name: str) -> tuple:
        return (prefix + ((element,) if element else ()), name)

    def walk(system: SSDSystem, prefix: tuple) -> None:
        for c in system.connectors:
            system_connectors.add(connector(prefix, None, c.name))
        bindings.extend((".".join(prefix), v)
                        for v in _binding_values(system, mappings.get(prefix, []), problems))
        for conn in system.connections:
            edges[connector(prefix, conn.endElement, conn.endConnector)] = connector(
                prefix, conn.startElement, conn.startConnector)
        for el in system.elements:
            path_ = prefix + (el.name,)
            if isinstance(el, SSDSystem):
                if not el.name or re.search(r"[./\\\x00-\x1f]", el.name):
                    problems.append(f"system name {el.name!r} is not safe in a component's "
                                    "name; expected no '.', '/', '\\' or control characters")
                    continue
                walk(el, path_)
            elif isinstance(el, SSDComponent):
                name = "/".join(path_)
                if (el.type or FMU_TYPE) != FMU_TYPE:
                    problems.append(f"component {name!r} has type {el.type!r}; only FMUs "
                                    f"({FMU_TYPE}) can be run")
                    continue
                if not el.name or re.search(r"[./\\\x00-\x1f]", el.name):
                    problems.append(f"component name {el.name!r} is not safe as a trace "
                                    "column or a file name; expected no '.' (it separates a "
                                    "component from its variables), '/', '\\' or control "
                                    "characters")
                    continue
                if name in components:
                    problems.append(f"two components are named {name!r}; expected unique "
                                    "names")
                    continue
                relative = PurePosixPath(el.source or "")
                src = (inside / relative).resolve()
                if relative.is_absolute() or not src.is_relative_to(inside):
                    where = "the archive" if archive is path else "the .ssd's folder"
                    problems.append(f"component {name!r}: source {el.source!r} lies outside "
                                    f"{where}; expected a path inside it")
                    continue
                members[name] = str(PurePosixPath(*[p for p in relative.parts if p != "."]))
                start: dict = {}
                for values in _binding_values(el, mappings.get(path_, []), problems):
                    start.update(values)
                components[name] = (src, start)  # src checked once extracted
                inputs.extend((name, c.name) for c in el.connectors if c.kind == "input")
            else:
                problems.append(f"element {'.'.join(path_)!r} ({type(el).__name__}) is not "
                                "supported")

    with zipfile.ZipFile(archive) as zf:
        root = ET.fromstring(zf.read("SystemStructure.ssd"))
    mappings = _mappings(root, archive, problems)
    walk(ssd.system, ())
    if archive is path:  # only the FMUs the SSD references, within the size limit
        with zipfile.ZipFile(archive) as zf:
            infos = {str(PurePosixPath(*[p for p in PurePosixPath(i.filename).parts
                                         if p != "."])): i for i in zf.infolist()}
            wanted = [infos[m] for m in dict.fromkeys(members.values()) if m in infos]
            total = sum(i.file_size for i in wanted)
            if total > max_extract:
                raise ConfigurationError(f"{path.name}: the FMUs it references unpack to "
                                         f"{total} bytes, above the limit of {max_extract} "
                                         "(cosim run --max-extract MB raises it)")
            for info in wanted:
                zf.extract(info, extract_to)
    for name, member in members.items():
        if not (inside / member).is_file():
            problems.append(f"component {name!r}: source {member!r} not found")
            components.pop(name, None)
    hops, declared = _wiring(root)
    # system-level bindings name variables by their dotted path below the system
    for prefix, values in reversed(bindings):  # inner systems first: the outer binding wins
        below = {n: n.replace("/", ".")[len(prefix) + 1 if prefix else 0:] for n in components
                 if not prefix or n.startswith(prefix.replace(".", "/") + "/")}
        for full, value in values.items():
            owners = [n for n, rel in below.items() if full.startswith(rel + ".")]
            if not owners:
                problems.append(f"parameter {full!r} bound in system {prefix or ssd.system.name!r}"
                                " names no component")
                continue
            owner = max(owners, key=len)  # variable names may contain dots themselves
            components[owner][1][full[len(below[owner]) + 1:]] = value
    variable_units: dict[str, dict] = {}  # component -> its FMU's variable units, when asked
    descriptions: dict[Path, object] = {}  # FMU -> its model description, read once

    def description(fmu: Path):
        if fmu not in descriptions:
            descriptions[fmu] = read_model_description(str(fmu), validate=False)
        return descriptions[fmu]

    def unit_of(c: tuple) -> str | None:
        """A connector's unit: declared in the SSD, else its FMU variable's."""
        name = "/".join(c[0])
        if declared.get(c) or name not in components:
            return declared.get(c)
        if name not in variable_units:
            variable_units[name] = _variable_units(description(components[name][0]))
        return variable_units[name].get(c[1])

    defs: dict[str, Unit] | None = None
    connections = []
    for comp, conn in inputs:
        end = (tuple(comp.split("/")), conn)
        path, start, seen = [end], edges.get(end), {end}
        while start in system_connectors and start not in seen:
            seen.add(start)
            path.append(start)
            start = edges.get(start, start)
        if start is None:
            continue  # unconnected: the FMU's start value
        if start in system_connectors:
            where = ".".join(start[0]) or ssd.system.name
            problems.append(f"input {comp}.{conn} is driven by the connector {start[1]!r} of "
                            f"system {where!r}, which nothing feeds")
            continue
        element, var = start
        label = f"connection {'/'.join(element)}.{var} -> {comp}.{conn}"
        steps = []  # from the output to the input: per connection, units, transformation
        nodes = [start, *reversed(path)]
        carried = unit_of(start)  # a connector that declares no unit carries its feed's
        for dst in nodes[1:]:
            element_, suppress = hops[dst]
            units, carried = (carried, unit_of(dst) or carried), unit_of(dst) or carried
            if not suppress and all(units) and units[0] != units[1]:
                if defs is None:
                    defs = _units(root, [description(s) for s in
                                         dict.fromkeys(s for s, _ in components.values())])
                missing = [u for u in units if u not in defs]
                if missing:
                    problems.append(f"{label}: unit {missing[0]!r} is not defined (neither in "
                                    "the SSD's Units nor in the FMUs' UnitDefinitions); "
                                    f"expected a definition to convert {units[0]!r} to "
                                    f"{units[1]!r}")
                    continue
                try:
                    steps.append(conversion(defs[units[0]], defs[units[1]], label))
                except ConfigurationError as e:
                    problems += e.problems
            steps.append(_transformation(element_, label, problems))
        try:
            transform = _composed([s for s in steps if s is not None and s != Linear()])
        except ConfigurationError as e:
            problems.append(f"{label}: {e}")
            continue
        connections.append((f"{'/'.join(element)}.{var}", f"{comp}.{conn}", transform))
    if problems:
        raise ConfigurationError(problems)
    return SSPSystem(components, connections, _experiment(root))


def _mappings(root: ET.Element, archive: Path, problems: list[str]) -> dict[tuple, list]:
    """Each element's parameter mappings (``ssd:ParameterMapping``, inline or by ``source``
    from the archive; fmpy's reader drops inline ones and mapping transformations): by the
    element's path, one list per parameter binding, in order, of ``(source, target,
    transformation)``."""
    out: dict[tuple, list] = {}
    tag = f"{{{NS['ssd']}}}System"

    def entries(binding: ET.Element, where: str) -> list:
        found = []
        for m in binding.iterfind("ssd:ParameterMapping", NS):
            mapping = m.find("ssm:ParameterMapping", NS)
            if m.get("source"):
                try:
                    with zipfile.ZipFile(archive) as zf:
                        mapping = ET.fromstring(zf.read(m.get("source")))
                except (KeyError, ET.ParseError) as e:
                    problems.append(f"{where}: parameter mapping {m.get('source')!r} cannot be "
                                    f"read ({e}); expected an .ssm file beside the SSD")
                    continue
            for e in [] if mapping is None else mapping.iterfind("ssm:MappingEntry", NS):
                label = f"{where}: parameter mapping {e.get('source')!r} -> {e.get('target')!r}"
                found.append((e.get("source"), e.get("target"),
                              _transformation(e, label, problems)))
        return found

    def walk(element: ET.Element, path: tuple) -> None:
        out[path] = [entries(b, f"parameter binding of {'.'.join(path) or 'the system'!r}")
                     for b in element.iterfind("ssd:ParameterBindings/ssd:ParameterBinding", NS)]
        for el in element.iterfind("ssd:Elements/*", NS):
            if el.tag == tag:
                walk(el, path + (el.get("name"),))
            else:
                out[path + (el.get("name"),)] = [
                    entries(b, f"parameter binding of {el.get('name')!r}")
                    for b in el.iterfind("ssd:ParameterBindings/ssd:ParameterBinding", NS)]

    walk(root.find("ssd:System", NS), ())
    return out


def _binding_values(element, mappings: list, problems: list[str]) -> list[dict]:
    """The start values of an element's parameter bindings (fmpy's reading of their
    parameter sets), each renamed and transformed by its mapping (:func:`_mappings`): a
    mapped parameter is bound to its entry's target, the others by their own names less the
    binding's prefix."""
    out = []
    for b, mapping in zip(element.parameterBindings, mappings):
        if b.type not in (None, "application/x-ssp-parameter-set"):
            problems.append(f"parameter binding of {element.name!r} has type {b.type!r}; "
                            "only parameter sets are supported")
            continue
        prefix = b.prefix or ""
        for ps in b.parameterValues:
            raw = {p.name: _value(p.type, p.value) for p in ps.parameters}
            values = {n[len(prefix):] if n.startswith(prefix) else n: v for n, v in raw.items()
                      if n not in {s for s, _, _ in mapping}}
            for source, target, transform in mapping:
                where = f"parameter binding of {element.name!r}: mapping {source!r}"
                if source not in raw:
                    problems.append(f"{where} names no parameter of its parameter set "
                                    f"({', '.join(raw) or 'none'})")
                elif isinstance(transform, NamedMapping):
                    problems.append(f"{where}: an enumeration mapping applies to connections "
                                    "only here; expected a linear or a value mapping")
                else:
                    try:
                        values[target] = raw[source] if transform is None else \
                            transform(raw[source])
                    except (UnmappedValueError, TypeError) as e:
                        problems.append(f"{where}: {e}")
            out.append(values)
    return out


def load_ssp(path: str | Path, extract_to: str | Path, fmu_log: bool = False,
             max_extract: int = MAX_EXTRACT, **overrides) -> tuple[System, Settings]:
    """A validated :class:`System` and its :class:`Settings` from an SSP file.

    ``fmu_log`` turns every FMU's debug logging on (echoed to stderr); ``max_extract`` is
    :func:`read_ssp`'s.

    ``overrides`` (``start_time``, ``stop_time``, ``step``, ``algorithm``, ``record``; ``None``
    values ignored) take precedence over the file's ``DefaultExperiment`` and annotation.

    Raises
    ------
    ConfigurationError
        As :func:`read_ssp`, and when no communication step is known.
    """
    ssp = read_ssp(path, extract_to, max_extract)
    exp = {**ssp.experiment, **{k: v for k, v in overrides.items() if v is not None}}
    if "step" not in exp:
        raise ConfigurationError(f"{Path(path).name} gives no communication step (SSP 1.0 has "
                                 "no field for it); pass one (cosim run --step)")
    comps, problems = [], []
    for name, (src, start) in ssp.components.items():
        try:
            comps.append(load_fmu(name, src, start, fmu_log=fmu_log))
        except ConfigurationError as e:
            problems += e.problems
        except Exception as e:  # noqa: BLE001 - FMUError
            problems.append(str(e))
    if problems:
        for c in comps:
            c.terminate()
        raise ConfigurationError(problems)
    system = System(comps, ssp.connections)
    settings = Settings(stop_time=float(exp.get("stop_time", 1.0)), step=float(exp["step"]),
                        start_time=float(exp.get("start_time", 0.0)),
                        algorithm=str(exp.get("algorithm", "jacobi")),
                        record=exp.get("record"))
    return system, settings
