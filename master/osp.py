"""Open Simulation Platform system structures (``OspSystemStructure.xml``, libcosim's format) as
runnable systems.

A structure names its simulators (FMUs, ``source`` resolved relative to the file), their
initial values (``Real``, ``Integer``, ``Boolean``, ``String``), the variable connections
between them and the experiment: ``StartTime``, ``EndTime``, ``BaseStepSize``, and
``Algorithm``, of which the master runs ``fixedStep`` (every simulator at the base step,
Jacobi as libcosim's fixed-step algorithm). A ``VariableConnection`` names two variables without
an order: the one that is an output drives the one that is an input, as libcosim reads it.

What the master does not run is refused, naming the element: another algorithm (``ecco``),
a simulator ``stepSize`` other than the base step (multi-rate), functions and signal or
group connections (which need OSP's model descriptions). The file is checked against the
structure of the OSP schema (version 0.1) element by element, so a file that is not valid
gets one line naming the element and what was expected.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path
from urllib.parse import unquote, urlparse
from urllib.request import url2pathname

from master.cosim import Settings
from master.errors import ConfigurationError
from master.fmu import load_fmu
from master.system import System

NS = "http://opensimulationplatform.com/MSMI/OSPSystemStructure"
#: The top-level elements of a structure, in the schema's order.
TOP = ("StartTime", "EndTime", "BaseStepSize", "Algorithm", "Simulators", "Functions",
       "Connections", "EccoConfiguration")
#: Elements of the schema the master does not run, and why.
NOT_RUN = {"Functions": "functions (LinearTransformation, Sum, VectorSum) are not run by this "
                        "master",
           "EccoConfiguration": "the ecco algorithm is not run by this master",
           "SignalConnection": "signal connections (to functions) are not run by this master",
           "VariableGroupConnection": "variable groups need OSP model descriptions, which "
                                      "this master does not read",
           "SignalGroupConnection": "signal groups (to functions) are not run by this master"}


def _tag(element: ET.Element) -> str:
    """An element's name without its namespace (``None`` for one outside OSP's)."""
    ns, _, name = element.tag[1:].partition("}")
    return name if ns == NS else f"{{{ns}}}{name}" if name else element.tag


def _number(text: str | None, where: str, problems: list[str], kind=float):
    """``text`` as a finite number of ``kind``, or a problem naming ``where``."""
    try:
        value = kind(text.strip()) if kind is int else float(text)
        if kind is float and not math.isfinite(value):
            raise ValueError
        return value
    except (ValueError, AttributeError, TypeError):
        expected = "an integer" if kind is int else "a finite number"
        problems.append(f"{where} = {text!r}; expected {expected}")
        return None


def _initial(value: ET.Element, where: str, problems: list[str]):
    """The value of an ``InitialValue``: its one typed child's ``value``."""
    typed = list(value)
    if len(typed) != 1 or _tag(typed[0]) not in ("Real", "Integer", "Boolean", "String"):
        problems.append(f"{where}: expected one of Real, Integer, Boolean, String; got "
                        f"{[_tag(t) for t in typed]}")
        return None
    kind, text = _tag(typed[0]), typed[0].get("value")
    if text is None:
        problems.append(f"{where}/{kind}: the attribute 'value' is missing")
        return None
    if kind == "Real":
        return _number(text, f"{where}/Real value", problems)
    if kind == "Integer":
        return _number(text, f"{where}/Integer value", problems, int)
    if kind == "Boolean":
        flag = {"true": True, "1": True, "false": False, "0": False}.get(text.strip())
        if flag is None:
            problems.append(f"{where}/Boolean value = {text!r}; expected true, false, 1 or 0")
        return flag
    if "\x00" in text:
        problems.append(f"{where}/String value holds a NUL character")
        return None
    return text


