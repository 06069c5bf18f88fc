"""What every FMU component shares, whatever its FMI version and interface.

Everything FMI goes through fmpy (``extract``, its FMU classes and their ctypes functions); the
version-specific calls are in :mod:`master.fmu.fmi2` and :mod:`master.fmu.fmi3`, the Model
Exchange integration in :mod:`master.fmu.exchange`.
"""

from __future__ import annotations

import math
import os
import re
import shutil
import sys
from collections import deque
from collections.abc import Callable, Mapping
from pathlib import Path

import fmpy
from fmpy import extract
from fmpy.fmi1 import FMICallException

from master.component import Component, Port, Value, tuple_getter
from master.errors import ConfigurationError, FMUError
from master.fmu.variables import (
    Element,
    Plan,
    alias_conflicts,
    check_value,
    elements_of,
    make_plan,
)
from master.outdir import scratch

#: A GUID as exporters write one (8-4-4-4-12 hexadecimal digits, braces optional).
GUID = re.compile(rb"\{?[0-9a-fA-F]{8}(?:-[0-9a-fA-F]{4}){3}-[0-9a-fA-F]{12}\}?")
#: How many of an FMU's log lines a failure message quotes.
LOG_TAIL = 5
_STATUS = ("OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING")


def token_mismatch(library: Path, token: str) -> list[str]:
    """The GUIDs a binary holds when the model description's GUID (instantiation token) is not
    among them: exporters compile it in and an FMU built from other sources than its model
    description holds another. Empty where they agree or cannot be compared (no binary, a
    token that is no GUID, a binary that holds none).

    Parameters
    ----------
    library : Path
        The FMU's shared library.
    token : str
        Its model description's ``guid`` or ``instantiationToken``.
    """
    if not library.is_file() or not GUID.fullmatch(token.encode()):
        return []
    data = library.read_bytes()
    if token.strip("{}").lower().encode() in data.lower():
        return []
    return sorted({m.group().decode() for m in GUID.finditer(data)})


def direct_feedthrough(model_description) -> bool:
    """Whether an output depends on an input at the same instant: the ``dependencies`` of
    some ``ModelStructure`` output name an input (FMI 2 section 2.2.8, FMI 3 section 2.4.8).

    An output without the ``dependencies`` attribute counts as not feedthrough. The standard
    reads it as "may depend on every input", but most exporters leave it out for outputs that
    depend only on the state; treating them as feedthrough would make every loop through a
    plant FMU algebraic.

    Parameters
    ----------
    model_description : fmpy ModelDescription
        The FMU's model description.
    """
    return any(v.causality == "input" for out in model_description.outputs
               for v in out.dependencies or [])


