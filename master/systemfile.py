"""System files (TOML) for ``cosim run``: components, parameters, connections, experiment.

.. code-block:: toml

    [experiment]
    start_time = 0.0
    stop_time = 2.0
    step = 0.01
    algorithm = "gauss-seidel"     # or "jacobi"
    record = ["plant.x3"]          # optional; default every output

    [components.plant]
    fmu = "plant.fmu"              # path relative to this file
    parameters = { k = 2.0 }       # start values

    [components.ctrl]
    python = "mypkg.ctrl:Controller"   # module:Class, constructed as Class(name, **parameters)
    parameters = { gain = 3.0 }

    [components.plant_in]
    csv = "plant_in.csv"           # cross-check input file; outputs named after its columns

    [[connections]]
    from = "plant.y"
    to = "ctrl.y"
    transformation = { kind = "linear", factor = 3.6 }   # optional (master.transform)
"""

from __future__ import annotations

import importlib
import re
import tomllib
from pathlib import Path

import numpy as np

from master.component import Component, Port, PythonSlave
from master.cosim import Settings
from master.errors import ConfigurationError
from master.fmu import load_fmu
from master.system import System
from master.transform import from_table


def _parse(text: str, kind: str):
    """One CSV field as a value of ``kind``, exactly (no float detour for integers) and
    strictly (Python's ``1_000`` is no CSV number; a real input is never NaN)."""
    if kind in ("real", "integer") and "_" in text:
        raise ValueError(text)
    if kind == "real":
        value = float(text)
        if value != value:
            raise ValueError(text)
        return value
    if kind == "integer":
        return int(text)
    if kind == "boolean":
        value = {"0": False, "1": True, "false": False, "true": True}.get(text.strip().lower())
        if value is None:
            raise ValueError(text)
        return value
    if kind == "binary":
        return bytes.fromhex(text)
    return text


class CSVInput(PythonSlave):
    """Source slave playing a cross-check input CSV (``time`` first, one column per input).

    A CSV cannot say whether ``1`` is a real, an integer or a boolean: each column takes the
    type of the input it feeds (:meth:`adopt`) and is parsed exactly for it (64-bit integers
    included; strings as CSV fields, quoted or not; binaries as hex). Real columns are
    interpolated linearly, the others held (previous value), as fmpy's own input handling
    does. The time column must not go backwards (a repeated time is a step change).
    """

    def __init__(self, name: str, path: str | Path):
        import csv

        label = f"input file {str(path)!r} of component {name!r}"
        try:
            with open(path, newline="", encoding="utf-8-sig") as f:  # a BOM is tolerated
                rows = [r for r in csv.reader(f, skipinitialspace=True) if r]
        except (OSError, UnicodeDecodeError, csv.Error) as e:
            raise ConfigurationError(f"{label} cannot be read: {e}") from None
        if not rows or rows[0][0] != "time":
            raise ConfigurationError(f"{label} has no 'time' first column")
        header, body = rows[0], rows[1:]
        twice = sorted({c for c in header if header.count(c) > 1})
        if twice:
            raise ConfigurationError(f"{label}: column(s) {twice} appear twice in the header; "
                                     "expected one column per input")
        bad = [i + 2 for i, r in enumerate(body) if len(r) != len(header)]
        if bad or not body:
            raise ConfigurationError(f"{label}: " + (f"row {bad[0]} has a different number of "
                                     f"fields than the header ({len(header)})" if bad else
                                     "has no rows"))
        super().__init__(name)
        self.text = {c: [r[i] for r in body] for i, c in enumerate(header)}
        try:
            self.times = np.array([float(v) for v in self.text["time"]])
        except ValueError as e:
            raise ConfigurationError(f"{label}: column 'time' has a value that is not a "
                                     f"number: {e}") from None
        back = np.nonzero(np.diff(self.times) < 0)[0]
        if len(back) or not np.all(np.isfinite(self.times)):
            where = f"row {back[0] + 3}" if len(back) else "a non-finite value"
            raise ConfigurationError(f"{label}: column 'time' goes backwards at {where}; "
                                     "expected non-decreasing times")
        self.time = 0.0
        self.values: dict[str, list] = {}
        for col in header[1:]:
            try:
                self._set(col, "real")
            except ValueError:
                self._set(col, "string")

    def _set(self, column: str, kind: str, unsigned: bool = False) -> None:
        self.values[column] = [_parse(v, kind) for v in self.text[column]]
        self.outputs[column] = Port(column, kind, unsigned=unsigned)
        if kind == "real":
            self.values[column] = np.array(self.values[column], float)

    def adopt(self, column: str, port: Port) -> str | None:
        """Give ``column`` the type of the input ``port`` it feeds; a problem message when a
        value does not fit."""
        port_type = port.type
        names = {"integer": "an integer", "boolean": "0, 1, true or false",
                 "binary": "a hex string", "real": "a number", "string": "a string"}
        if port_type not in names:
            return f"column {column!r} of {self.name!r} feeds an input of type {port_type}, " \
                   "which a CSV column cannot carry"
        try:
            self._set(column, port_type, port.unsigned)
        except ValueError:
            bad = next(v for v in self.text[column] if not _fits(v, port_type))
            return f"column {column!r} of {self.name!r} feeds an input of type {port_type} " \
                   f"but has the value {bad!r}; expected {names[port_type]}"
        return None

    def setup(self, t0: float) -> None:
        """Start the clock."""
        self.time = t0

    def get_outputs(self) -> dict:
        """Values at the current time."""
        out = {}
        i = max(0, int(np.searchsorted(self.times, self.time, side="right")) - 1)
        for col, port in self.outputs.items():
            y = self.values[col]
            out[col] = float(np.interp(self.time, self.times, y)) if port.type == "real" \
                else y[i]
        return out

    def do_step(self, t: float, h: float) -> None:
        """Advance the clock."""
        self.time = t + h


