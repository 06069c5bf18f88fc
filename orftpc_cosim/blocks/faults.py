r"""Sensor-fault injection: a signal block between the plant and the controller.

``y_f = y_true + f_s`` in the paper (eq. 3); here each fault acts on one sensor inside a time
window ``[start, stop)`` and faults compose in the order they are listed, each applied to the
output of the ones before it (so *gain then bias* is ``g*y + b``):

=============  ===========================================================================
kind           output on the faulty sensor while active
=============  ===========================================================================
``bias``       ``y + value``
``drift``      ``y + rate * (t - start)``
``sinusoid``   ``y + amplitude * (cos(omega*t + phase) + offset)`` (the paper's
               ``0.35 (cos(0.5 t) + 0.4)``, with ``t`` the absolute time)
``gain``       ``factor * y``
``stuck``      the value at ``start`` (or ``value`` when given), held
``noise``      ``y + std * n_k``, ``n_k`` standard normal from a seeded generator, one draw per
               communication point
``dropout``    ``value`` (default 0) during the first ``duration`` seconds of every ``period``
=============  ===========================================================================
"""

from __future__ import annotations

import copy
import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from typing import ClassVar

import numpy as np

from master.component import PythonSlave
from orftpc_cosim.errors import SettingError


@dataclass
class Fault(ABC):
    """A fault on one sensor (1-based index) inside ``[start, stop)``; one subclass per kind
    (module table), each with the fields of its kind only.

    Attributes
    ----------
    sensor : int
        The faulty sensor, 1-based.
    start, stop : float
        The window ``[start, stop)`` [s].
    """

    kind: ClassVar[str] = ""
    sensor: int = 1
    start: float = 0.0
    stop: float = math.inf

    def problems(self, n_sensors: int) -> list[str]:
        """Every problem of this fault for a block with ``n_sensors`` sensors.

        Parameters
        ----------
        n_sensors : int
            Number of sensors of the block.
        """
        out = []
        if not 1 <= self.sensor <= n_sensors:
            out.append(f"fault {self.kind!r} sensor {self.sensor} is out of range; expected 1.."
                       f"{n_sensors}")
        if not self.stop > self.start:
            out.append(f"fault {self.kind!r} window [{self.start}, {self.stop}) is empty")
        return out + self._problems()

    def _problems(self) -> list[str]:
        return []

    def active(self, t: float) -> bool:
        """Whether ``t`` is inside the fault's window.

        Parameters
        ----------
        t : float
            Time [s].
        """
        return self.start <= t < self.stop

    def reset(self) -> None:  # noqa: B027 - most kinds hold nothing between runs
        """Forget what a run held (a stuck value, a noise generator): the next run starts
        fresh."""

    @abstractmethod
    def apply(self, y: float, t: float) -> float:
        """The faulty value of ``y`` at time ``t`` (the fault is active).

        Parameters
        ----------
        y : float
            The sensor value before this fault.
        t : float
            Time [s].
        """


@dataclass
class Bias(Fault):
    """``y + value``.

    Parameters
    ----------
    value : float
        Added to the sensor value.
    """

    kind: ClassVar[str] = "bias"
    value: float | None = None

    def _problems(self) -> list[str]:
        return [] if self.value is not None else ["fault 'bias' needs a 'value'"]

    def apply(self, y: float, t: float) -> float:
        """``y + value``."""
        return y + self.value


@dataclass
class Drift(Fault):
    """``y + rate (t - start)``.

    Parameters
    ----------
    rate : float
        Slope [unit/s] from ``start``.
    """

    kind: ClassVar[str] = "drift"
    rate: float = 0.0

    def apply(self, y: float, t: float) -> float:
        """``y + rate (t - start)``."""
        return y + self.rate * (t - self.start)


@dataclass
class Sinusoid(Fault):
    """``y + amplitude (cos(omega t + phase) + offset)``, ``t`` the absolute time.

    Parameters
    ----------
    amplitude, omega, offset, phase : float
        Of ``amplitude (cos(omega t + phase) + offset)``.
    """

    kind: ClassVar[str] = "sinusoid"
    amplitude: float = 0.0
    omega: float = 0.0
    offset: float = 0.0
    phase: float = 0.0

    def apply(self, y: float, t: float) -> float:
        """``y + amplitude (cos(omega t + phase) + offset)``."""
        return y + self.amplitude * (math.cos(self.omega * t + self.phase) + self.offset)


@dataclass
class Gain(Fault):
    """``factor y``.

    Parameters
    ----------
    factor : float
        Multiplies the sensor value.
    """

    kind: ClassVar[str] = "gain"
    factor: float = 1.0

    def apply(self, y: float, t: float) -> float:
        """``factor y``."""
        return self.factor * y


@dataclass
class Stuck(Fault):
    """The value at ``start`` (or ``value`` when given), held.

    Parameters
    ----------
    value : float, optional
        The held value; default the value at ``start``.
    """

    kind: ClassVar[str] = "stuck"
    value: float | None = None
    _held: float | None = field(default=None, repr=False)

    def reset(self) -> None:
        """Forget the held value."""
        self._held = None

    def apply(self, y: float, t: float) -> float:
        """The held value."""
        if self._held is None:
            self._held = y if self.value is None else self.value
        return self._held


