r"""Road profiles and the road block.

Every profile gives the road displacement ``z0(t)`` and velocity ``w(t) = z0'(t)``:

- :class:`Bump`: the standard bump ``z0 = (A/2) (1 - cos(2 pi V (t - t0) / l))`` on
  ``[t0, t0 + l/V]`` (method.md section 6);
- :class:`PaperFormula`: the paper's printed ``w(k) = 0.05 cos(pi k) sin(0.26 pi k)``, ``k``
  the sample index at the control period (a velocity sequence, ambiguous as printed);
- :class:`Sine`: ``z0 = A sin(2 pi f t)``;
- :class:`ISO8608`: a random road of class A-H by harmonic superposition of the ISO 8608
  displacement PSD ``Gd(n) = Gd(n0) (n/n0)^-2``, ``n0 = 0.1`` cycle/m, seeded.

The :class:`RoadBlock` outputs, at communication point ``t_k``, the road velocity to be held over
the coming step: for displacement-defined roads the step average
``(z0(t_k + h) - z0(t_k)) / h``, so that the plant's zero-order-hold input reproduces ``z0``
exactly at every communication point.
"""

from __future__ import annotations

import math
from typing import Protocol, runtime_checkable

import numpy as np

from master.component import PythonSlave
from orftpc_cosim.errors import SettingError


@runtime_checkable
class Road(Protocol):
    """What the road block needs of a profile."""

    #: ``True`` for a velocity sequence held over each sample (the paper's formula); ``False``
    #: for a displacement profile, whose step-average velocity the block outputs.
    sampled: bool

    def z0(self, t: float) -> float:
        """Road displacement at ``t`` [m].

        Parameters
        ----------
        t : float
            Time [s].
        """

    def w(self, t: float) -> float:
        """Road velocity at ``t`` [m/s].

        Parameters
        ----------
        t : float
            Time [s].
        """


class Bump(Road):
    """Standard bump of height ``amplitude`` [m], length ``length`` [m], at ``speed`` [m/s],
    starting at ``start`` [s].

    Parameters
    ----------
    amplitude : float
        Height [m].
    length : float
        Length [m].
    speed : float
        Vehicle speed [m/s].
    start : float
        Time the wheel reaches it [s].
    """

    sampled = False

    def __init__(self, amplitude: float = 0.1, length: float = 5.0, speed: float = 12.5,
                 start: float = 0.5):
        if not (length > 0 and speed > 0):
            raise SettingError(f"bump length {length} and speed {speed} must be > 0")
        self.A, self.l, self.V, self.t0 = amplitude, length, speed, start

    def z0(self, t: float) -> float:
        """Road displacement [m]."""
        s = t - self.t0
        if s <= 0 or s >= self.l / self.V:
            return 0.0
        return 0.5 * self.A * (1.0 - math.cos(2.0 * math.pi * self.V * s / self.l))

    def w(self, t: float) -> float:
        """Road velocity [m/s]."""
        s = t - self.t0
        if s <= 0 or s >= self.l / self.V:
            return 0.0
        omega = 2.0 * math.pi * self.V / self.l
        return 0.5 * self.A * omega * math.sin(omega * s)


class Sine(Road):
    """``z0 = amplitude sin(2 pi frequency t)``.

    Parameters
    ----------
    amplitude : float
        [m].
    frequency : float
        [Hz].
    """

    sampled = False

    def __init__(self, amplitude: float = 0.01, frequency: float = 1.0):
        self.A, self.f = amplitude, frequency

    def z0(self, t: float) -> float:
        """Road displacement [m]."""
        return self.A * math.sin(2.0 * math.pi * self.f * t)

    def w(self, t: float) -> float:
        """Road velocity [m/s]."""
        return 2.0 * math.pi * self.f * self.A * math.cos(2.0 * math.pi * self.f * t)


class PaperFormula(Road):
    """The paper's printed road velocity ``w(k) = amplitude cos(pi k) sin(0.26 pi k)``, held
    over each sample of length ``Ts``.

    Parameters
    ----------
    Ts : float
        Sample period [s].
    amplitude : float
        The printed 0.05.
    """

    sampled = True

    def __init__(self, Ts: float, amplitude: float = 0.05):
        self.Ts, self.A = Ts, amplitude

    def w(self, t: float) -> float:
        """Road velocity of the sample containing ``t`` [m/s]."""
        k = math.floor(t / self.Ts + 1e-9)
        return self.A * math.cos(math.pi * k) * math.sin(0.26 * math.pi * k)

    def z0(self, t: float) -> float:
        """Integral of the held velocity from 0 to ``t`` [m]."""
        k_full = math.floor(t / self.Ts + 1e-9)
        total = sum(self.w(i * self.Ts) for i in range(k_full)) * self.Ts
        return total + self.w(t) * (t - k_full * self.Ts)