def _fits(text: str, kind: str) -> bool:
    try:
        _parse(text, kind)
    except ValueError:
        return False
    return True


def _python_component(name: str, spec: str, params: dict):
    module, _, cls = spec.partition(":")
    if not cls:
        raise ConfigurationError(f"component {name!r}: python = {spec!r} must be 'module:Class'")
    try:
        obj = getattr(importlib.import_module(module), cls)
    except (ImportError, AttributeError) as e:
        raise ConfigurationError(f"component {name!r}: cannot load {spec!r}: {e}") from None
    if not (isinstance(obj, type) and issubclass(obj, Component)):
        raise ConfigurationError(f"component {name!r}: python = {spec!r} is a "
                                 f"{type(obj).__name__}; expected a master.Component subclass")
    try:
        return obj(name, **params)
    except Exception as e:  # noqa: BLE001 - the user's constructor: one line, named
        raise ConfigurationError(f"component {name!r}: {spec} could not be constructed: "
                                 f"{type(e).__name__}: {e}") from None


def _type_csv_columns(comps: list, conns: list[tuple]) -> list[str]:
    """Each CSV column adopts the type of the input it is connected to."""
    by_name = {c.name: c for c in comps}
    problems = []
    for src, dst, *_ in conns:
        (sc, _, col), (dc, _, var) = (str(src).partition("."), str(dst).partition("."))
        csv, target = by_name.get(sc), by_name.get(dc)
        if isinstance(csv, CSVInput) and col in csv.outputs and target is not None \
                and var in target.inputs:
            problem = csv.adopt(col, target.inputs[var])
            if problem:
                problems.append(problem)
    return problems


FMU_KEYS = ("interface", "solver", "rtol", "max_step")
#: Names that may become file names: letters, digits, '_' and '-'.
NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_-]*")


def _table(data: dict, key: str, problems: list[str]) -> dict:
    value = data.get(key, {})
    if not isinstance(value, dict):
        problems.append(f"{key} = {value!r} is invalid; expected a [{key}] table")
        return {}
    return value


