r"""Polytopic LPV models: vertices, scheduling weights, ZOH discretization, normalization.

A polytopic model is ``x(k+1) = sum_r rho_r (A_r x + B_r u + D_r w)``, ``y = C x``, with weights
``rho_r >= 0``, ``sum rho_r = 1`` (the paper's eqs. 39-40). For the quarter car
(method.md section 2) the scheduling variable is ``a = x3^2`` clipped to ``[0, beta^2]`` and

.. math::

    \rho_1 = (\beta^2 - a)/\beta^2, \qquad \rho_2 = a/\beta^2,

with vertices ``A_1 = A(a=0)`` and ``A_2 = A(a=beta^2)``. The scheduling value comes from the
*estimated* stroke, since the measured one is faulty.

Normalization (method.md 5.2): ``x_n = Sx^-1 x``, ``u_n = Su^-1 u``, ``w_n = Sw^-1 w``,
``y_n = Sy^-1 y``, so ``A_n = Sx^-1 A Sx``, ``B_n = Sx^-1 B Su``, ``D_n = Sx^-1 D Sw``,
``C_n = Sy^-1 C Sx``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from scipy.linalg import expm

from orftpc_cosim.errors import DimensionError, SettingError

if TYPE_CHECKING:
    from orftpc_cosim.model.quarter_car import QuarterCarParameters


def as_matrix(name: str, value, rows: int | None = None, cols: int | None = None) -> np.ndarray:
    """``value`` as a finite 2-D float array, checked against the expected shape.
    Parameters
    ----------
    name : str
        Names it in errors.
    value : array_like
        The matrix.
    rows, cols : int, optional
        Expected shape.


    Raises
    ------
    DimensionError
        Naming ``name`` and the expected and actual shapes.
    """
    m = np.atleast_2d(np.asarray(value, dtype=float))
    if m.ndim != 2:
        raise DimensionError(f"matrix {name} must be 2-D; got {m.ndim} dimensions")
    if rows is not None and m.shape[0] != rows:
        raise DimensionError(f"matrix {name} has the wrong number of rows; expected {rows}, "
                             f"got {m.shape[0]}")
    if cols is not None and m.shape[1] != cols:
        raise DimensionError(f"matrix {name} has the wrong number of columns; expected {cols}, "
                             f"got {m.shape[1]}")
    if not np.all(np.isfinite(m)):
        raise DimensionError(f"matrix {name} has non-finite entries")
    return m


def scheduled(rho: Sequence[float], matrices: Sequence[np.ndarray]) -> np.ndarray:
    r"""The scheduled matrix :math:`\sum_r \rho_r M_r` (the paper's eqs. 39-40).

    Parameters
    ----------
    rho : sequence of float
        Weights, one per vertex.
    matrices : sequence of ndarray
        ``M_r``, one per vertex.
    """
    return sum(r * m for r, m in zip(rho, matrices))


def zoh(A: np.ndarray, B: np.ndarray, Ts: float) -> tuple[np.ndarray, np.ndarray]:
    r"""Zero-order-hold discretization ``(Ad, Bd)`` of ``x' = A x + B v`` at period ``Ts``.

    .. math::

        \exp\left(\begin{bmatrix} A & B \\ 0 & 0 \end{bmatrix} T_s\right)
        = \begin{bmatrix} A_d & B_d \\ 0 & I \end{bmatrix}

    Parameters
    ----------
    A : ndarray, shape (n, n)
        Continuous state matrix.
    B : ndarray, shape (n, m)
        Continuous input matrix.
    Ts : float
        Sample period [s].
    """
    n, m = A.shape[0], B.shape[1]
    block = np.zeros((n + m, n + m))
    block[:n, :n], block[:n, n:] = A, B
    e = expm(block * Ts)
    return e[:n, :n], e[:n, n:]


@dataclass
class LPVModel:
    """Discrete polytopic model with its scaling.

    Attributes
    ----------
    A, B, D : list of ndarray
        Vertex matrices, shapes ``(nx, nx)``, ``(nx, nu)``, ``(nx, nw)``.
    C : ndarray, shape (ny, nx)
        Measured outputs.
    Ts : float
        Sampling period [s].
    weights : callable
        ``weights(x) -> rho`` (length ``n_vertices``) from a state estimate in the
        coordinates of this model.
    Sx, Su, Sw, Sy : ndarray
        Diagonal scalings of state, input, disturbance, output (identity when not normalized).
    Cp, Dp : list of ndarray, optional
        A performance output ``z_p = C_p,r x + D_p,r u`` per vertex, in its own units (the
        quarter car's: the body acceleration ``x4'`` [m/s^2]); ``None`` without one.
    """

    A: list[np.ndarray]
    B: list[np.ndarray]
    D: list[np.ndarray]
    C: np.ndarray
    Ts: float
    weights: Callable[[np.ndarray], np.ndarray]
    Sx: np.ndarray = field(default=None)
    Su: np.ndarray = field(default=None)
    Sw: np.ndarray = field(default=None)
    Sy: np.ndarray = field(default=None)
    Cp: list[np.ndarray] | None = None
    Dp: list[np.ndarray] | None = None

    def __post_init__(self):
        if len(self.A) == 0:
            raise DimensionError("LPV model needs at least one vertex; the vertex list is empty")
        nx = self.A[0].shape[0]
        self.A = [as_matrix(f"A[{i}]", a, nx, nx) for i, a in enumerate(self.A)]
        nu, nw = np.atleast_2d(self.B[0]).shape[1], np.atleast_2d(self.D[0]).shape[1]
        if not (len(self.B) == len(self.D) == len(self.A)):
            raise DimensionError(f"LPV model has {len(self.A)} A, {len(self.B)} B and "
                                 f"{len(self.D)} D vertices; expected the same number")
        self.B = [as_matrix(f"B[{i}]", b, nx, nu) for i, b in enumerate(self.B)]
        self.D = [as_matrix(f"D[{i}]", d, nx, nw) for i, d in enumerate(self.D)]
        self.C = as_matrix("C", self.C, None, nx)
        for name, size in (("Sx", nx), ("Su", nu), ("Sw", nw), ("Sy", self.C.shape[0])):
            if getattr(self, name) is None:
                setattr(self, name, np.eye(size))
        if (self.Cp is None) != (self.Dp is None) or \
                (self.Cp is not None and not len(self.Cp) == len(self.Dp) == len(self.A)):
            raise DimensionError("LPV model performance output needs Cp and Dp, one of each "
                                 f"per vertex ({len(self.A)})")
        if self.Cp is not None:
            self.Cp = [as_matrix(f"Cp[{i}]", c, None, nx) for i, c in enumerate(self.Cp)]
            self.Dp = [as_matrix(f"Dp[{i}]", d, c.shape[0], nu)
                       for i, (c, d) in enumerate(zip(self.Cp, self.Dp))]

    @property
    def nx(self) -> int:
        """Number of states."""
        return self.A[0].shape[0]

    @property
    def nu(self) -> int:
        """Number of inputs."""
        return self.B[0].shape[1]

    @property
    def ny(self) -> int:
        """Number of measured outputs."""
        return self.C.shape[0]

    @property
    def n_vertices(self) -> int:
        """Number of vertices."""
        return len(self.A)

    def at(self, rho: Sequence[float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(A(rho), B(rho), D(rho)) = sum_r rho_r (A_r, B_r, D_r)``.

        Parameters
        ----------
        rho : sequence of float
            Weights.
        """
        rho = np.asarray(rho, dtype=float)
        return tuple(scheduled(rho, mats) for mats in (self.A, self.B, self.D))

    def normalized(self, Sx, Su, Sw, Sy) -> LPVModel:
        """The model in normalized coordinates (module docstring); ``weights`` then takes a
        normalized state.

        Parameters
        ----------
        Sx, Su, Sw, Sy : array_like
            Diagonals of the scalings of state, input, disturbance, output.
        """
        Sx, Su, Sw, Sy = (np.diag(np.atleast_1d(np.asarray(s, float))) for s in (Sx, Su, Sw, Sy))
        Sxi = np.linalg.inv(Sx)
        return LPVModel(
            A=[Sxi @ a @ Sx for a in self.A], B=[Sxi @ b @ Su for b in self.B],
            D=[Sxi @ d @ Sw for d in self.D], C=np.linalg.inv(Sy) @ self.C @ Sx, Ts=self.Ts,
            weights=ScaledWeights(self.weights, Sx), Sx=Sx, Su=Su, Sw=Sw, Sy=Sy,
            Cp=None if self.Cp is None else [c @ Sx for c in self.Cp],
            Dp=None if self.Dp is None else [d @ Su for d in self.Dp])


@dataclass(frozen=True)
class StrokeWeights:
    """Scheduling ``rho = [(beta^2 - a)/beta^2, a/beta^2]`` with ``a = clip(x[index]^2, 0,
    beta^2)`` (method.md section 2; ``index = 2`` is the stroke ``x3``). A plain object, not a
    closure, so that a designed controller pickles (an exported FMU).

    Attributes
    ----------
    beta : float
        Stroke bound of the polytope [m].
    index : int
        Position of the stroke in the state.
    """

    beta: float
    index: int = 2

    def __call__(self, x: np.ndarray) -> np.ndarray:
        b2 = self.beta * self.beta
        a = min(float(x[self.index]) ** 2, b2)
        return np.array([(b2 - a) / b2, a / b2])


@dataclass(frozen=True)
class ScaledWeights:
    """``weights(Sx xn)``: a physical-state scheduling applied to a normalized state.

    Attributes
    ----------
    base : callable
        The scheduling of the physical state.
    Sx : ndarray
        The state scaling ``x = Sx xn``.
    """

    base: Callable[[np.ndarray], np.ndarray]
    Sx: np.ndarray

    def __call__(self, xn: np.ndarray) -> np.ndarray:
        return self.base(self.Sx @ np.asarray(xn, float))


def stroke_weights(beta: float, index: int = 2) -> Callable[[np.ndarray], np.ndarray]:
    """The :class:`StrokeWeights` scheduling.

    Parameters
    ----------
    beta : float
        Stroke bound of the polytope [m].
    index : int
        Position of the stroke in the state.
    """
    return StrokeWeights(beta, index)


def quarter_car_lpv(params: QuarterCarParameters, Ts: float, beta: float = 0.2,
                    C=None) -> LPVModel:
    """Two-vertex discrete LPV model of the quarter car (method.md section 2), ZOH at ``Ts``,
    with the body acceleration ``x4' = A_4(a) x + B_4 u`` (the continuous model's row, at the
    sample) as its performance output.

    Parameters
    ----------
    params : QuarterCarParameters
        Plant parameters.
    Ts : float
        Control period [s].
    beta : float
        Stroke bound of the polytope [m]: ``a = x3^2`` in ``[0, beta^2]``.
    C : array_like, shape (ny, 4), optional
        Measured outputs; default the stroke and the body velocity (method.md section 3).
    """
    from orftpc_cosim.model.quarter_car import continuous_matrices

    if not (Ts > 0 and beta > 0):
        raise SettingError(f"Ts = {Ts} and beta = {beta} must be > 0")
    C = np.array([[0, 0, 1, 0], [0, 0, 0, 1]], float) if C is None else C
    A, B, D, Cp, Dp = [], [], [], [], []
    for a in (0.0, beta * beta):
        Ac, Bc, Dc = continuous_matrices(params, a)
        Ad, BDd = zoh(Ac, np.hstack([Bc, Dc]), Ts)
        A.append(Ad)
        B.append(BDd[:, :1])
        D.append(BDd[:, 1:])
        Cp.append(Ac[3:4])
        Dp.append(Bc[3:4])
    return LPVModel(A=A, B=B, D=D, C=C, Ts=Ts, weights=stroke_weights(beta), Cp=Cp, Dp=Dp)


#: Default normalization of the quarter car (method.md 5.2).
QUARTER_CAR_SX = (0.01, 0.1, 0.01, 0.1)