#: ISO 8608 geometric-mean displacement PSD at n0 = 0.1 cycle/m [m^3], classes A..H.
ISO8608_GD0 = {c: 16e-6 * 4.0 ** i for i, c in enumerate("ABCDEFGH")}


class ISO8608(Road):
    r"""Random road of ISO 8608 class ``road_class`` driven at ``speed`` [m/s].

    .. math::

        z_0(x) = \sum_i \sqrt{2 G_d(n_i) \Delta n} \cos(2 \pi n_i x + \varphi_i), \quad x = V t

    with ``n_i`` spaced ``delta_n`` over ``[n_min, n_max]`` and phases uniform from a seeded
    generator.

    Parameters
    ----------
    road_class : str
        ISO 8608 class, ``A`` to ``H``.
    speed : float
        Vehicle speed [m/s].
    seed : int
        Seed of the phases.
    n_min, n_max : float
        Spatial frequency band [cycle/m].
    n_waves : int
        Number of harmonics.
    """

    sampled = False

    def __init__(self, road_class: str = "C", speed: float = 12.5, seed: int = 0,
                 n_min: float = 0.011, n_max: float = 2.83, n_waves: int = 400):
        if road_class not in ISO8608_GD0:
            raise SettingError(f"ISO 8608 road class {road_class!r} is unknown; expected one of "
                             f"{''.join(ISO8608_GD0)}")
        if not (0 < n_min < n_max and speed > 0 and n_waves >= 2):
            raise SettingError("ISO 8608 road needs 0 < n_min < n_max, speed > 0, n_waves >= 2")
        self.road_class, self.V = road_class, speed
        dn = (n_max - n_min) / n_waves
        self.n = n_min + dn * (np.arange(n_waves) + 0.5)
        gd = ISO8608_GD0[road_class] * (self.n / 0.1) ** -2
        self.amp = np.sqrt(2.0 * gd * dn)
        self.phi = np.random.default_rng(seed).uniform(0.0, 2.0 * np.pi, n_waves)

    @staticmethod
    def psd(road_class: str, n: np.ndarray) -> np.ndarray:
        """ISO 8608 displacement PSD ``Gd(n)`` [m^3] of a class at spatial frequency ``n``."""
        return ISO8608_GD0[road_class] * (np.asarray(n) / 0.1) ** -2

    def z0(self, t: float) -> float:
        """Road displacement [m]."""
        return float(np.sum(self.amp * np.cos(2 * np.pi * self.n * self.V * t + self.phi)))

    def w(self, t: float) -> float:
        """Road velocity [m/s]."""
        k = 2 * np.pi * self.n * self.V
        return float(-np.sum(self.amp * k * np.sin(k * t + self.phi)))


class RoadBlock(PythonSlave):
    """Road source slave: outputs ``w`` (to hold over the coming step) and ``z0``; with
    ``ahead`` also the preview ``w_ahead[i]``, the velocity to hold over the step ``i`` steps
    later (``i = 1..ahead``; method.md 5.5).

    Parameters
    ----------
    name : str
        Component name.
    profile : Road
        The road (:class:`Bump`, :class:`Sine`, :class:`PaperFormula`, :class:`ISO8608`, or
        anything with ``sampled``, ``z0`` and ``w``).
    step : float
        Communication step [s], for the step-average velocity.
    ahead : int
        Steps of preview beyond the coming one.
    """

    def __init__(self, name: str, profile: Road, step: float, ahead: int = 0):
        super().__init__(name, outputs=["w", "z0"]
                         + [f"w_ahead[{i + 1}]" for i in range(ahead)])
        self.profile, self.h, self.time, self.ahead = profile, step, 0.0, ahead

    def setup(self, t0: float) -> None:
        """Start the clock at ``t0``."""
        self.time = t0

    def velocity(self, t: float) -> float:
        """Velocity held over ``[t, t + h]``: the sample for sampled roads, else the average.

        Parameters
        ----------
        t : float
            Time [s].
        """
        if self.profile.sampled:
            return self.profile.w(t)
        return (self.profile.z0(t + self.h) - self.profile.z0(t)) / self.h

    def get_outputs(self) -> dict[str, float]:
        """``w`` for the coming step, ``z0`` now, and the preview."""
        out = {"w": self.velocity(self.time), "z0": self.profile.z0(self.time)}
        out.update({f"w_ahead[{i}]": self.velocity(self.time + i * self.h)
                    for i in range(1, self.ahead + 1)})
        return out

    def do_step(self, t: float, h: float) -> None:
        """Advance the clock to ``t + h``."""
        self.time = t + h
