r"""The quarter-car model on the controller side: parameters and the linear state matrices.

States ``x = [x1, x2, x3, x4] = [zus - z0, zus', zs - zus, zs']``, input ``u``, road velocity
``w = z0'``. With the cubic spring written ``(ks + Ns*a) x3`` for ``a = x3^2`` (method.md
section 2), the plant of method.md section 1 is, at a frozen ``a``,

.. math::

    \dot x = A(a) x + B u + D w, \quad
    A(a) = \begin{bmatrix} 0 & 1 & 0 & 0 \\
        -k_{us}/m_{us} & -(c_s+c_{us})/m_{us} & (k_s+N_s a)/m_{us} & c_s/m_{us} \\
        0 & -1 & 0 & 1 \\ 0 & c_s/m_s & -(k_s+N_s a)/m_s & -c_s/m_s \end{bmatrix},\;
    B = \begin{bmatrix} 0 \\ 1/m_{us} \\ 0 \\ -1/m_s \end{bmatrix},\;
    D = \begin{bmatrix} -1 \\ c_{us}/m_{us} \\ 0 \\ 0 \end{bmatrix}
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from fmu_models.quarter_car_tables import PARAMETERS as FMU_PARAMETERS
from fmu_models.quarter_car_tables import STATES as FMU_STATES
from orftpc_cosim.errors import ScenarioError

GRAVITY = 9.80665


#: The plant FMU's parameter defaults: the one place they are written (its variable tables).
DEFAULTS = {name: default for name, default, _, _ in FMU_PARAMETERS}


@dataclass(frozen=True)
class QuarterCarParameters:
    """Quarter-car parameters (method.md section 1; the benchmark set behind the paper), with
    the plant FMU's defaults (:data:`fmu_models.quarter_car_tables.PARAMETERS`)."""

    ms: float = DEFAULTS["ms"]
    """Sprung (body) mass [kg]."""
    mus: float = DEFAULTS["mus"]
    """Unsprung (wheel) mass [kg]."""
    ks: float = DEFAULTS["ks"]
    """Linear suspension stiffness [N/m]."""
    cs: float = DEFAULTS["cs"]
    """Suspension damping [N s/m]."""
    kus: float = DEFAULTS["kus"]
    """Tire stiffness [N/m]."""
    cus: float = DEFAULTS["cus"]
    """Tire damping [N s/m]."""
    Ns: float = DEFAULTS["Ns"]
    """Cubic suspension stiffness [N/m^3]; method.md section 2 explains its feasibility limit."""

    @classmethod
    def from_overrides(cls, overrides: dict[str, float]) -> QuarterCarParameters:
        """Defaults with ``overrides`` applied; unknown names raise ScenarioError."""
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(overrides) - names)
        if unknown:
            raise ScenarioError([f"plant parameter {n!r} is unknown; expected one of "
                                 f"{sorted(names)}" for n in unknown])
        return cls(**{k: float(v) for k, v in overrides.items()})

    @property
    def static_tire_load(self) -> float:
        """Static wheel load ``(ms + mus) g`` [N]."""
        return (self.ms + self.mus) * GRAVITY


def continuous_matrices(p: QuarterCarParameters, a: float = 0.0
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(A(a), B, D)`` of the module docstring, with ``a`` the frozen value of ``x3^2``.

    Parameters
    ----------
    p : QuarterCarParameters
        Parameters.
    a : float
        Frozen value of ``x3^2``.
    """
    k = p.ks + p.Ns * a
    A = np.array([
        [0.0, 1.0, 0.0, 0.0],
        [-p.kus / p.mus, -(p.cs + p.cus) / p.mus, k / p.mus, p.cs / p.mus],
        [0.0, -1.0, 0.0, 1.0],
        [0.0, p.cs / p.ms, -k / p.ms, -p.cs / p.ms],
    ])
    B = np.array([[0.0], [1.0 / p.mus], [0.0], [-1.0 / p.ms]])
    D = np.array([[-1.0], [p.cus / p.mus], [0.0], [0.0]])
    return A, B, D


#: Plant output names of the state, in order.
STATE_NAMES = ("x1", "x2", "x3", "x4")
#: Unit of each state, which is also a sensor's (a fault on sensor ``x3`` is in m): the FMU's.
STATE_UNITS = {name: unit for name, unit, _ in FMU_STATES}