class FMUComponent(Component):
    """An FMU behind the :class:`~master.component.Component` interface.

    Parameters
    ----------
    name : str
        Instance name in the system.
    path : path-like
        The ``.fmu`` file.
    model_description : fmpy ModelDescription
        Read by :func:`~master.fmu.load_fmu`.
    start_values : mapping, optional
        Values for parameters and inputs, set before initialization, by variable name (an
        array element as ``name[i]``, 1-based). Checked against each variable's type.
    fmu_log : bool
        Turn the FMU's debug logging on and echo every log line to stderr. Without it the
        FMU's warnings and errors are still kept, and a failure quotes the last ones.

    Attributes
    ----------
    elements : dict[str, Element]
        Every scalar element by port name, aliases included.
    parameters, locals : dict[str, Port]
        Ports that are neither inputs nor outputs; :meth:`watch` makes them readable.
    log : collections.deque of str
        The FMU's last log lines.

    Raises
    ------
    ConfigurationError
        For unknown start-value names, values of the wrong type, or two aliases given.
    """

    #: ``"CoSimulation"`` or ``"ModelExchange"``; set by subclasses.
    interface = ""
    #: Accessor of Enumeration variables (FMI 2: Integer; FMI 3: Int64).
    enumeration_suffix = ""

    def __init__(self, name: str, path: str | os.PathLike, model_description,
                 start_values: Mapping[str, Value] | None = None, fmu_log: bool = False):
        super().__init__(name)
        self.path = Path(path)
        self.md = model_description
        self.label = f"{name} ({self.path.name})"
        self.fmu_log = fmu_log
        self.log: deque[str] = deque(maxlen=200)
        #: How many error or fatal lines the FMU has logged.
        self.errors_logged = 0
        self._slave = None
        self._unzipdir: str | None = None
        self._time = math.nan
        self.elements: dict[str, Element] = elements_of(model_description,
                                                        self.enumeration_suffix)
        self.parameters: dict[str, Port] = {}
        self.locals: dict[str, Port] = {}
        tables = {"input": self.inputs, "output": self.outputs, "parameter": self.parameters,
                  "structuralParameter": self.parameters}
        for port_name, el in self.elements.items():
            if el.causality != "independent":
                tables.get(el.causality, self.locals)[port_name] = el.port
        self.start_values = self._checked_start_values(dict(start_values or {}))
        self.feedthrough = self.interface == "CoSimulation" and direct_feedthrough(
            model_description)
        self._watched: list[str] = []
        self._readers: list = []
        self._writers: dict[tuple[str, ...], list] = {}

    def _checked_start_values(self, values: dict) -> dict:
        problems = []
        for k in values:
            if k not in self.elements:
                problems.append(f"FMU {self.label} has no variable {k!r} to set a start value "
                                f"for")
        known = {k: v for k, v in values.items() if k in self.elements}
        problems += alias_conflicts(self.elements, known, "start values", f"FMU {self.label}")
        out = {}
        for k, v in known.items():
            converted, problem = check_value(self.elements[k], v, f"FMU {self.label}")
            if problem:
                problems.append(f"{problem} as its start value")
            out[k] = converted
        if problems:
            raise ConfigurationError(problems)
        return out

    def alias_key(self, port: str) -> tuple:
        """Ports with equal keys are one variable (aliases)."""
        return self.elements[port].key

    def watch(self, names: list[str]) -> None:
        """Also return these parameters or locals from :meth:`get_outputs` (for recording)."""
        self._watched = [n for n in names if n not in self.outputs]

    @property
    def readable(self) -> dict[str, Port]:
        """Every port :meth:`watch` accepts: outputs, parameters and locals."""
        return {**self.outputs, **self.parameters, **self.locals}

    # ----- FMI calls ----------------------------------------------------------------------
    def _on_log(self, status: int, category: bytes | None, message: bytes | None) -> None:
        if status == 0 and not self.fmu_log:
            return  # an OK line (logging is on while instantiating): kept only with --fmu-log
        text = (message or b"").decode("utf-8", "replace")
        label = _STATUS[status] if 0 <= status < len(_STATUS) else str(status)
        line = f"[{label}] {text}"
        self.log.append(line)
        self.errors_logged += status >= 3  # fmi2Error / fmi3Error and fatal
        if self.fmu_log:
            print(f"{self.name}: {line}", file=sys.stderr)

    def log_tail(self) -> str:
        """The last log lines, for a failure message (empty when the FMU said nothing)."""
        lines = list(self.log)[-LOG_TAIL:]
        return f"; FMU log: {' | '.join(lines)}" if lines else ""

    def failure(self, text: str) -> FMUError:
        """An FMUError naming the FMU and the time, ending with its last log lines."""
        at = "" if math.isnan(self._time) else f" at t={self._time:g}"
        return FMUError(f"FMU {self.label}: {text}{at}{self.log_tail()}")

    def _call(self, function: str, call: Callable, *args, **kwargs):
        try:
            return call(*args, **kwargs)
        except FMICallException as e:
            raise self.failure(str(e).rstrip(".")) from None
        except OSError as e:  # a shared library that will not load
            raise self.failure(f"{function} failed: {e}") from None

    # ----- the component interface --------------------------------------------------------
    def setup(self, t0: float) -> None:
        """Extract, instantiate, set start values and initialize at ``t0``."""
        self._time = t0
        self._unzipdir = scratch("fmu-")
        try:
            extract(str(self.path), unzipdir=self._unzipdir)
        except Exception as e:  # noqa: BLE001 - fmpy raises plain exceptions for bad archives
            shutil.rmtree(self._unzipdir, ignore_errors=True)
            self._unzipdir = None
            raise FMUError(f"FMU {self.label} cannot be extracted: {e}") from None
        held = token_mismatch(self._library(), self.md.guid or "")
        if held:
            self.terminate()
            what = "instantiationToken" if self.md.fmiVersion.startswith("3.") else "guid"
            raise FMUError(f"FMU {self.label}: its model description's {what} {self.md.guid} "
                           f"is not the one its binary was built with ({', '.join(held)}); "
                           "the two come from different builds")
        cwd = os.getcwd()  # fmpy changes it to load the library, and not back if that fails
        try:
            self._slave = self._call("instantiate", self._instantiate)
        except FMUError:
            raise
        except Exception as e:  # noqa: BLE001 - fmpy's plain Exception when it returns NULL
            raise self.failure(str(e).rstrip(".")) from None
        finally:
            os.chdir(cwd)
        self._readers = [(self._accessor(s, vrs, n, write=False), names, tuple_getter(slots))
                         for (s, vrs, n, slots), names in self._read_plan()]
        self._read_names = [n for _, names, _ in self._readers for n in names]
        if self.start_values:
            self.set_inputs(self.start_values)
        self._initialize(t0)

    def _model_identifier(self) -> str:
        """The model identifier of the interface in use."""
        md = self.md.coSimulation if self.interface == "CoSimulation" else self.md.modelExchange
        return md.modelIdentifier

    def _library(self) -> Path:
        """The extracted shared library of this platform."""
        platform = fmpy.platform_tuple if self.md.fmiVersion.startswith("3.") else fmpy.platform
        return (Path(self._unzipdir) / "binaries" / platform
                / f"{self._model_identifier()}{fmpy.sharedLibraryExtension}")

    def _read_plan(self):
        plan: Plan = make_plan(self.elements, list(self.outputs) + self._watched)
        return zip(plan.groups, plan.members)

    def set_inputs(self, values: Mapping[str, Value]) -> None:
        """Set values by port name: one call per accessor, each value reference once."""
        if not values:
            return
        key = tuple(values)
        writers = self._writers.get(key)
        if writers is None:
            plan = make_plan(self.elements, list(key), whole=True)
            writers = self._writers[key] = [
                (self._accessor(s, vrs, n, write=True), names, slots)
                for (s, vrs, n, slots), names in zip(plan.groups, plan.members)]
        try:
            for write, names, slots in writers:
                write([values[n] for n in names], slots)
        except FMICallException as e:
            raise self.failure(str(e).rstrip(".")) from None

    def get_outputs(self) -> dict[str, Value]:
        """Every output (and watched variable), aliases each with its value."""
        values: list = []
        try:
            for read, _, pick in self._readers:  # one call per accessor type
                values += pick(read())
        except FMICallException as e:
            raise self.failure(str(e).rstrip(".")) from None
        return dict(zip(self._read_names, values))

    def do_step(self, t: float, h: float) -> float | None:
        """Advance from ``t`` to ``t + h``; the time reached when the FMU ended the
        simulation itself, else ``None``."""
        self._time = t
        ended = self._step(t, h)
        self._time = t + h if ended is None else ended
        return ended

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

    # ----- version and interface specific -------------------------------------------------
    def _instantiate(self):
        raise NotImplementedError

    def _initialize(self, t0: float) -> None:
        raise NotImplementedError

    def _accessor(self, suffix: str, vrs: list[int], n: int, write: bool) -> Callable:
        """``read() -> list`` of ``n`` flat values, or ``write(values, slots)``."""
        raise NotImplementedError

    def _step(self, t: float, h: float) -> float | None:
        raise NotImplementedError