@dataclass
class Noise(Fault):
    """``y + std n_k``, ``n_k`` standard normal from a generator seeded with ``seed``, one
    draw per communication point.

    Parameters
    ----------
    std : float
        Standard deviation.
    seed : int
        Seed of the generator.
    """

    kind: ClassVar[str] = "noise"
    std: float = 0.0
    seed: int = 0
    _rng: np.random.Generator | None = field(default=None, repr=False)
    _draw: tuple[float, float] | None = field(default=None, repr=False)

    def _problems(self) -> list[str]:
        out = [f"fault 'noise' std {self.std} is negative"] if self.std < 0 else []
        if self.seed < 0:  # numpy's generators take seeds >= 0 only
            out.append(f"fault 'noise' seed {self.seed} is negative; expected an integer "
                       ">= 0")
        return out

    def reset(self) -> None:
        """A new generator from the seed at the next draw."""
        self._rng = self._draw = None

    def apply(self, y: float, t: float) -> float:
        """``y + std n_k`` (the same draw for the same ``t``)."""
        if self._draw is None or self._draw[0] != t:
            if self._rng is None:
                self._rng = np.random.default_rng(self.seed)
            self._draw = (t, float(self._rng.standard_normal()))
        return y + self.std * self._draw[1]


@dataclass
class Dropout(Fault):
    """``value`` (default 0) during the first ``duration`` seconds of every ``period``.

    Parameters
    ----------
    period, duration : float
        The signal is lost for ``duration`` of every ``period`` [s].
    value : float, optional
        Output while lost (default 0).
    """

    kind: ClassVar[str] = "dropout"
    period: float = 1.0
    duration: float = 0.0
    value: float | None = None

    def _problems(self) -> list[str]:
        if self.period > 0 and 0 < self.duration <= self.period:
            return []
        return [f"fault 'dropout' needs 0 < duration <= period; got duration {self.duration}, "
                f"period {self.period}"]

    def apply(self, y: float, t: float) -> float:
        """``value`` while lost, else ``y``."""
        phase = math.fmod(t - self.start, self.period)
        lost = phase < self.duration - 1e-12
        return (0.0 if self.value is None else self.value) if lost else y


#: The fault classes by kind.
FAULT_KINDS: dict[str, type[Fault]] = {c.kind: c for c in (Bias, Drift, Sinusoid, Gain, Stuck,
                                                            Noise, Dropout)}


def fault_fields(kind: str) -> dict[str, str]:
    """The settable fields of a fault kind and their types, as written in the dataclass.

    Parameters
    ----------
    kind : str
        A key of :data:`FAULT_KINDS`.
    """
    return {f.name: str(f.type) for f in fields(FAULT_KINDS[kind]) if not f.name.startswith("_")}


class FaultBlock(PythonSlave):
    """Sensor-fault injection slave: inputs ``y_true[i]``, outputs ``y_f[i]`` and ``f[i]``.

    ``f[i] = y_f[i] - y_true[i]`` is the injected fault, recorded to compare with the
    observer's estimate. The block is feedthrough: ``y_f(t)`` depends on ``y_true(t)``.

    Parameters
    ----------
    name : str
        Component name.
    n_sensors : int
        Number of sensor signals.
    faults : sequence of Fault
        Applied in order; the block keeps copies, reset at every ``setup``.

    Raises
    ------
    ValueError
        Listing every invalid fault.
    """

    feedthrough = True

    def __init__(self, name: str, n_sensors: int, faults: Sequence[Fault] = ()):
        idx = range(1, n_sensors + 1)
        super().__init__(name, inputs=[f"y_true[{i}]" for i in idx],
                         outputs=[f"y_f[{i}]" for i in idx] + [f"f[{i}]" for i in idx])
        problems = [p for f in faults for p in f.problems(n_sensors)]
        if problems:
            raise SettingError("; ".join(problems))
        self.n = n_sensors
        self.faults = [copy.copy(f) for f in faults]
        self.time = 0.0

    def setup(self, t0: float) -> None:
        """Start the clock at ``t0`` and reset every fault."""
        self.time = t0
        for f in self.faults:
            f.reset()

    def faulty(self, y_true: Sequence[float], t: float) -> list[float]:
        """``y_f`` at time ``t`` for the true sensor values ``y_true``.

        Parameters
        ----------
        y_true : sequence of float
            True sensor values.
        t : float
            Time [s].
        """
        y = [float(v) for v in y_true]
        for fault in self.faults:
            if fault.active(t):
                y[fault.sensor - 1] = fault.apply(y[fault.sensor - 1], t)
        return y

    def get_outputs(self) -> dict[str, float]:
        """``y_f[i]`` and ``f[i]`` at the current time."""
        y_true = [self.u[f"y_true[{i}]"] for i in range(1, self.n + 1)]
        y_f = self.faulty(y_true, self.time)
        out = {f"y_f[{i + 1}]": v for i, v in enumerate(y_f)}
        out.update({f"f[{i + 1}]": v - y for i, (v, y) in enumerate(zip(y_f, y_true))})
        return out

    def do_step(self, t: float, h: float) -> None:
        """Advance the clock to ``t + h``."""
        self.time = t + h
