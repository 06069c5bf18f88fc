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
"""

from __future__ import annotations

import importlib
import tomllib
from pathlib import Path

import numpy as np
from fmpy.util import read_csv

from master.component import Port, PythonSlave
from master.cosim import Settings
from master.errors import ConfigurationError
from master.fmu import load_fmu
from master.system import System


class CSVInput(PythonSlave):
    """Source slave playing a cross-check input CSV (``time`` first, one column per input).

    A CSV cannot say whether ``1`` is a real, an integer or a boolean: each column takes the
    type of the input it feeds (:meth:`adopt`). Real columns are interpolated linearly,
    integer and boolean columns held (previous value), as fmpy's own input handling does.
    """

    def __init__(self, name: str, path: str | Path):
        try:
            data = read_csv(str(path))
        except Exception as e:  # noqa: BLE001 - numpy raises several types for bad files
            raise ConfigurationError(f"input file {str(path)!r} of component {name!r} cannot "
                                     f"be read: {e}") from None
        if data.dtype.names is None or data.dtype.names[0] != "time":
            raise ConfigurationError(f"input file {str(path)!r} has no 'time' first column")
        super().__init__(name)
        self.data, self.time = data, 0.0
        for col in data.dtype.names[1:]:
            kind = data.dtype[col].kind
            self.outputs[col] = Port(col, "real" if kind == "f" else
                                     "boolean" if kind == "b" else "integer")

    def adopt(self, column: str, port_type: str) -> str | None:
        """Give ``column`` the type of the input it feeds; a problem message when its values
        do not fit (integers must be whole, booleans 0 or 1)."""
        y = np.asarray(self.data[column], float)
        if port_type == "integer" and not np.all(y == np.round(y)):
            return f"column {column!r} of {self.name!r} feeds an integer input but has " \
                   "non-integer values"
        if port_type == "boolean" and not np.all((y == 0) | (y == 1)):
            return f"column {column!r} of {self.name!r} feeds a boolean input but has values " \
                   "other than 0 and 1"
        if port_type in ("real", "integer", "boolean"):
            self.outputs[column] = Port(column, port_type)
        return None

    def setup(self, t0: float) -> None:
        """Start the clock."""
        self.time = t0

    def get_outputs(self) -> dict:
        """Values at the current time."""
        t = self.data["time"]
        out = {}
        for col, port in self.outputs.items():
            y = self.data[col]
            if port.type == "real":
                out[col] = float(np.interp(self.time, t, y))
            else:
                i = max(0, int(np.searchsorted(t, self.time, side="right")) - 1)
                out[col] = bool(y[i]) if port.type == "boolean" else int(y[i])
        return out

    def do_step(self, t: float, h: float) -> None:
        """Advance the clock."""
        self.time = t + h


def _python_component(name: str, spec: str, params: dict):
    module, _, cls = spec.partition(":")
    if not cls:
        raise ConfigurationError(f"component {name!r}: python = {spec!r} must be 'module:Class'")
    try:
        obj = getattr(importlib.import_module(module), cls)
    except (ImportError, AttributeError) as e:
        raise ConfigurationError(f"component {name!r}: cannot load {spec!r}: {e}") from None
    return obj(name, **params)


def _type_csv_columns(comps: list, conns: list[tuple[str, str]]) -> list[str]:
    """Each CSV column adopts the type of the input it is connected to."""
    by_name = {c.name: c for c in comps}
    problems = []
    for src, dst in conns:
        (sc, _, col), (dc, _, var) = (str(src).partition("."), str(dst).partition("."))
        csv, target = by_name.get(sc), by_name.get(dc)
        if isinstance(csv, CSVInput) and col in csv.outputs and target is not None \
                and var in target.inputs:
            problem = csv.adopt(col, target.inputs[var].type)
            if problem:
                problems.append(problem)
    return problems


def load_system(path: str | Path) -> tuple[System, Settings]:
    """Read a system file into a validated :class:`System` and its :class:`Settings`.

    Raises
    ------
    ConfigurationError
        Listing every problem of the file (unknown keys, missing FMUs, bad connections).
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigurationError(f"system file {str(path)!r} does not exist")
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise ConfigurationError(f"system file {path}: not valid TOML: {e}") from None
    problems = [f"unknown key {k!r} in {path.name}; expected experiment, components, "
                "connections" for k in data if k not in ("experiment", "components",
                                                           "connections")]
    exp = data.get("experiment", {})
    allowed = {"start_time", "stop_time", "step", "algorithm", "order", "record"}
    problems += [f"unknown key experiment.{k}; expected one of {sorted(allowed)}"
                 for k in exp if k not in allowed]
    comps = []
    for name, spec in data.get("components", {}).items():
        keys = set(spec) - {"fmu", "python", "csv", "parameters"}
        if keys:
            problems.append(f"component {name!r} has unknown keys {sorted(keys)}")
        kinds = [k for k in ("fmu", "python", "csv") if k in spec]
        if len(kinds) != 1:
            problems.append(f"component {name!r} needs exactly one of fmu, python, csv")
            continue
        params = spec.get("parameters", {})
        try:
            if "fmu" in spec:
                comps.append(load_fmu(name, path.parent / spec["fmu"], params))
            elif "python" in spec:
                comps.append(_python_component(name, spec["python"], params))
            else:
                comps.append(CSVInput(name, path.parent / spec["csv"]))
        except ConfigurationError as e:
            problems += e.problems
        except Exception as e:  # noqa: BLE001 - FMUError and a user's constructor errors
            problems.append(str(e))
    conns = []
    for i, c in enumerate(data.get("connections", [])):
        if set(c) != {"from", "to"}:
            problems.append(f"connections[{i}] needs exactly 'from' and 'to'; got {sorted(c)}")
            continue
        conns.append((c["from"], c["to"]))
    problems += _type_csv_columns(comps, conns)
    if problems:
        for c in comps:
            c.terminate()
        raise ConfigurationError(problems)
    system = System(comps, conns)
    try:
        settings = Settings(stop_time=float(exp.get("stop_time", 1.0)),
                            step=float(exp.get("step", 0.01)),
                            start_time=float(exp.get("start_time", 0.0)),
                            algorithm=str(exp.get("algorithm", "jacobi")),
                            order=exp.get("order"), record=exp.get("record"))
    except (TypeError, ValueError) as e:
        raise ConfigurationError(f"experiment settings of {path.name} are invalid: {e}") from None
    return system, settings
