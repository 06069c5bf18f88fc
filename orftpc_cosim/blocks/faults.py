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

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from master import PythonSlave


@dataclass
class Fault:
    """A fault on one sensor (1-based index) inside ``[start, stop)``; see the module table."""

    kind: str
    sensor: int = 1
    start: float = 0.0
    stop: float = math.inf
    value: float | None = None
    rate: float = 0.0
    amplitude: float = 0.0
    omega: float = 0.0
    offset: float = 0.0
    phase: float = 0.0
    factor: float = 1.0
    std: float = 0.0
    seed: int = 0
    period: float = 1.0
    duration: float = 0.0
    _held: float | None = field(default=None, repr=False)
    _rng: np.random.Generator | None = field(default=None, repr=False)
    _draw: tuple[float, float] | None = field(default=None, repr=False)

    KINDS = ("bias", "drift", "sinusoid", "gain", "stuck", "noise", "dropout")

    def problems(self, n_sensors: int) -> list[str]:
        """Every problem of this fault for a block with ``n_sensors`` sensors."""
        out = []
        if self.kind not in self.KINDS:
            out.append(f"fault kind {self.kind!r} is unknown; expected one of {list(self.KINDS)}")
        if not 1 <= self.sensor <= n_sensors:
            out.append(f"fault {self.kind!r} sensor {self.sensor} is out of range; expected 1.."
                       f"{n_sensors}")
        if not self.stop > self.start:
            out.append(f"fault {self.kind!r} window [{self.start}, {self.stop}) is empty")
        if self.kind == "bias" and self.value is None:
            out.append("fault 'bias' needs a 'value'")
        if self.kind == "noise" and self.std < 0:
            out.append(f"fault 'noise' std {self.std} is negative")
        if self.kind == "dropout" and not (self.period > 0 and 0 < self.duration <= self.period):
            out.append(f"fault 'dropout' needs 0 < duration <= period; got duration "
                       f"{self.duration}, period {self.period}")
        return out

    def active(self, t: float) -> bool:
        """Whether ``t`` is inside the fault's window."""
        return self.start <= t < self.stop

    def apply(self, y: float, t: float) -> float:
        """The faulty value of ``y`` at time ``t`` (the fault is active)."""
        k = self.kind
        if k == "bias":
            return y + self.value
        if k == "drift":
            return y + self.rate * (t - self.start)
        if k == "sinusoid":
            return y + self.amplitude * (math.cos(self.omega * t + self.phase) + self.offset)
        if k == "gain":
            return self.factor * y
        if k == "stuck":
            if self._held is None:
                self._held = y if self.value is None else self.value
            return self._held
        if k == "noise":
            if self._draw is None or self._draw[0] != t:
                if self._rng is None:
                    self._rng = np.random.default_rng(self.seed)
                self._draw = (t, float(self._rng.standard_normal()))
            return y + self.std * self._draw[1]
        # dropout
        phase = math.fmod(t - self.start, self.period)
        lost = phase < self.duration - 1e-12
        return (0.0 if self.value is None else self.value) if lost else y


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
        Applied in order.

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
            raise ValueError("; ".join(problems))
        self.n = n_sensors
        self.faults = list(faults)
        self.time = 0.0

    def setup(self, t0: float) -> None:
        """Start the clock at ``t0``."""
        self.time = t0

    def faulty(self, y_true: Sequence[float], t: float) -> list[float]:
        """``y_f`` at time ``t`` for the true sensor values ``y_true``."""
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
