r"""The LMIs of the online robust MPC (method.md 5.2), for cvxpy, and their certificate.

For a state ``x`` (the unit state ``d`` of the rescaled problem, see
:meth:`~orftpc_cosim.control.online.RobustMPC.design`), with ``XX = X + X^T``:

.. math::

    \begin{bmatrix} 1 & d^T \\ d & M_r \end{bmatrix} \succeq 0, \quad
    \begin{bmatrix} \hat Z & s Y \\ s Y^T & XX - M_r \end{bmatrix} \succeq 0 \quad
    \forall r, \qquad \hat Z_{ii} \le 1,

.. math::

    \begin{bmatrix}
    XX - M_r & 0 & (A_r X + B_r Y)^T & (Q^{1/2} X)^T & (R^{1/2} Y)^T \\
    * & \mu_d I & D_r^T & 0 & 0 \\
    * & * & M_j & 0 & 0 \\
    * & * & * & \gamma I & 0 \\
    * & * & * & * & \gamma I
    \end{bmatrix} \succeq 0 \quad \forall (r, j)

(the ``mu_d`` row and column only with a disturbance weight; one ``j`` per ``r`` with a common
Lyapunov matrix, where ``M_r = X`` and the state and input LMIs are one each). With a
performance output ``z_p = C_{p,r} x + D_{p,r} u`` whose ``|z_p|^2`` the stage cost adds (the
body acceleration, whose cost couples state and input), the cost LMI has one more row and
column, ``C_{p,r} X + D_{p,r} Y`` against ``gamma I``: the rows ``Q^{1/2} X``, ``R^{1/2} Y``
stand for the stage cost ``|W x_k + V u_k|^2`` with ``W = [Q^{1/2}; 0; C_p]``,
``V = [0; R^{1/2}; D_p]``, and Kothare's derivation (the Schur complement of
``V(x_{k+1}) - V(x_k) <= -stage cost / gamma`` with ``u = F x``, ``F = Y X^{-1}``) goes through
with ``W X + V Y`` in place of ``[Q^{1/2} X; R^{1/2} Y]``; it stays affine in the vertex
data. The input LMI
is Kothare's ``[Z, Y; Y^T, X^T + X - M_r] >= 0``, ``Z_ii <= 1 / s^2`` of the problem scaled to
the unit state (``s = |x|``), written after the congruence ``diag(s I, I)`` with
``Zhat = s^2 Z``: its bound is 1 at every state, where ``1 / s^2`` made the small states'
problems ill-conditioned; with one input ``Zhat = 1`` (tightened: ``1 - eps``) is no variable
at all. And for constrained outputs ``z = C_z x``,
``|z_j| <= z_max,j`` (Kothare et al. 1996, section 4.2.2):

.. math::

    \begin{bmatrix} XX - M_r & (A_r X + B_r Y)^T C_z^T \\
    C_z (A_r X + B_r Y) & Z_o \end{bmatrix} \succeq 0 \quad \forall r, \qquad
    (Z_o)_{jj} \le z_{max,j}^2 .

With a common ``M_r = X`` it is Kothare's LMI: ``max |C_z A_cl x|^2`` over the invariant
ellipsoid ``{x^T X^{-1} x <= 1}`` is ``C_z A_cl X A_cl^T C_z^T <= Z_o``. With Mao's
parameter-dependent ``M_r`` and ``F = Y X^{-1}`` the same bound over ``{x^T M_r^{-1} x <= 1}``
is ``C_z (A_r X + B_r Y) X^{-1} M_r X^{-T} (\cdot)^T C_z^T``, and
``X^T M_r^{-1} X \succeq X + X^T - M_r`` (from ``(X - M_r)^T M_r^{-1} (X - M_r) \succeq 0``)
makes the LMI above sufficient; it is affine in ``(A_r, B_r, M_r)``, so it holds for every
convex combination with the same weights. :func:`mpc_lmis` builds them from cvxpy
expressions (the problem; from arrays, cvxpy constants). The variables come as
:class:`LMIVariables`, or lie in a solver's solution vector where a :class:`Layout` says;
:func:`certificate_margin` checks a candidate of any solver, against the output bounds of
:func:`output_bounds` and :func:`certified_bounds`, in compiled code that assembles the
same matrices from the candidate's arrays (the tests compare it with cvxpy's assembly on
every form of the problem): from Python, the dozen small matrices per sample cost about a
tenth of a parameter-dependent full solve (``python benchmarks/certificate.py`` prints the
two side by side).

Notes
-----
Kothare, Balakrishnan, Morari (1996), Automatica 32(10), eqs. (9), (11), (17); Mao (2003) for
the parameter-dependent ``M_r``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cache
from typing import NamedTuple

import numpy as np

from orftpc_cosim.control.problem import MPCProblem
from orftpc_cosim.control.solution import Candidate


class LMIVariables(NamedTuple):
    """The decision matrices the LMIs are written in: cvxpy expressions (the program) or
    arrays.

    Attributes
    ----------
    g : expression or float
        ``gamma``.
    X, XX, Y, Z : expressions or ndarrays
        ``X`` (nx, nx), ``X + X^T``, ``Y`` (nu, nx), ``Zhat`` (nu, nu).
    M : sequence of expressions or ndarrays
        ``M_r`` per vertex (the same matrix repeated with a common Lyapunov matrix).
    Zo : expression or ndarray or None
        The output bound matrix ``Z_o`` (with constrained outputs).
    """

    g: object
    X: object
    XX: object
    Y: object
    M: Sequence
    Z: object
    Zo: object = None


@dataclass(frozen=True)
class Entry:
    """Where one decision variable lies in a solution vector.

    Attributes
    ----------
    offset : int
        Its first entry.
    shape : tuple
        Its shape (column-major, as cvxpy lays it out).
    T : ndarray or None
        For a symmetric matrix stored as its upper triangle: the map from that vector to
        the matrix's entries.
    """

    offset: int
    shape: tuple
    T: np.ndarray | None = None

    def read(self, x: np.ndarray) -> np.ndarray:
        """The variable's value in the solution vector ``x``.

        Parameters
        ----------
        x : ndarray
            A solution vector.
        """
        size = math.prod(self.shape) if self.T is None else self.T.shape[1]
        v = x[self.offset:self.offset + size]
        if self.T is None:
            return v.reshape(self.shape, order="F")
        n = self.shape[0]
        return (self.T @ v).reshape(n, n)


@dataclass(frozen=True)
class Layout:
    """The decision matrices of the robust MPC's program in a solution vector.

    Attributes
    ----------
    gamma, Y : Entry
        ``gamma`` and ``Y``.
    X : Entry or None
        ``X``; ``None`` with a common Lyapunov matrix (``X = M``).
    M : tuple of Entry
        ``M_r`` (one with a common Lyapunov matrix).
    Z : Entry or None
        ``Zhat``; ``None`` with one input, where it is the constant ``Zfixed``.
    Zfixed : float
        ``Zhat`` with one input (``1 - strict``).
    Zo, sigma : Entry or None
        The output bound matrix and the soft bounds' slack, where the program has them.
    """

    gamma: Entry
    X: Entry | None
    Y: Entry
    M: tuple
    Z: Entry | None
    Zfixed: float
    Zo: Entry | None = None
    sigma: Entry | None = None

    def candidate(self, x: np.ndarray, outcome: str, solver_time: float, iterations: int,
                  path: str) -> Candidate:
        """The :class:`Candidate` of solution vector ``x``.

        Parameters
        ----------
        x : ndarray
            The solver's primal vector.
        outcome, solver_time, iterations, path
            As :class:`Candidate`.
        """
        Ms = [m.read(x) for m in self.M]
        X = Ms[0] if self.X is None else self.X.read(x)
        Z = self.Z.read(x) if self.Z is not None else np.full((1, 1), self.Zfixed)
        Zo = self.Zo.read(x) if self.Zo is not None else None
        sigma = self.sigma.read(x) if self.sigma is not None else None
        return Candidate(outcome, float(self.gamma.read(x)), X, self.Y.read(x), Ms, Z,
                         solver_time, iterations, Zo, sigma, path)


def mpc_lmis(lib, p: MPCProblem, v: LMIVariables, d_col, uscale=1.0, dscale=1.0) -> list:
    r"""The LMI matrices of the module docstring, in the order: for every ``r`` the state and
    the input LMI, then for every ``(r, j)`` the cost LMI, then for every ``r`` the output
    LMI (with constrained outputs).

    Parameters
    ----------
    lib : module
        ``cvxpy``, passed by the caller: this module imports none (an exported controller
        carries no cvxpy).
    p : MPCProblem
        The problem's data (vertices, weights, outputs).
    v : LMIVariables
        The decision matrices.
    d_col : expression or ndarray, shape (nx, 1)
        The (unit) state as a column.
    uscale : expression or float
        ``s`` of the input LMI (the state's norm).
    dscale : expression or float
        Factor on ``D_r`` (``1/s`` of the rescaling).

    Returns
    -------
    list of (kind, matrix)
        ``kind`` is ``"state"``, ``"input"``, ``"cost"`` or ``"output"``; cost and output
        matrices are not yet symmetrized (the caller uses ``0.5 (M + M^T)``).
    """
    A, B, D, Qh, Rh, common = p.A, p.B, p.D, p.Qh, p.Rh, p.common
    g, X, XX, Y, M, Z = v.g, v.X, v.XX, v.Y, v.M, v.Z
    block = lib.bmat
    nx, nr = A[0].shape[0], len(A)
    nq, nrr = Qh.shape[0], Rh.shape[0]
    zeros = np.zeros
    out = []
    sY = uscale * Y
    for r in range(1 if common else nr):  # with a common M_r = X these are one LMI each
        out.append(("state", block([[np.ones((1, 1)), d_col.T], [d_col, M[r]]])))
        out.append(("input", block([[Z, sY], [sY.T, XX - M[r]]])))
    QX, RY = Qh @ X, Rh @ Y
    gq, gr = g * np.eye(nq), g * np.eye(nrr)
    for r in range(nr):
        AXBY = A[r] @ X + B[r] @ Y
        # the cost's rows: Q^1/2 X, R^1/2 Y and the performance output C_p X + D_p Y
        perf = [(QX, gq), (RY, gr)]
        if p.Cp:
            npf = p.Cp[r].shape[0]
            perf.append((p.Cp[r] @ X + p.Dp[r] @ Y, g * np.eye(npf)))
        sizes = [gi.shape[0] for _, gi in perf]
        for j in range(nr):
            nw = D[r].shape[1] if D else 0
            Dr = dscale * D[r] if D else None
            head = [[XX - M[r]] + ([zeros((nx, nw))] if D else []) + [AXBY.T]
                    + [b.T for b, _ in perf]]
            if D:
                head.append([zeros((nw, nx)), p.mu_d * np.eye(nw), Dr.T]
                            + [zeros((nw, n)) for n in sizes])
            head.append([AXBY] + ([Dr] if D else []) + [M[j]] + [zeros((nx, n)) for n in sizes])
            tail = [[b] + ([zeros((n, nw))] if D else []) + [zeros((n, nx))]
                    + [gi if k == i else zeros((n, sizes[k])) for k in range(len(perf))]
                    for i, ((b, gi), n) in enumerate(zip(perf, sizes))]
            out.append(("cost", block(head + tail)))
            if common:
                break
    if p.nz:
        for r in range(nr):
            CAXBY = p.Cz @ (A[r] @ X + B[r] @ Y)
            out.append(("output", block([[XX - M[r], CAXBY.T], [CAXBY, v.Zo]])))
    return out


def _margin(A: np.ndarray, B: np.ndarray, D: np.ndarray, Qh: np.ndarray, Rh: np.ndarray,
            Cp: np.ndarray, Dp: np.ndarray, Cz: np.ndarray, mu_d: float, common: bool,
            gamma: float, X: np.ndarray, Y: np.ndarray, M: np.ndarray, Z: np.ndarray,
            Zo: np.ndarray, zbound: np.ndarray, d: np.ndarray, s: float) -> float:
    """:func:`certificate_margin`, compiled by :func:`compile_certificate`: each LMI of
    :func:`mpc_lmis` assembled block by block into a stack (the cost LMI's blocks for
    vertices ``(r, j)``: ``XX - M_r`` (``nx``), the disturbance (``nw``), ``M_j`` (``nx``),
    ``Q^{1/2} X`` and ``R^{1/2} Y`` against ``gamma I``, the performance output against
    ``gamma I`` (``npf``)) and symmetrized, then the smallest eigenvalue of each: Householder's
    reduction to a tridiagonal ``T`` (Golub & Van Loan 2013, 8.3.1) and bisection on the
    Sturm count of ``T - t I`` (its LDL^T's negative pivots, 8.4.1) to ``eps |T|`` (the
    reduction's own rounding; ``|T|`` Gershgorin's bound). Not LAPACK's ``syevd`` from
    compiled code: its threaded BLAS competed with the interior-point solver for the cores
    (the solver 35% slower on 2 cores). The reduction and the count are those of the
    solver's step length (:func:`~orftpc_cosim.control.ipm.min_eigenvalue_below`), written
    again here on purpose: compiled code that calls another file's keeps it in numba's
    cache after that file changes (:mod:`~orftpc_cosim.control.ipm`'s docstring), and the
    certificate shares nothing with the solver it checks.

    Parameters
    ----------
    A, B, D : ndarray, shape (nr, nx, nx), (nr, nx, nu), (nr, nx, nw)
        The vertices (``nw = 0`` without a disturbance weight).
    Qh, Rh : ndarray
        ``Q^{1/2}``, ``R^{1/2}`` of the scaled problem.
    Cp, Dp : ndarray, shape (nr, npf, nx), (nr, npf, nu)
        The performance output (``npf = 0`` without one).
    Cz : ndarray, shape (nz, nx)
        The constrained outputs, each divided by its limit (``nz = 0`` without).
    mu_d : float
        The disturbance weight (unused where ``nw = 0``).
    common : bool
        One Lyapunov matrix: one state and one input LMI, one cost LMI per vertex.
    gamma, X, Y, M, Z, Zo
        The candidate (``M`` shape (nr, nx, nx), every vertex's; ``Zo`` shape (nz, nz)).
    zbound : ndarray, shape (nz,)
        The bound on each ``(Z_o)_jj``.
    d : ndarray, shape (nx,)
        The unit state.
    s : float
        The state's norm: the input LMI's ``s Y``, the disturbance's ``D_r / s``.
    """
    nr, nx, nu = A.shape[0], A.shape[1], B.shape[2]
    nw, npf, nz = D.shape[2], Cp.shape[1], Cz.shape[0]
    worst = min(1.0 - np.max(np.diag(Z)), gamma)
    if nz:
        worst = min(worst, np.min(zbound - np.diag(Zo)))
    XX = X + X.T
    nM = 1 if common else nr
    QX, RY = Qh @ X, Rh @ Y
    nq, nrr = QX.shape[0], RY.shape[0]
    w0 = nx                      # the cost LMI's blocks' first rows
    m0 = w0 + nw
    q0 = m0 + nx
    r0 = q0 + nq
    p0 = r0 + nrr
    n = p0 + npf
    count = 2 * nM + nr * nM + (nr if nz else 0)
    stack = np.zeros((count, n, n))
    sizes = np.empty(count, np.int64)
    k = 0
    for r in range(nM):  # the state and the input LMI
        S = stack[k]
        S[0, 0] = 1.0
        S[0, 1:nx + 1] = d
        S[1:nx + 1, 0] = d
        S[1:nx + 1, 1:nx + 1] = M[r]
        sizes[k] = nx + 1
        S = stack[k + 1]
        S[:nu, :nu] = Z
        S[:nu, nu:nu + nx] = s * Y
        S[nu:nu + nx, :nu] = s * Y.T
        S[nu:nu + nx, nu:nu + nx] = XX - M[r]
        sizes[k + 1] = nu + nx
        k += 2
    for r in range(nr):  # the cost LMIs
        AXBY = A[r] @ X + B[r] @ Y
        for j in range(nM):
            S = stack[k]
            S[:nx, :nx] = XX - M[r]
            S[m0:q0, :nx] = AXBY
            S[:nx, m0:q0] = AXBY.T
            S[m0:q0, m0:q0] = M[j]
            S[q0:r0, :nx] = QX
            S[:nx, q0:r0] = QX.T
            S[r0:p0, :nx] = RY
            S[:nx, r0:p0] = RY.T
            if nw:
                Dr = D[r] / s
                S[w0:m0, w0:m0] = mu_d * np.eye(nw)
                S[m0:q0, w0:m0] = Dr
                S[w0:m0, m0:q0] = Dr.T
            if npf:
                P = Cp[r] @ X + Dp[r] @ Y
                S[p0:n, :nx] = P
                S[:nx, p0:n] = P.T
            for i in range(q0, n):
                S[i, i] = gamma
            sizes[k] = n
            k += 1
    if nz:
        for r in range(nr):  # the output LMIs
            CAXBY = Cz @ (A[r] @ X + B[r] @ Y)
            S = stack[k]
            S[:nx, :nx] = XX - M[r]
            S[nx:nx + nz, :nx] = CAXBY
            S[:nx, nx:nx + nz] = CAXBY.T
            S[nx:nx + nz, nx:nx + nz] = Zo
            sizes[k] = nx + nz
            k += 1
    tiny = 1e-300
    for k in range(count):
        m = sizes[k]
        T = 0.5 * (stack[k, :m, :m] + stack[k, :m, :m].T)
        v, p = np.empty(m), np.empty(m)
        e = np.zeros(m)
        for c in range(m - 2):  # Householder: T's column c below the subdiagonal to zero
            norm = 0.0
            for i in range(c + 1, m):
                norm += T[i, c] * T[i, c]
            norm = np.sqrt(norm)
            if norm == 0.0:
                continue
            alpha = -norm if T[c + 1, c] >= 0.0 else norm
            vv = 0.0
            for i in range(c + 1, m):
                v[i] = T[i, c]
            v[c + 1] -= alpha
            for i in range(c + 1, m):
                vv += v[i] * v[i]
            beta = 2.0 / vv
            vp = 0.0
            for i in range(c + 1, m):
                acc = 0.0
                for jj in range(c + 1, m):
                    acc += T[i, jj] * v[jj]
                p[i] = beta * acc
                vp += v[i] * p[i]
            half = 0.5 * beta * vp
            for i in range(c + 1, m):
                p[i] -= half * v[i]
            for i in range(c + 1, m):
                for jj in range(c + 1, m):
                    T[i, jj] -= v[i] * p[jj] + p[i] * v[jj]
            e[c] = alpha
        if m > 1:
            e[m - 2] = T[m - 1, m - 2]
        lo, hi = np.inf, -np.inf  # Gershgorin: every eigenvalue within [lo, hi]
        for i in range(m):
            radius = (abs(e[i - 1]) if i > 0 else 0.0) + abs(e[i])
            lo, hi = min(lo, T[i, i] - radius), max(hi, T[i, i] + radius)
        resolution = 2.2e-16 * max(abs(lo), abs(hi)) + tiny  # eps |T|: the reduction's own
        while hi - lo > resolution:
            t = 0.5 * (lo + hi)
            if t <= lo or t >= hi:
                break
            negative, pivot = False, 1.0
            for i in range(m):
                pivot = T[i, i] - t - (e[i - 1] * e[i - 1] / pivot if i > 0 else 0.0)
                if pivot == 0.0:
                    pivot = -tiny
                if pivot < 0.0:
                    negative = True
                    break
            if negative:
                hi = t
            else:
                lo = t
        worst = min(worst, 0.5 * (lo + hi))
    return worst


@cache
def compile_certificate() -> Callable[..., float]:
    """:func:`_margin` compiled (numba, imported here: an offline controller steps without
    it), once per process, from numba's on-disk cache beside this file when it holds it
    (under a second, numba's import included; the first time on a machine about twenty
    seconds), and called once at one vertex of a one-state problem with the argument types
    of every call, so that no control sample pays for its compilation."""
    import numba

    kernel = numba.njit(cache=True, error_model="numpy", nogil=True)(_margin)
    one, none = np.ones((1, 1, 1)), np.zeros((1, 1, 0))
    kernel(one, one, none, one[0], one[0], np.zeros((1, 0, 1)), np.zeros((1, 0, 1)),
           np.zeros((0, 1)), 0.0, False, 1.0, one[0], one[0], one, one[0], np.zeros((0, 0)),
           np.zeros(0), np.ones(1), 1.0)
    return kernel


def certificate_margin(p: MPCProblem, c: Candidate, d: np.ndarray, s: float,
                       zbound: np.ndarray | None = None) -> float:
    """Smallest eigenvalue over every LMI of :func:`mpc_lmis` at a candidate of the problem
    scaled to the unit state, and the smallest of ``1 - Zhat_ii``, ``zbound_j - (Z_o)_jj``
    and ``gamma``: absolute (in the units of the scaled problem), so the candidate satisfies
    the LMIs when it is ``>= 0``. Independent of the solver that found the candidate.

    Parameters
    ----------
    p : MPCProblem
        The problem.
    c : Candidate
        The candidate (``M`` one matrix with a common Lyapunov matrix).
    d : ndarray, shape (nx,)
        Unit state.
    s : float
        The state's norm (the input LMI's ``s``, ``D_r / s``).
    zbound : ndarray, optional
        Bound on each ``(Z_o)_jj`` (with the slack of the soft form added).
    """
    nr = len(p.A)
    A, B, D, Cp, Dp = p.stacked
    c_ = np.ascontiguousarray
    margin = compile_certificate()
    return float(margin(A, B, D, c_(p.Qh, float), c_(p.Rh, float), Cp, Dp, c_(p.Cz, float),
                        float(p.mu_d or 0.0), bool(p.common), float(c.gamma), c_(c.X, float),
                        c_(c.Y, float), c_(np.stack(c.M * nr if p.common else c.M), float),
                        c_(c.Z, float), np.zeros((0, 0)) if c.Zo is None else c_(c.Zo, float),
                        np.zeros(0) if zbound is None else c_(zbound, float), c_(d, float),
                        float(s)))


def output_bounds(p: MPCProblem, s: float, eps: float) -> np.ndarray:
    """The bounds on ``(Z_o)_jj`` of the problem scaled to the unit state (state norm ``s``),
    the outputs normalized by their limits, tightened by ``eps``: ``(1 - eps) / s^2``.

    Parameters
    ----------
    p : MPCProblem
        The problem.
    s : float
        The state's norm.
    eps : float
        The tightening.
    """
    return np.full(p.nz, (1 - eps) / s**2)


def certified_bounds(p: MPCProblem, s: float, sigma: np.ndarray | None) -> np.ndarray | None:
    """The output bounds a candidate is certified against: the limits untightened,
    ``1 / s^2``, plus the soft form's slack ``sigma``; ``None`` without outputs.

    Parameters
    ----------
    p : MPCProblem
        The problem.
    s : float
        The state's norm.
    sigma : ndarray or None
        The candidate's slack (``None``: the hard form).
    """
    if not p.nz:
        return None
    return output_bounds(p, s, 0.0) + (np.maximum(sigma, 0.0) if sigma is not None else 0.0)


def output_slack(p: MPCProblem, c: Candidate, s: float) -> float:
    """How far a soft candidate's certified output bound lies beyond the limit [output
    units], ``max_j (sqrt((Z_o)_jj) s z_max,j - z_max,j)^+``; 0 for a hard one.

    Parameters
    ----------
    p : MPCProblem
        The problem.
    c : Candidate
        The candidate.
    s : float
        The state's norm.
    """
    if c.sigma is None:
        return 0.0
    bound = np.sqrt(np.maximum(c.Zo.diagonal(), 0.0)) * s * p.zmax
    return float(np.max(np.maximum(bound - p.zmax, 0.0)))
