"""The one interface every participant of a co-simulation implements.

FMUs and Python slaves look the same to the master: named inputs and outputs with a type,
``setup(t0)``, ``set_inputs(values)``, ``do_step(t, h)``, ``get_outputs()``, ``terminate()``.

Semantics of one communication step from ``t`` to ``t + h``: inputs set before ``do_step(t, h)``
hold over the step (zero-order hold); after it, ``get_outputs()`` returns the values at
``t + h``. A component with ``feedthrough = True`` is algebraic at communication points: its
outputs at ``t`` depend on its inputs at ``t``, so ``get_outputs()`` called after
``set_inputs(values)`` already reflects them (a sampled controller, a sensor-fault block).
"""

from __future__ import annotations

import operator
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

#: Types a connection can carry: an output feeds an input of the same type, an integer also
#: feeds a real.
CARRIED_TYPES = ("real", "integer", "boolean", "string", "binary")


@dataclass(frozen=True)
class Port:
    """A named input or output of a component.

    Attributes
    ----------
    name : str
        Variable name as the component knows it (``"x3"``, ``"y_f[1]"``).
    type : str
        ``"real"``, ``"integer"``, ``"boolean"``, ``"string"``, ``"binary"``, or anything else
        (``"clock"``), which a connection cannot carry.
    unit : str
        Unit string, ``""`` when unknown.
    has_start : bool
        Whether the variable has a start value, so that an input may stay unconnected.
    unsigned : bool
        An integer that can exceed the signed 64-bit range (an FMI 3 UInt64): traces store
        it as ``uint64``.
    """

    name: str
    type: str = "real"
    unit: str = ""
    has_start: bool = False
    unsigned: bool = False


Value = float | int | bool | str | bytes


def tuple_getter(keys: list) -> Callable[[Any], tuple]:
    """``operator.itemgetter`` that returns a tuple for one key too."""
    if len(keys) == 1:
        key = keys[0]
        return lambda obj: (obj[key],)
    return operator.itemgetter(*keys)


class Component(ABC):
    """Abstract co-simulation participant.

    Attributes
    ----------
    name : str
        Instance name in the system (``"plant"``).
    inputs, outputs : dict[str, Port]
        Ports by name.
    feedthrough : bool
        Whether outputs at ``t`` depend on inputs at ``t`` (see module docstring).
    """

    feedthrough: bool = False

    def __init__(self, name: str):
        self.name = name
        self.inputs: dict[str, Port] = {}
        self.outputs: dict[str, Port] = {}

    @abstractmethod
    def setup(self, t0: float) -> None:
        """Instantiate and initialize at start time ``t0``; outputs at ``t0`` are then valid."""

    @abstractmethod
    def set_inputs(self, values: Mapping[str, Value]) -> None:
        """Set input values (a subset of :attr:`inputs`) for the current time."""

    @abstractmethod
    def do_step(self, t: float, h: float) -> float | None:
        """Advance from ``t`` to ``t + h``.

        Returns ``None``; a component that ends the simulation itself (an FMU's termination
        request) returns the time it reached, ``t <= t_end <= t + h``, and the run ends there.
        """

    @abstractmethod
    def get_outputs(self) -> dict[str, Value]:
        """Current values of every output."""

    @abstractmethod
    def terminate(self) -> None:
        """End the simulation and free every resource; safe to call twice."""

    @property
    def readable(self) -> dict[str, Port]:
        """Ports that can be recorded: the outputs (an FMU adds its parameters and locals)."""
        return self.outputs

    def watch(self, names: list[str]) -> None:
        """Make :meth:`get_outputs` also return these :attr:`readable` non-outputs (a plain
        component has none: it refuses any)."""
        if names:
            raise ValueError(f"component {self.name!r} can only record its outputs; got "
                             f"{list(names)}")

    def alias_key(self, port: str) -> object:
        """Ports with equal keys are one variable (an FMU's aliases); default the name."""
        return port


class PythonSlave(Component):
    """Base for components written in Python.

    Subclasses pass their input and output names to ``__init__`` (or fill :attr:`inputs` and
    :attr:`outputs` there) and implement :meth:`do_step` and :meth:`get_outputs`;
    ``set_inputs`` stores the values in :attr:`u` by name. To end the simulation, ``do_step``
    returns the time reached (see :meth:`Component.do_step`).
    """

    def __init__(self, name: str, inputs: list[str] | tuple[str, ...] = (),
                 outputs: list[str] | tuple[str, ...] = ()):
        super().__init__(name)
        self.inputs = {n: Port(n) for n in inputs}
        self.outputs = {n: Port(n) for n in outputs}
        self.u: dict[str, Value] = {n: 0.0 for n in inputs}

    def setup(self, t0: float) -> None:
        """Nothing to instantiate by default."""

    def set_inputs(self, values: Mapping[str, Value]) -> None:
        """Store input values in :attr:`u`."""
        self.u.update(values)

    def terminate(self) -> None:
        """Nothing to free by default."""
