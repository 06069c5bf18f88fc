"""FMU components: what FMI 2 and FMI 3 Co-Simulation FMUs share, and :func:`load_fmu`.

Everything FMI goes through fmpy: ``read_model_description``, ``extract`` and its
``FMU2Slave`` / ``FMU3Slave`` classes. The version-specific calls live in :mod:`master.fmi2`
and :mod:`master.fmi3`.
"""

from __future__ import annotations

import math
import os
import shutil
from collections.abc import Mapping
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.model_description import ValidationError

from master.component import Component, Port, Value
from master.errors import ConfigurationError, FMUError


class FMUComponent(Component):
    """A Co-Simulation FMU behind the :class:`~master.component.Component` interface.

    Parameters
    ----------
    name : str
        Instance name in the system.
    path : path-like
        The ``.fmu`` file.
    start_values : mapping, optional
        Values for parameters and inputs, set before initialization (by variable name; an array
        element as ``name[i]``, 1-based).

    Notes
    -----
    Ports: scalar variables by name; an FMI 3 array variable of ``n`` elements as
    ``name[1]`` .. ``name[n]``.
    """

    #: FMI type name -> (carried type, getter suffix); filled by subclasses.
    TYPES: dict[str, tuple[str, str]] = {}

    def __init__(self, name: str, path: str | os.PathLike,
                 start_values: Mapping[str, Value] | None = None,
                 model_description=None):
        super().__init__(name)
        self.path = Path(path)
        self.md = model_description
        self.label = f"{name} ({self.path.name})"
        self._slave = None
        self._unzipdir: str | None = None
        self._time = math.nan
        self.elements: dict[str, tuple[str, int, int]] = {}  # port -> (fmi type, vr, index)
        self.parameters: dict[str, Port] = {}
        self.locals: dict[str, Port] = {}
        for v in self.md.modelVariables:
            size = self._size(v)
            carried = self.TYPES.get(v.type, (v.type.lower(), ""))[0]
            names = [v.name] if size is None else [f"{v.name}[{i + 1}]" for i in range(size)]
            for i, port_name in enumerate(names):
                port = Port(port_name, carried, getattr(v, "unit", None) or "",
                            has_start=v.start is not None)
                self.elements[port_name] = (v.type, v.valueReference, i)
                table = {"input": self.inputs, "output": self.outputs,
                         "parameter": self.parameters}.get(v.causality, self.locals)
                table[port_name] = port
        self._sizes = {vr: n for vr, n in
                       ((v.valueReference, self._size(v)) for v in self.md.modelVariables)
                       if n is not None}
        self.start_values = dict(start_values or {})
        unknown = [k for k in self.start_values if k not in self.elements]
        if unknown:
            raise ConfigurationError(
                [f"FMU {self.label} has no variable {k!r} to set a start value for"
                 for k in unknown])
        self._out_plan = self._plan(list(self.outputs))

    def _size(self, variable) -> int | None:
        """Number of elements of an array variable, ``None`` for a scalar."""
        return None

    def _plan(self, port_names: list[str]):
        """Group ports by FMI type: [(fmi type, [vr...], [n...], [port names...])]."""
        groups: dict[str, dict[int, list[str]]] = {}
        for p in port_names:
            fmi_type, vr, _ = self.elements[p]
            groups.setdefault(fmi_type, {}).setdefault(vr, []).append(p)
        return [(t, list(by_vr), [len(ps) for ps in by_vr.values()],
                 [p for ps in by_vr.values() for p in ps]) for t, by_vr in groups.items()]

    def _call(self, function: str, call, *args, **kwargs):
        try:
            return call(*args, **kwargs)
        except FMICallException as e:
            at = "" if math.isnan(self._time) else f" at t={self._time:g}"
            raise FMUError(f"FMU {self.label}: {str(e).rstrip('.')}{at}") from None
        except OSError as e:  # a shared library that will not load
            raise FMUError(f"FMU {self.label}: {function} failed: {e}") from None

    def setup(self, t0: float) -> None:
        """Extract, instantiate, set start values and initialize at ``t0``."""
        self._time = t0
        try:
            self._unzipdir = extract(str(self.path))
        except Exception as e:  # noqa: BLE001 - fmpy raises plain exceptions for bad archives
            raise FMUError(f"FMU {self.label} cannot be extracted: {e}") from None
        self._slave = self._call("instantiate", self._instantiate, t0)
        if self.start_values:
            self._write(self.start_values)
        self._initialize(t0)

    def _write(self, values: Mapping[str, Value]) -> None:
        for fmi_type, vrs, counts, names in self._plan(list(values)):
            for vr, n in zip(vrs, counts):
                if n != self._sizes.get(vr, 1):
                    raise ConfigurationError(
                        f"FMU {self.label}: array variable with value reference {vr} must be "
                        f"set whole ({self._sizes[vr]} elements), got {n}")
            setter = getattr(self._slave, "set" + self.TYPES[fmi_type][1])
            self._call("set" + self.TYPES[fmi_type][1], setter, vrs,
                       [self._convert(fmi_type, values[n]) for n in names])

    def _convert(self, fmi_type: str, value: Value) -> Value:
        kind = self.TYPES[fmi_type][0]
        return bool(value) if kind == "boolean" else int(value) if kind == "integer" else float(
            value)

    def set_inputs(self, values: Mapping[str, Value]) -> None:
        """Set input values by port name."""
        if values:
            self._write(values)

    def get_outputs(self) -> dict[str, Value]:
        """Read every output through the typed getters."""
        out: dict[str, Value] = {}
        for fmi_type, vrs, counts, names in self._out_plan:
            suffix = self.TYPES[fmi_type][1]
            values = self._get(suffix, vrs, sum(counts))
            out.update(zip(names, values))
        return out

    def _get(self, suffix: str, vrs: list[int], n: int) -> list:
        return self._call("get" + suffix, getattr(self._slave, "get" + suffix), vrs)

    def do_step(self, t: float, h: float) -> None:
        """One ``doStep``; a discard or error status becomes an FMUError naming FMU and time."""
        self._time = t
        self._step(t, h)
        self._time = t + h

    def terminate(self) -> None:
        """Terminate and free the instance, remove the extracted files; safe to call twice."""
        slave, self._slave = self._slave, None
        try:
            if slave is not None:
                try:
                    slave.terminate()
                except Exception:  # noqa: BLE001 - an FMU in error state may refuse; free anyway
                    pass
                slave.freeInstance()
        finally:
            if self._unzipdir:
                shutil.rmtree(self._unzipdir, ignore_errors=True)
                self._unzipdir = None

    # version-specific
    def _instantiate(self, t0: float):
        raise NotImplementedError

    def _initialize(self, t0: float) -> None:
        raise NotImplementedError

    def _step(self, t: float, h: float) -> None:
        raise NotImplementedError