def read_osp(path: str | Path) -> tuple[dict, list, dict]:
    """Read a structure: simulators (name -> FMU path and initial values), variable
    connections (pairs of ``"simulator.variable"``, unordered) and the experiment.

    Raises
    ------
    ConfigurationError
        Listing every problem: not XML, not an OSP structure of version 0.1, an element the
        schema does not allow where it stands (naming it and what was expected), a missing
        attribute, a value of the wrong type, two simulators of one name or one unsafe as a
        trace column, a missing FMU, what the master does not run (module docstring).
    """
    path = Path(path)
    name = path.name
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as e:
        raise ConfigurationError(f"OSP system structure {name}: not readable XML: {e}") \
            from None
    if _tag(root) != "OspSystemStructure":
        raise ConfigurationError(f"{name}: the root element is {_tag(root)!r}; expected "
                                 f"OspSystemStructure in the namespace {NS}")
    problems: list[str] = []
    if root.get("version") != "0.1":
        problems.append(f"{name}: OspSystemStructure version = {root.get('version')!r}; "
                        "expected '0.1'")
    exp: dict = {}
    simulators: dict[str, tuple[Path, dict]] = {}
    steps: dict[str, float] = {}  # a simulator's own stepSize
    connections: list[tuple[str, str]] = []
    last = -1
    for child in root:
        tag = _tag(child)
        if tag not in TOP:
            problems.append(f"{name}: element {tag!r} is not allowed in OspSystemStructure; "
                            f"expected {', '.join(TOP)}")
            continue
        if TOP.index(tag) <= last:
            problems.append(f"{name}: element {tag!r} is out of place (twice, or after "
                            f"{TOP[last]}); expected the order {', '.join(TOP)}")
        last = max(last, TOP.index(tag))
        where = f"{name}: {tag}"
        if tag in NOT_RUN:
            problems.append(f"{where}: {NOT_RUN[tag]}")
        elif tag in ("StartTime", "EndTime", "BaseStepSize"):
            key = {"StartTime": "start_time", "EndTime": "stop_time", "BaseStepSize": "step"}
            exp[key[tag]] = _number(child.text, where, problems)
        elif tag == "Algorithm":
            if (child.text or "").strip() != "fixedStep":
                problems.append(f"{where} = {(child.text or '').strip()!r}; expected fixedStep "
                                "(the one algorithm this master runs)")
        elif tag == "Simulators":
            _simulators(child, path, simulators, steps, problems)
        else:
            _connections(child, name, connections, problems)
    if problems:
        raise ConfigurationError(problems)
    for sim, (fmu, _) in simulators.items():
        step = steps.get(sim)
        if step is not None and exp.get("step") is not None and \
                not math.isclose(step, exp["step"], rel_tol=1e-12):
            problems.append(f"{name}: Simulator {sim!r} stepSize = {step:g} differs from "
                            f"BaseStepSize = {exp['step']:g}; expected every simulator at the "
                            "base step (this master is single-rate)")
        if not fmu.is_file():
            problems.append(f"{name}: Simulator {sim!r} source {str(fmu)!r} not found")
    if problems:
        raise ConfigurationError(problems)
    return simulators, connections, exp


def _simulators(element: ET.Element, path: Path, out: dict, steps: dict,
                problems: list[str]) -> None:
    """Each ``Simulator`` of ``Simulators`` into ``out`` (its ``stepSize`` into ``steps``)."""
    name = path.name
    for sim in element:
        if _tag(sim) != "Simulator":
            problems.append(f"{name}: element {_tag(sim)!r} is not allowed in Simulators; "
                            "expected Simulator")
            continue
        label, source = sim.get("name"), sim.get("source")
        where = f"{name}: Simulator {label!r}"
        if not label or not source:
            problems.append(f"{where}: the attributes 'name' and 'source' are required; got "
                            f"{sorted(sim.attrib)}")
            continue
        if any(c in label for c in "./\\") or any(ord(c) < 32 for c in label):
            problems.append(f"{where}: the name is not safe as a trace column or a file name; "
                            "expected no '.', '/', '\\' or control characters")
            continue
        if label in out:
            problems.append(f"{where}: two simulators are named {label!r}; expected unique "
                            "names")
            continue
        fmu = _source(source, path.parent, where, problems)
        if fmu is None:
            continue
        start: dict = {}
        if sim.get("stepSize") is not None:
            steps[label] = _number(sim.get("stepSize"), f"{where} stepSize", problems)
        for values in sim:
            if _tag(values) != "InitialValues":
                problems.append(f"{where}: element {_tag(values)!r} is not allowed in "
                                "Simulator; expected InitialValues")
                continue
            for value in values:
                variable = value.get("variable")
                if _tag(value) != "InitialValue" or not variable:
                    problems.append(f"{where}: InitialValues holds {_tag(value)!r} "
                                    f"{dict(value.attrib)}; expected InitialValue elements "
                                    "with a 'variable'")
                    continue
                if variable in start:
                    problems.append(f"{where}: the initial value of {variable!r} is given "
                                    "twice; expected it once")
                    continue
                v = _initial(value, f"{where}: InitialValue {variable!r}", problems)
                if v is not None:
                    start[variable] = v
        out[label] = (fmu, start)