def load_system(path: str | Path, fmu_log: bool = False) -> tuple[System, Settings]:
    """Read a system file into a validated :class:`System` and its :class:`Settings`.

    ``fmu_log`` turns every FMU's debug logging on (echoed to stderr).

    Raises
    ------
    ConfigurationError
        Listing every problem of the file (unknown keys, missing FMUs, bad connections).
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigurationError(f"system file {str(path)!r} does not exist")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError as e:
        raise ConfigurationError(f"system file {path}: not UTF-8 text ({e.reason} at byte "
                                 f"{e.start})") from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigurationError(f"system file {path}: not valid TOML: {e}") from None
    except RecursionError:
        raise ConfigurationError(f"system file {path}: arrays or tables nested too deeply "
                                 "to read; expected a system description") from None
    problems = [f"unknown key {k!r} in {path.name}; expected experiment, components, "
                "connections" for k in data if k not in ("experiment", "components",
                                                           "connections")]
    exp = _table(data, "experiment", problems)
    allowed = {"start_time", "stop_time", "step", "algorithm", "order", "record"}
    problems += [f"unknown key experiment.{k}; expected one of {sorted(allowed)}"
                 for k in exp if k not in allowed]
    components = _table(data, "components", problems)
    if not components and isinstance(data.get("components", {}), dict):
        problems.append(f"system file {path.name} has no components; expected at least one "
                        "[components.NAME] table")
    comps = []
    for name, spec in components.items():
        if not NAME.fullmatch(name):
            problems.append(f"component name {name!r} is invalid; expected letters, digits, "
                            "'_' and '-'")
            continue
        if not isinstance(spec, dict):
            problems.append(f"component {name!r} must be a table; got {spec!r}")
            continue
        keys = set(spec) - {"fmu", "python", "csv", "parameters", *FMU_KEYS}
        if keys:
            problems.append(f"component {name!r} has unknown keys {sorted(keys)}")
        kinds = [k for k in ("fmu", "python", "csv") if k in spec]
        if len(kinds) != 1:
            problems.append(f"component {name!r} needs exactly one of fmu, python, csv")
            continue
        if not isinstance(spec[kinds[0]], str) or not spec[kinds[0]]:
            problems.append(f"component {name!r}: {kinds[0]} = {spec[kinds[0]]!r} is invalid; "
                            "expected a non-empty string")
            continue
        params = spec.get("parameters", {})
        if not isinstance(params, dict):
            problems.append(f"component {name!r}: parameters = {params!r} is invalid; "
                            "expected a table")
            continue
        extra = [k for k in FMU_KEYS if k in spec]
        if extra and "fmu" not in spec:
            problems.append(f"component {name!r}: {', '.join(extra)} apply to FMUs only")
            continue
        if "csv" in spec and params:
            problems.append(f"component {name!r}: a csv component takes no parameters")
            continue
        try:
            if "fmu" in spec:
                comps.append(load_fmu(name, path.parent / spec["fmu"], params, fmu_log=fmu_log,
                                      **{k: spec[k] for k in extra}))
            elif "python" in spec:
                comps.append(_python_component(name, spec["python"], params))
            else:
                comps.append(CSVInput(name, path.parent / spec["csv"]))
        except ConfigurationError as e:
            problems += e.problems
        except Exception as e:  # noqa: BLE001 - FMUError and a user's constructor errors
            problems.append(str(e))
    conns = []
    links = data.get("connections", [])
    if not isinstance(links, list):
        problems.append(f"connections = {links!r} is invalid; expected [[connections]] tables")
        links = []
    for i, c in enumerate(links):
        if not isinstance(c, dict) or not {"from", "to"} <= set(c) <= {"from", "to",
                                                                        "transformation"}:
            got = sorted(c) if isinstance(c, dict) else repr(c)
            problems.append(f"connections[{i}] needs 'from' and 'to' (and optionally "
                            f"'transformation'); got {got}")
            continue
        sides = [c["from"], c["to"]]
        if not all(isinstance(v, str) or (isinstance(v, list) and v
                                          and all(isinstance(e, str) for e in v))
                   for v in sides):
            problems.append(f"connections[{i}]: from = {c['from']!r}, to = {c['to']!r}; "
                            "expected 'component.variable' strings or lists of them")
            continue
        if "transformation" not in c:
            conns.append((c["from"], c["to"]))
            continue
        try:
            conns.append((c["from"], c["to"], from_table(c["transformation"],
                                                         f"connections[{i}].transformation")))
        except ConfigurationError as e:
            problems += e.problems
    problems += _type_csv_columns(comps, conns)
    if problems:
        for c in comps:
            c.terminate()
        raise ConfigurationError(problems)
    system = System(comps, conns)
    settings = Settings(stop_time=exp.get("stop_time", 1.0), step=exp.get("step", 0.01),
                        start_time=exp.get("start_time", 0.0),
                        algorithm=exp.get("algorithm", "jacobi"), order=exp.get("order"),
                        record=exp.get("record"))
    return system, settings
