r"""Online robust MPC for polytopic systems (method.md 5.2): Kothare et al. (1996) with a common
Lyapunov matrix, or Mao (2003) with a parameter-dependent one (the default).

At each sample, for the current state ``x``, solve for ``gamma``, ``X``, ``Y``, ``M_r`` and an
input bound ``Z``:

.. math::

    \min \gamma \;\text{s.t.}\;
    \begin{bmatrix} 1 & x^T \\ x & M_r \end{bmatrix} \succeq 0, \quad
    \begin{bmatrix} Z & Y \\ Y^T & X + X^T - M_r \end{bmatrix} \succeq 0, \quad
    Z_{ii} \le 1 \quad \forall r,

.. math::

    \begin{bmatrix}
    X + X^T - M_r & 0 & (A_r X + B_r Y)^T & (Q^{1/2} X)^T & (R^{1/2} Y)^T \\
    * & \mu_d I & D_r^T & 0 & 0 \\
    * & * & M_j & 0 & 0 \\
    * & * & * & \gamma I & 0 \\
    * & * & * & * & \gamma I
    \end{bmatrix} \succeq 0 \quad \forall (r, j)

(the ``mu_d`` row only with a disturbance weight). The feedback is ``F = Y X^-1``, ``u = F x``;
``V(x) = gamma x^T M(theta)^-1 x`` decreases, ``J <= gamma`` (``gamma (1 + mu_d sum |w|^2)``
with the disturbance row) and ``|u_i| <= umax_i``. With ``lyapunov="common"``, ``M_r = X = X^T``
(Kothare's ``Q``).

Numerics: the LMIs are posed in normalized coordinates ``x_n = Sx^-1 x``, ``u_n = u / umax``
(``Q`` and ``R`` are converted, so ``gamma`` and ``F`` are those of the original coordinates).
The problem is built once with the state as a ``cp.Parameter``; the state enters only the
constant vector of the conic program, which is affine in it, so :meth:`RobustMPC.solve`
computes that vector with one small product and hands the compiled data straight to Clarabel
at its default settings and tolerances (chordal decomposition on: it halves the solve time of
these block-sparse LMIs). ``fast=False`` solves through
``Problem.solve`` instead (the naive path, for comparison).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import clarabel
import cvxpy as cp
import numpy as np
from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import dims_to_solver_cones
from cvxpy.reductions.solvers.conic_solvers.conic_solver import ConicSolver
from scipy import sparse

from orftpc_cosim.errors import DimensionError
from orftpc_cosim.lpv import as_matrix

#: Status codes recorded in traces.
STATUS_CODES = {"optimal": 0, "skipped": 1, "inaccurate": 2, "failed": 3}


@dataclass
class MPCSolution:
    """One sample of :meth:`RobustMPC.solve`.

    Attributes
    ----------
    u : ndarray
        Control input, ``|u_i| <= umax_i``.
    F : ndarray, shape (nu, nx)
        Feedback gain used (the new one, or the last certified one after a failure).
    gamma : float
        Cost bound of the gain used (``nan`` before any certified solve).
    status : str
        ``"optimal"``, ``"skipped"`` (state too small: last gain kept), ``"inaccurate"`` or
        ``"failed"`` (last certified gain kept).
    solve_time : float
        Wall time of the whole call [s]; ``solver_time`` is Clarabel's own share.
    certified : bool
        Whether this sample's solution passed the numerical certificate check.
    """

    u: np.ndarray
    F: np.ndarray
    gamma: float
    status: str
    solve_time: float
    solver_time: float = 0.0
    iterations: int = 0
    certified: bool = False


def _psd_sqrt(M: np.ndarray) -> np.ndarray:
    w, V = np.linalg.eigh(0.5 * (M + M.T))
    return (V * np.sqrt(np.clip(w, 0, None))) @ V.T


class _SymVar:
    """A symmetric matrix variable built from a plain vector (keeps its column in the
    compiled program): ``M = reshape(T m)``."""

    def __init__(self, n: int):
        iu = np.triu_indices(n)
        T = np.zeros((n * n, len(iu[0])))
        for k, (i, j) in enumerate(zip(*iu)):
            T[i * n + j, k] = T[j * n + i, k] = 1.0
        self.n, self.T = n, T
        self.var = cp.Variable(len(iu[0]))
        self.expr = cp.reshape(T @ self.var, (n, n), order="C")

    def value_of(self, vec: np.ndarray) -> np.ndarray:
        return (self.T @ vec).reshape(self.n, self.n)


class RobustMPC:
    r"""Online robust MPC (module docstring) on a polytopic discrete-time system.

    Parameters
    ----------
    vertices : sequence of (A, B) or (A, B, D)
        Discrete vertex matrices, ``A`` (nx, nx), ``B`` (nx, nu), ``D`` (nx, nw).
    Q : array_like, shape (nx, nx)
        State weight, positive semidefinite.
    R : array_like, shape (nu, nu)
        Input weight, positive definite.
    umax : float or array_like, shape (nu,)
        Input bound(s), > 0.
    lyapunov : {"parameter-dependent", "common"}
        Mao (2003) or Kothare (1996).
    disturbance_weight : float, optional
        ``mu_d`` of the disturbance row (needs ``D`` in the vertices).
    state_scale : array_like, shape (nx,), optional
        ``Sx`` of the normalization; default ones.
    min_norm : float
        Below this ``|x_n|`` the solve is skipped and the last gain kept (the problem is
        homogeneous and degenerate at ``x = 0``).
    fast : bool
        Re-solve the compiled Clarabel instance directly (default) or call ``Problem.solve``.
    solver_options : dict, optional
        Clarabel settings (attribute name -> value).

    Raises
    ------
    DimensionError
        For an empty vertex list, non-square or mismatched matrices, ``umax <= 0``, ``Q`` not
        positive semidefinite, ``R`` not positive definite, or an unknown ``lyapunov``.
    """

    def __init__(self, vertices: Sequence, Q, R, umax, lyapunov: str = "parameter-dependent",
                 disturbance_weight: float | None = None, state_scale=None,
                 min_norm: float = 1e-3, fast: bool = True, solver_options: dict | None = None):
        if len(vertices) == 0:
            raise DimensionError("vertices is empty; expected at least one (A, B) pair")
        if lyapunov not in ("parameter-dependent", "common"):
            raise DimensionError(f"lyapunov {lyapunov!r} is unknown; expected "
                                 "'parameter-dependent' or 'common'")
        A0 = np.atleast_2d(np.asarray(vertices[0][0], float))
        nx = A0.shape[0]
        if A0.shape != (nx, nx):
            raise DimensionError(f"vertices[0] matrix A is not square; got shape {A0.shape}")
        def column(m):
            m = np.asarray(m, float)
            return m[:, None] if m.ndim == 1 else m

        nu = column(vertices[0][1]).shape[1]
        self.A, self.B, self.D = [], [], []
        for i, v in enumerate(vertices):
            if len(v) not in (2, 3):
                raise DimensionError(f"vertices[{i}] must be (A, B) or (A, B, D); got {len(v)} "
                                     "matrices")
            self.A.append(as_matrix(f"vertices[{i}] A", v[0], nx, nx))
            self.B.append(as_matrix(f"vertices[{i}] B", column(v[1]), nx, nu))
            if len(v) == 3:
                self.D.append(as_matrix(f"vertices[{i}] D", column(v[2]), nx))
        if disturbance_weight is not None:
            if len(self.D) != len(self.A):
                raise DimensionError("disturbance_weight needs D in every vertex (A, B, D)")
            if not disturbance_weight > 0:
                raise DimensionError(f"disturbance_weight {disturbance_weight} must be > 0")
        Q = as_matrix("Q", Q, nx, nx)
        R = as_matrix("R", R, nu, nu)
        if not np.allclose(Q, Q.T) or np.min(np.linalg.eigvalsh(0.5 * (Q + Q.T))) < -1e-12:
            raise DimensionError("Q is not symmetric positive semidefinite")
        if not np.allclose(R, R.T) or np.min(np.linalg.eigvalsh(0.5 * (R + R.T))) <= 0:
            raise DimensionError("R is not symmetric positive definite")
        umax = np.broadcast_to(np.asarray(umax, float), (nu,)).copy()
        if not np.all(umax > 0):
            raise DimensionError(f"umax must be > 0; got {umax.tolist()}")
        self.nx, self.nu, self.umax, self.lyapunov = nx, nu, umax, lyapunov
        self.Sx = np.ones(nx) if state_scale is None else np.asarray(state_scale, float)
        if self.Sx.shape != (nx,) or not np.all(self.Sx > 0):
            raise DimensionError(f"state_scale must be {nx} positive numbers")
        self.min_norm, self.fast = min_norm, fast
        Sx, Su = np.diag(self.Sx), np.diag(umax)
        Sxi = np.diag(1.0 / self.Sx)
        self._An = [Sxi @ a @ Sx for a in self.A]
        self._Bn = [Sxi @ b @ Su for b in self.B]
        self._Dn = [Sxi @ d for d in self.D] if disturbance_weight is not None else []
        self._Qh, self._Rh = _psd_sqrt(Sx @ Q @ Sx), _psd_sqrt(Su @ R @ Su)
        self.mu_d = disturbance_weight
        self.solver_options = dict(solver_options or {})
        self._build()
        self.F = np.zeros((nu, nx))
        self.gamma = float("nan")
        self.counts = dict.fromkeys(STATUS_CODES, 0)

    # ----- problem -------------------------------------------------------------------------
    def _build(self) -> None:
        nx, nu, nr = self.nx, self.nu, len(self.A)
        self._x = cp.Parameter(nx, name="x")
        self._x.value = np.ones(nx)
        self._g = cp.Variable(name="gamma")
        self._X = cp.Variable((nx, nx), name="X")
        self._Y = cp.Variable((nu, nx), name="Y")
        self._Z = _SymVar(nu)
        if self.lyapunov == "common":
            self._Msym = [_SymVar(nx)]
            X = self._Msym[0].expr
            M = [X] * nr
            XX = 2 * X  # X + X^T with X = M symmetric
        else:
            self._Msym = [_SymVar(nx) for _ in range(nr)]
            M = [m.expr for m in self._Msym]
            X = self._X
            XX = X + X.T
        self._Xexpr = X
        xcol = cp.reshape(self._x, (nx, 1), order="F")
        cons = [self._g >= 0, cp.diag(self._Z.expr) <= 1]
        for r in range(nr):
            cons.append(cp.bmat([[np.ones((1, 1)), xcol.T], [xcol, M[r]]]) >> 0)
            cons.append(cp.bmat([[self._Z.expr, self._Y], [self._Y.T, XX - M[r]]]) >> 0)
        g_eye = lambda k: self._g * np.eye(k)  # noqa: E731
        nz_q, nz_r = self._Qh.shape[0], self._Rh.shape[0]
        for r in range(nr):
            AXBY = self._An[r] @ X + self._Bn[r] @ self._Y
            for j in range(nr):
                if self._Dn:
                    nw = self._Dn[r].shape[1]
                    Zs = np.zeros
                    blk = cp.bmat([
                        [XX - M[r], Zs((nx, nw)), AXBY.T, (self._Qh @ X).T, (self._Rh @ self._Y).T],
                        [Zs((nw, nx)), self.mu_d * np.eye(nw), self._Dn[r].T, Zs((nw, nz_q)),
                         Zs((nw, nz_r))],
                        [AXBY, self._Dn[r], M[j], Zs((nx, nz_q)), Zs((nx, nz_r))],
                        [self._Qh @ X, Zs((nz_q, nw)), Zs((nz_q, nx)), g_eye(nz_q),
                         Zs((nz_q, nz_r))],
                        [self._Rh @ self._Y, Zs((nz_r, nw)), Zs((nz_r, nx)), Zs((nz_r, nz_q)),
                         g_eye(nz_r)],
                    ])
                else:
                    Zs = np.zeros
                    blk = cp.bmat([
                        [XX - M[r], AXBY.T, (self._Qh @ X).T, (self._Rh @ self._Y).T],
                        [AXBY, M[j], Zs((nx, nz_q)), Zs((nx, nz_r))],
                        [self._Qh @ X, Zs((nz_q, nx)), g_eye(nz_q), Zs((nz_q, nz_r))],
                        [self._Rh @ self._Y, Zs((nz_r, nx)), Zs((nz_r, nz_q)), g_eye(nz_r)],
                    ])
                cons.append(0.5 * (blk + blk.T) >> 0)
                if self.lyapunov == "common":
                    break  # M_j = X for every j: one block per r
        self.problem = cp.Problem(cp.Minimize(self._g), cons)
        if self.fast:
            self._compile()

    def _compile(self) -> None:
        """Compile once; keep ``b(x) = b0 + Bx x`` and the rest of the Clarabel data."""
        data, _, _ = self.problem.get_problem_data(cp.CLARABEL)
        pp = data[cp.settings.PARAM_PROB]
        nx = self.nx
        _, _, A0, b0 = pp.apply_parameters({self._x.id: np.zeros(nx)})
        cols = [pp.apply_parameters({self._x.id: e})[3] - b0 for e in np.eye(nx)]
        self._b0, self._Bx = b0, np.column_stack(cols)
        self._cols = pp.var_id_to_col
        q = data["c"]
        n = q.size
        P = sparse.csc_matrix((n, n))
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        for k, v in self.solver_options.items():
            setattr(settings, k, v)
        self._data = (P, q, sparse.csc_matrix(-A0), dims_to_solver_cones(data[ConicSolver.DIMS]),
                      settings)

    def _value(self, var, vec, shape):
        c = self._cols[var.id]
        size = int(np.prod(shape))
        return vec[c:c + size].reshape(shape, order="F")

    def _solve_fast(self, xn: np.ndarray):
        P, q, A, cones, settings = self._data
        sol = clarabel.DefaultSolver(P, q, A, self._b0 + self._Bx @ xn, cones, settings).solve()
        status = str(sol.status)
        vec = np.asarray(sol.x)
        g = float(self._value(self._g, vec, (1,))[0])
        Y = self._value(self._Y, vec, (self.nu, self.nx))
        Ms = [m.value_of(vec[self._cols[m.var.id]:self._cols[m.var.id] + m.var.size])
              for m in self._Msym]
        X = Ms[0] if self.lyapunov == "common" else self._value(self._X, vec, (self.nx, self.nx))
        Zc = self._cols[self._Z.var.id]
        Z = self._Z.value_of(vec[Zc:Zc + self._Z.var.size])
        ok = "Solved" in status and "Almost" not in status
        inacc = "AlmostSolved" in status
        return ok, inacc, g, X, Y, Ms, Z, float(sol.solve_time), int(sol.iterations)

    def _solve_naive(self, xn: np.ndarray):
        self._x.value = xn
        try:
            self.problem.solve(solver=cp.CLARABEL)
        except cp.SolverError:
            return False, False, np.nan, None, None, None, None, 0.0, 0
        st = self.problem.status
        if self._g.value is None:
            return False, False, np.nan, None, None, None, None, 0.0, 0
        Ms = [m.value_of(m.var.value) for m in self._Msym]
        X = Ms[0] if self.lyapunov == "common" else self._X.value
        stats = self.problem.solver_stats
        return (st == cp.OPTIMAL, st == cp.OPTIMAL_INACCURATE, float(self._g.value), X,
                self._Y.value, Ms, self._Z.value_of(self._Z.var.value), stats.solve_time or 0.0,
                stats.num_iters or 0)

    def certificate_margin(self, xn, g, X, Y, Ms, Z) -> float:
        """Smallest eigenvalue over every LMI at a candidate solution (normalized coordinates),
        relative to its size; ``>= -1e-7`` passes."""
        nr = len(self.A)
        M = Ms * nr if self.lyapunov == "common" else Ms
        XX = X + X.T
        worst = min(1.0 - float(np.max(np.diag(Z))), g)
        def rel(m):  # noqa: E306
            m = 0.5 * (m + m.T)
            return float(np.min(np.linalg.eigvalsh(m))) / max(1.0, float(np.max(np.abs(m))))
        for r in range(nr):
            worst = min(worst, rel(np.block([[np.ones((1, 1)), xn[None, :]],
                                             [xn[:, None], M[r]]])))
            worst = min(worst, rel(np.block([[Z, Y], [Y.T, XX - M[r]]])))
            AXBY = self._An[r] @ X + self._Bn[r] @ Y
            for j in range(nr):
                nq, nrr = self._Qh.shape[0], self._Rh.shape[0]
                core = [[XX - M[r], AXBY.T, (self._Qh @ X).T, (self._Rh @ Y).T],
                        [AXBY, M[j], np.zeros((self.nx, nq)), np.zeros((self.nx, nrr))],
                        [self._Qh @ X, np.zeros((nq, self.nx)), g * np.eye(nq),
                         np.zeros((nq, nrr))],
                        [self._Rh @ Y, np.zeros((nrr, self.nx)), np.zeros((nrr, nq)),
                         g * np.eye(nrr)]]
                if self._Dn:
                    nw = self._Dn[r].shape[1]
                    blk = np.block(core)
                    n1 = self.nx
                    ins = np.zeros((blk.shape[0] + nw, blk.shape[1] + nw))
                    idx = np.r_[0:n1, n1 + nw:blk.shape[0] + nw]
                    ins[np.ix_(idx, idx)] = blk
                    ins[n1:n1 + nw, n1:n1 + nw] = self.mu_d * np.eye(nw)
                    ins[n1 + nw + 0:n1 + nw + self.nx, n1:n1 + nw] = self._Dn[r]
                    ins[n1:n1 + nw, n1 + nw:n1 + nw + self.nx] = self._Dn[r].T
                    worst = min(worst, rel(ins))
                else:
                    worst = min(worst, rel(np.block(core)))
        return worst

    # ----- online -------------------------------------------------------------------------
    def solve(self, x) -> MPCSolution:
        """Solve at state ``x`` (original coordinates) and return the control.

        A failed, inaccurate or uncertified solve keeps the last certified gain and counts
        the event in :attr:`counts`; it never raises. ``u`` is clipped to ``umax`` as a last
        guard (the certificate already implies the bound).
        """
        t0 = time.perf_counter()
        x = np.asarray(x, float).reshape(self.nx)
        xn = x / self.Sx
        status, certified, solver_time, iters = "skipped", False, 0.0, 0
        if np.linalg.norm(xn) >= self.min_norm:
            ok, inacc, g, X, Y, Ms, Z, solver_time, iters = (
                self._solve_fast(xn) if self.fast else self._solve_naive(xn))
            if (ok or inacc) and X is not None and np.all(np.isfinite(X)):
                try:
                    Fn = np.linalg.solve(X.T, Y.T).T
                except np.linalg.LinAlgError:
                    Fn = None
                certified = (Fn is not None
                             and self.certificate_margin(xn, g, X, Y, Ms, Z) >= -1e-7)
            if certified:
                self.F = np.diag(self.umax) @ Fn @ np.diag(1.0 / self.Sx)
                self.gamma = g
                status = "optimal" if ok else "inaccurate"
            else:
                status = "inaccurate" if inacc else "failed"
        self.counts[status] += 1
        u = np.clip(self.F @ x, -self.umax, self.umax)
        return MPCSolution(u=u, F=self.F.copy(), gamma=self.gamma, status=status,
                           solve_time=time.perf_counter() - t0, solver_time=solver_time,
                           iterations=iters, certified=certified)