def _source(uri: str, base: Path, where: str, problems: list[str]) -> Path | None:
    """A simulator's ``source`` (an ``xs:anyURI``) as a file: a path relative to the
    structure's folder (percent-escapes decoded) or absolute, or a ``file:`` URI; another
    scheme (libcosim's ``proxyfmu:``, ``http:``) is a problem naming it."""
    parsed = urlparse(uri)
    if parsed.scheme == "file":
        return Path(url2pathname(unquote(parsed.path)))
    if parsed.scheme and len(parsed.scheme) > 1:  # one letter: a Windows drive
        problems.append(f"{where}: source {uri!r} uses the scheme {parsed.scheme!r}; expected "
                        "a file path or a file: URI")
        return None
    return base / unquote(uri)


def _connections(element: ET.Element, name: str, out: list, problems: list[str]) -> None:
    """Each ``VariableConnection`` of ``Connections`` into ``out`` as two endpoints."""
    for conn in element:
        tag = _tag(conn)
        if tag in NOT_RUN:
            problems.append(f"{name}: {tag}: {NOT_RUN[tag]}")
            continue
        if tag != "VariableConnection":
            problems.append(f"{name}: element {tag!r} is not allowed in Connections; expected "
                            "VariableConnection")
            continue
        ends = [(v.get("simulator"), v.get("name")) for v in conn if _tag(v) == "Variable"]
        if len(ends) != 2 or len(list(conn)) != 2 or not all(s and n for s, n in ends):
            problems.append(f"{name}: VariableConnection {ends}: expected two Variable "
                            "elements, each with 'simulator' and 'name'")
            continue
        out.append(tuple(f"{s}.{n}" for s, n in ends))


def load_osp(path: str | Path, fmu_log: bool = False, **overrides) -> tuple[System, Settings]:
    """A validated :class:`System` and its :class:`Settings` from an OSP structure.

    ``overrides`` (``start_time``, ``stop_time``, ``step``; ``None`` values ignored) take
    precedence over the file's; ``algorithm`` is the master's (Jacobi unless given).

    Raises
    ------
    ConfigurationError
        As :func:`read_osp`; for a connection between two variables neither of which is an
        output driving an input (naming both and what they are); when no step or stop time
        is known.
    """
    simulators, pairs, exp = read_osp(path)
    exp = {**{k: v for k, v in exp.items() if v is not None},
           **{k: v for k, v in overrides.items() if v is not None}}
    name = Path(path).name
    missing = [f"{name} gives no {tag}; pass {option}" for key, tag, option in
               (("step", "BaseStepSize", "--step"), ("stop_time", "EndTime", "--stop-time"))
               if key not in exp]
    if missing:
        raise ConfigurationError(missing)
    comps, problems = {}, []
    for sim, (fmu, start) in simulators.items():
        try:
            comps[sim] = load_fmu(sim, fmu, start, fmu_log=fmu_log)
        except ConfigurationError as e:
            problems += e.problems
        except Exception as e:  # noqa: BLE001 - FMUError
            problems.append(str(e))
    connections = []
    for a, b in pairs if not problems else []:
        role = [_role(comps, end) for end in (a, b)]
        if role == ["output", "input"]:
            connections.append((a, b))
        elif role == ["input", "output"]:
            connections.append((b, a))
        else:
            problems.append(f"{name}: VariableConnection joins {a} ({role[0]}) and {b} "
                            f"({role[1]}); expected an output and an input")
    if problems:
        for c in comps.values():
            c.terminate()
        raise ConfigurationError(problems)
    system = System(list(comps.values()), connections)
    settings = Settings(stop_time=float(exp["stop_time"]), step=float(exp["step"]),
                        start_time=float(exp.get("start_time", 0.0)),
                        algorithm=str(exp.get("algorithm", "jacobi")))
    return system, settings


def _role(comps: dict, end: str) -> str:
    """What ``simulator.variable`` is: ``"output"``, ``"input"``, another causality, or
    that it or its simulator does not exist."""
    sim, _, var = end.partition(".")
    comp = comps.get(sim)
    if comp is None:
        return f"no simulator {sim!r}"
    if var in comp.outputs:
        return "output"
    if var in comp.inputs:
        return "input"
    element = getattr(comp, "elements", {}).get(var)
    return element.causality if element is not None else "no such variable"