def load_fmu(name: str, path: str | os.PathLike,
             start_values: Mapping[str, Value] | None = None) -> FMUComponent:
    """Read an FMU and return the component for its FMI version.

    Problems fmpy's validation finds in a readable model description do not stop the load;
    they are kept in the component's ``validation_problems``.

    Raises
    ------
    FMUError
        If the file is missing or not a readable FMU, if it has no Co-Simulation interface
        (Model Exchange only) or is a Scheduled Execution FMU, or its FMI version is unsupported.
    ConfigurationError
        If a start value names a variable the FMU does not have.
    """
    path = Path(path)
    if not path.is_file():
        raise FMUError(f"FMU file {str(path)!r} for component {name!r} does not exist")
    problems: list[str] = []
    try:
        try:
            md = read_model_description(str(path), validate=True)
        except ValidationError as e:  # readable but not schema-clean: load it, keep the problems
            problems = list(e.problems)
            md = read_model_description(str(path), validate=False)
    except Exception as e:  # noqa: BLE001 - fmpy raises several types for a corrupt archive
        raise FMUError(f"FMU file {str(path)!r} for component {name!r} cannot be read: {e}") \
            from None
    if md.coSimulation is None:
        kinds = [k for k, v in (("Model Exchange", md.modelExchange),
                                ("Scheduled Execution", getattr(md, "scheduledExecution", None)))
                 if v is not None]
        raise FMUError(
            f"FMU {path.name} for component {name!r} has no Co-Simulation interface "
            f"(it offers {' and '.join(kinds) or 'none'}); the master steps Co-Simulation FMUs")
    if md.fmiVersion.startswith("2."):
        from master.fmi2 import FMI2Component as cls
    elif md.fmiVersion.startswith("3."):
        from master.fmi3 import FMI3Component as cls
    else:
        raise FMUError(f"FMU {path.name} for component {name!r} is FMI {md.fmiVersion}; "
                       "expected FMI 2.0 or 3.0 Co-Simulation")
    component = cls(name, path, start_values, model_description=md)
    component.validation_problems = problems
    return component
