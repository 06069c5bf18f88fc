r"""The robust MPC's problem data (method.md 5.2), built once and read by every part of the MPC:
the LMIs (:mod:`~orftpc_cosim.control.lmi`), the program builder
(:mod:`~orftpc_cosim.control.program`), the certificate and the gain update.

The input is normalized by its bound (``B_r diag(umax)``, ``R`` to ``diag(umax) R
diag(umax)``), so that the input LMI's bound is 1; each constrained output ``z_j = c_j x`` is
normalized by its limit, so that its bound is 1 too. Everything is numpy: a designed MPC
needs no cvxpy to hold it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from orftpc_cosim.control.solution import LYAPUNOV
from orftpc_cosim.errors import DimensionError, SettingError
from orftpc_cosim.model.lpv import as_matrix


@dataclass(frozen=True)
class MPCProblem:
    """The scaled problem of one robust MPC.

    Attributes
    ----------
    A, B, D : tuple of ndarray
        Vertex matrices in the LMIs' coordinates: ``A_r``, ``B_r diag(umax)``, ``D_r`` (empty
        without a disturbance weight).
    Qh, Rh : ndarray
        ``Q^{1/2}`` and ``(diag(umax) R diag(umax))^{1/2}``.
    umax : ndarray, shape (nu,)
        Input bounds.
    mu_d : float or None
        Disturbance weight.
    Cz : ndarray, shape (nz, nx)
        Constrained output rows, each divided by its limit.
    zmax : ndarray, shape (nz,)
        The output limits.
    common : bool
        A common Lyapunov matrix (Kothare) instead of Mao's ``M_r``.
    strict : float
        Tightening: every LMI ``>= strict I``, the bounds ``(1 - strict)`` of theirs.
    soft : bool
        Soft output bounds: relaxed by a slack with an exact penalty.
    slack_weight : float
        The penalty of the soft bounds' slack.
    Cp, Dp : tuple of ndarray
        Performance output per vertex, ``z_p = C_p,r x + D_p,r diag(umax) u``, whose
        ``|z_p|^2`` the cost adds (empty without one).
    nx, nu, nz : int
        State, input and constrained-output dimensions (from the matrices).
    stacked : tuple of ndarray
        ``A, B, D, Cp, Dp`` stacked over the vertices, shapes (nr, nx, nx), (nr, nx, nu),
        (nr, nx, nw), (nr, npf, nx), (nr, npf, nu) (``nw``, ``npf`` 0 without them): the
        compiled certificate's
        (:func:`~orftpc_cosim.control.lmi.certificate_margin`).
    """

    A: tuple
    B: tuple
    D: tuple
    Qh: np.ndarray
    Rh: np.ndarray
    umax: np.ndarray
    mu_d: float | None
    Cz: np.ndarray
    zmax: np.ndarray
    common: bool
    strict: float
    soft: bool
    slack_weight: float
    Cp: tuple = ()
    Dp: tuple = ()
    nx: int = field(init=False)
    nu: int = field(init=False)
    nz: int = field(init=False)
    stacked: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        nx, nu = self.A[0].shape[0], self.B[0].shape[1]
        for name, value in (("nx", nx), ("nu", nu), ("nz", len(self.zmax))):
            object.__setattr__(self, name, int(value))
        nr = len(self.A)

        def stack(ms: tuple, rows: int, cols: int) -> np.ndarray:
            return np.ascontiguousarray(np.stack(ms) if ms else np.zeros((nr, rows, cols)),
                                        float)

        object.__setattr__(self, "stacked", (
            stack(self.A, nx, nx), stack(self.B, nx, nu), stack(self.D, nx, 0),
            stack(self.Cp, 0, nx), stack(self.Dp, 0, nu)))


def _psd_sqrt(M: np.ndarray) -> np.ndarray:
    w, V = np.linalg.eigh(0.5 * (M + M.T))
    return (V * np.sqrt(np.clip(w, 0, None))) @ V.T


def _vertices(vertices: Sequence) -> tuple[list, list, list]:
    """``A``, ``B``, ``D`` lists from ``(A, B)`` or ``(A, B, D)`` vertices, shapes checked."""
    if len(vertices) == 0:
        raise DimensionError("vertices is empty; expected at least one (A, B) pair")
    A0 = np.atleast_2d(np.asarray(vertices[0][0], float))
    nx = A0.shape[0]
    if A0.shape != (nx, nx):
        raise DimensionError(f"vertices[0] matrix A is not square; got shape {A0.shape}")

    def column(m):
        m = np.asarray(m, float)
        return m[:, None] if m.ndim == 1 else m

    nu = column(vertices[0][1]).shape[1]
    A, B, D = [], [], []
    for i, v in enumerate(vertices):
        if len(v) not in (2, 3):
            raise DimensionError(f"vertices[{i}] must be (A, B) or (A, B, D); got {len(v)} "
                                 "matrices")
        A.append(as_matrix(f"vertices[{i}] A", v[0], nx, nx))
        B.append(as_matrix(f"vertices[{i}] B", column(v[1]), nx, nu))
        if len(v) == 3:
            D.append(as_matrix(f"vertices[{i}] D", column(v[2]), nx))
    return A, B, D


def mpc_problem(vertices: Sequence, Q, R, umax, lyapunov: str = "parameter-dependent",
                disturbance_weight: float | None = None,
                output_constraints: Sequence | None = None, soft: bool = True,
                slack_weight: float = 1e6, strict: float = 1e-4,
                performance: Sequence | None = None) -> MPCProblem:
    """The :class:`MPCProblem` of :class:`~orftpc_cosim.control.online.RobustMPC`'s
    arguments (their meaning is documented there), every one checked.

    Parameters
    ----------
    vertices : sequence of (A, B) or (A, B, D)
        Discrete vertex matrices.
    Q, R : array_like
        State weight (positive semidefinite), input weight (positive definite).
    umax : float or array_like
        Input bound(s), > 0.
    lyapunov, disturbance_weight, output_constraints, soft, slack_weight, strict, performance
        As :class:`~orftpc_cosim.control.online.RobustMPC`.

    Raises
    ------
    DimensionError
        For an empty vertex list, non-square or mismatched matrices.
    SettingError
        For any value outside its range (the message names it).
    """
    A, B, D = _vertices(vertices)
    nx, nu = A[0].shape[0], B[0].shape[1]
    if lyapunov not in LYAPUNOV:
        raise SettingError(f"lyapunov {lyapunov!r} is unknown; expected one of "
                           f"{list(LYAPUNOV)}")
    if disturbance_weight is not None:
        if len(D) != len(A):
            raise DimensionError("disturbance_weight needs D in every vertex (A, B, D)")
        if not disturbance_weight > 0:
            raise SettingError(f"disturbance_weight {disturbance_weight} must be > 0")
    Q = as_matrix("Q", Q, nx, nx)
    R = as_matrix("R", R, nu, nu)
    if not np.allclose(Q, Q.T) or np.min(np.linalg.eigvalsh(0.5 * (Q + Q.T))) < -1e-12:
        raise SettingError("Q is not symmetric positive semidefinite")
    if not np.allclose(R, R.T) or np.min(np.linalg.eigvalsh(0.5 * (R + R.T))) <= 0:
        raise SettingError("R is not symmetric positive definite")
    umax = np.broadcast_to(np.asarray(umax, float), (nu,)).copy()
    if not np.all(umax > 0):
        raise SettingError(f"umax must be > 0; got {umax.tolist()}")
    if not 0 <= strict < 1:
        raise SettingError(f"strict = {strict} must be in [0, 1)")
    rows = [np.asarray(r, float).reshape(nx) for r, _ in output_constraints or []]
    zmax = np.array([float(lim) for _, lim in output_constraints or []])
    if not np.all(zmax > 0) or not np.all(np.isfinite(zmax)):
        raise SettingError(f"output constraint limits must be > 0; got {zmax.tolist()}")
    if not slack_weight > 0:
        raise SettingError(f"slack_weight = {slack_weight} must be > 0")
    Su = np.diag(umax)
    Cp, Dp = _performance(performance, len(A), nx, nu)
    # each output normalized by its limit, so that the LMIs' bound is 1 (as for the input)
    Cz = np.array(rows).reshape(len(rows), nx) / zmax[:, None] if rows else np.zeros((0, nx))
    return MPCProblem(A=tuple(A), B=tuple(b @ Su for b in B),
                      D=tuple(D) if disturbance_weight is not None else (),
                      Qh=_psd_sqrt(Q), Rh=_psd_sqrt(Su @ R @ Su), umax=umax,
                      mu_d=disturbance_weight, Cz=Cz, zmax=zmax, common=lyapunov == "common",
                      strict=strict, soft=soft, slack_weight=slack_weight, Cp=Cp,
                      Dp=tuple(d @ Su for d in Dp))


def _performance(performance: Sequence | None, nv: int, nx: int, nu: int) -> tuple:
    """``(C_p,r)``, ``(D_p,r)`` of ``performance``: one ``(C_p, D_p)`` per vertex or one for
    all, each ``(np, nx)`` and ``(np, nu)``; empty without."""
    if performance is None:
        return (), ()
    pairs = list(performance)
    if len(pairs) == 1:
        pairs = pairs * nv
    if len(pairs) != nv:
        raise DimensionError(f"performance has {len(pairs)} (C_p, D_p) pairs for {nv} "
                             "vertices; expected one per vertex (or one for all)")
    Cp = tuple(as_matrix(f"performance[{i}] C_p", c, None, nx) for i, (c, _) in enumerate(pairs))
    Dp = tuple(as_matrix(f"performance[{i}] D_p", d, c.shape[0], nu)
               for i, ((_, d), c) in enumerate(zip(pairs, Cp)))
    return Cp, Dp
