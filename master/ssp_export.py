"""SSP 1.0 export: a system file of FMUs as an ``.ssp`` archive (``SystemStructure.ssd`` and
``resources/*.fmu``) that other SSP tools load: the FMUs' connectors, the start values as a
parameter set, the connections with their transformations (:mod:`master.transform`, written
as the ``ssc:*Transformation`` elements :mod:`master.ssp` reads back), and the experiment,
with the step and the algorithm in the annotation SSP 1.0 leaves room for.
"""

from __future__ import annotations

import tempfile
import tomllib
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

from fmpy import read_model_description

from master.errors import ConfigurationError
from master.fmu import load_fmu
from master.outdir import replaced
from master.ssp import ANNOTATION, FMU_TYPE, NS, SSP_TYPES
from master.transform import KINDS, Linear, NamedMapping, from_table


def _write_transformation(connection: ET.Element, transform, q) -> None:
    """Write a :mod:`master.transform` object as the connection's ``ssc:*Transformation``."""
    if isinstance(transform, Linear):
        ET.SubElement(connection, q("ssc", KINDS["linear"]),
                      {"factor": repr(transform.factor), "offset": repr(transform.offset)})
        return
    kind = "enumeration" if isinstance(transform, NamedMapping) else transform.kind
    element = ET.SubElement(connection, q("ssc", KINDS[kind]))
    text = (lambda v: "true" if v else "false") if kind == "boolean" else str
    table = transform.names if isinstance(transform, NamedMapping) else transform.table
    for source, target in table.items():
        ET.SubElement(element, q("ssc", "MapEntry"), {"source": text(source),
                                                      "target": text(target)})


def export_ssp(system_file: str | Path, out: str | Path, overwrite: bool = False) -> Path:
    """Write the system file's FMUs, connections, start values and experiment as an SSP 1.0
    archive (``SystemStructure.ssd`` + ``resources/*.fmu``) that other SSP tools can load;
    written beside ``out`` and renamed onto it when complete.

    Raises
    ------
    ConfigurationError
        For a component that is not an FMU (a Python slave or a CSV input has no SSP form),
        a missing FMU or a connection that names no component; for ``out`` naming one of the
        export's inputs (the system file, an FMU) or a symbolic link, or an existing file
        without ``overwrite``.
    """
    system_file, out = Path(system_file), Path(out)
    try:
        data = tomllib.loads(system_file.read_text())
    except (OSError, tomllib.TOMLDecodeError) as e:
        raise ConfigurationError(f"system file {str(system_file)!r}: {e}") from None
    comps = data.get("components", {})
    problems = [f"component {n!r} is not an FMU ({', '.join(k for k in s if k != 'parameters')})"
                f"; only FMUs can be exported to SSP" for n, s in comps.items() if "fmu" not in s]
    for n, s in comps.items():
        if "fmu" in s and not (system_file.parent / s["fmu"]).is_file():
            problems.append(f"component {n!r}: FMU {s['fmu']!r} not found")
    if not comps:
        problems.append(f"system file {system_file.name} has no components to export")
    if problems:
        raise ConfigurationError(problems)
    ET.register_namespace("ssd", NS["ssd"])
    ET.register_namespace("ssc", NS["ssc"])
    ET.register_namespace("ssv", NS["ssv"])
    ET.register_namespace("cosim", NS["cosim"])
    q = lambda ns, tag: f"{{{NS[ns]}}}{tag}"  # noqa: E731
    root = ET.Element(q("ssd", "SystemStructureDescription"),
                      {"version": "1.0", "name": system_file.stem})
    system = ET.SubElement(root, q("ssd", "System"), {"name": system_file.stem})
    elements = ET.SubElement(system, q("ssd", "Elements"))
    sources: dict[Path, str] = {}
    for name, spec in comps.items():
        fmu = (system_file.parent / spec["fmu"]).resolve()
        src = sources.setdefault(fmu, f"resources/{fmu.stem}-{len(sources)}.fmu")
        md = read_model_description(str(fmu), validate=False)
        comp = ET.SubElement(elements, q("ssd", "Component"),
                             {"name": name, "type": FMU_TYPE, "source": src})
        conns = ET.SubElement(comp, q("ssd", "Connectors"))
        for v in md.modelVariables:
            kind = v.causality if v.causality in ("input", "output", "parameter") else None
            if kind and v.type in SSP_TYPES and not getattr(v, "dimensions", None):
                c = ET.SubElement(conns, q("ssd", "Connector"), {"name": v.name, "kind": kind})
                ET.SubElement(c, q("ssc", SSP_TYPES[v.type]))
        # the loader's own checks: unknown names, aliases given twice, types not coerced
        params = load_fmu(name, fmu, spec.get("parameters", {})).start_values
        if params:
            types = {v.name: SSP_TYPES.get(v.type, "Real") for v in md.modelVariables}
            bindings = ET.SubElement(comp, q("ssd", "ParameterBindings"))
            pv = ET.SubElement(ET.SubElement(bindings, q("ssd", "ParameterBinding")),
                               q("ssd", "ParameterValues"))
            pset = ET.SubElement(pv, q("ssv", "ParameterSet"),
                                 {"version": "1.0", "name": f"{name}-parameters"})
            plist = ET.SubElement(pset, q("ssv", "Parameters"))
            for pname, value in params.items():
                kind = types[pname]
                text = {"Boolean": lambda v: "true" if v else "false",
                        "Integer": str, "Real": repr, "Binary": bytes.hex}.get(kind, str)(value)
                p = ET.SubElement(plist, q("ssv", "Parameter"), {"name": pname})
                ET.SubElement(p, q("ssv", kind), {"value": text})
    links = data.get("connections", [])
    connections = ET.SubElement(system, q("ssd", "Connections")) if links else None
    for i, c in enumerate(links):
        try:
            (se, sc), (ee, ec) = (str(c[k]).split(".", 1) for k in ("from", "to"))
        except (KeyError, ValueError):
            raise ConfigurationError(f"connections[{i}] needs 'from' and 'to' as "
                                     "'component.variable'") from None
        element = ET.SubElement(connections, q("ssd", "Connection"), {
            "startElement": se, "startConnector": sc, "endElement": ee, "endConnector": ec})
        if "transformation" in c:
            _write_transformation(element, from_table(c["transformation"],
                                                      f"connections[{i}].transformation"), q)
    exp = data.get("experiment", {})
    de = ET.SubElement(root, q("ssd", "DefaultExperiment"), {
        "startTime": repr(float(exp.get("start_time", 0.0))),
        "stopTime": repr(float(exp.get("stop_time", 1.0)))})
    ann = ET.SubElement(ET.SubElement(de, q("ssd", "Annotations")), q("ssc", "Annotation"),
                        {"type": ANNOTATION})
    attrs = {"step": repr(float(exp.get("step", 0.01))),
             "algorithm": str(exp.get("algorithm", "jacobi"))}
    if exp.get("record"):
        attrs["record"] = " ".join(exp["record"])
    ET.SubElement(ann, q("cosim", "Experiment"), attrs)
    inputs = (system_file, *sources)
    with tempfile.TemporaryDirectory() as tmp, \
            replaced(out, overwrite, "--ssp", inputs) as staged:
        ssd = Path(tmp) / "SystemStructure.ssd"
        ET.ElementTree(root).write(ssd, xml_declaration=True, encoding="UTF-8")
        with zipfile.ZipFile(staged, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.write(ssd, "SystemStructure.ssd")
            for fmu, src in sources.items():
                zf.write(fmu, src)
    return out
