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
(``Q`` and ``R`` are converted, so ``gamma`` and ``F`` are those of the original coordinates),
and rescaled to the unit state ``x_n / |x_n|`` (:meth:`RobustMPC.design`), each LMI tightened
to ``>= strict I``. The problem is built once with the state, the input bound, the
disturbance scale and the tightening as ``cp.Parameter`` s; they enter only the constant vector
of the conic program, which is affine in them, so :meth:`RobustMPC.solve` computes that vector
with one small product and hands the compiled data straight to Clarabel at its default
settings and tolerances (chordal decomposition on: it halves the solve time of these
block-sparse LMIs). ``fast=False`` solves through ``Problem.solve`` instead (the naive path,
for comparison). The offline mode of method.md 5.3 is :mod:`orftpc_cosim.control.offline`.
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

from orftpc_cosim.errors import DimensionError, InfeasibleLMIError
from orftpc_cosim.model.lpv import as_matrix

#: Status codes recorded in traces.
STATUS_CODES = {"optimal": 0, "skipped": 1, "inaccurate": 2, "failed": 3, "outside": 4}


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
        ``"optimal"``; ``"inaccurate"`` (Clarabel's "almost solved", whose certificate
        passed: the new gain is used); ``"skipped"`` (state too small) or ``"failed"`` (no
        certified solution): the last certified gain is kept.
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


@dataclass
class LMISolution:
    """A certified solution of the LMIs of the module docstring at one state, in normalized
    coordinates (``x_n = Sx^-1 x``, ``u_n = u / umax``).

    Attributes
    ----------
    gamma : float
        Cost bound.
    F : ndarray, shape (nu, nx)
        Normalized gain ``Y X^-1``.
    M : list of ndarray
        ``M_r`` per vertex (one matrix for ``lyapunov="common"``): the set
        ``{x_n : x_n^T M_r^-1 x_n <= 1 for all r}`` is invariant under ``F`` and ``|F x_n| <= 1``
        on it.
    margin : float
        :meth:`RobustMPC.certificate_margin` at the solution.
    """

    gamma: float
    F: np.ndarray
    M: list
    margin: float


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
    strict : float
        Every LMI of the scaled problem (:meth:`solve`) is posed as ``>= strict I`` and the
        input bound as ``Z_ii <= (1 - strict) / s^2``: a slightly tighter problem whose
        solution passes the eigenvalue certificate check. At ``0`` the optimum sits on the
        boundary of the cones and Clarabel's solutions, at its default tolerances, often miss
        the certificate by 1e-7 to 1e-5 (relative). Measured on the paper's true-state run,
        uncertified solves: 61 of 278 at ``0``, 38 at ``1e-6``, 0 at ``1e-4``; the price is
        a cost bound 0.18% above the exact one in the LQR test.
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
                 min_norm: float = 1e-3, fast: bool = True, strict: float = 1e-4,
                 solver_options: dict | None = None):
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
        if not 0 <= strict < 1:
            raise DimensionError(f"strict = {strict} must be in [0, 1)")
        self.min_norm, self.fast, self.strict = min_norm, fast, strict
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

    @property
    def normalized_vertices(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """The vertices ``(Sx^-1 A Sx, Sx^-1 B diag(umax))`` the LMIs are posed with."""
        return list(zip(self._An, self._Bn))

    # ----- problem -------------------------------------------------------------------------
    def _build(self) -> None:
        nx, nu, nr = self.nx, self.nu, len(self.A)
        self._x = cp.Parameter(nx, name="d")
        self._x.value = np.ones(nx)
        self._ubound = cp.Parameter(nonneg=True, name="ubound")
        self._ubound.value = 1.0
        self._dscale = cp.Parameter(nonneg=True, name="dscale")
        self._dscale.value = 1.0
        self._eps = cp.Parameter(nonneg=True, name="strict")
        self._eps.value = self.strict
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
        xcol = cp.reshape(self._x, (nx, 1), order="F")
        eps = self._eps
        cons = [self._g >= 0, cp.diag(self._Z.expr) <= self._ubound]
        for r in range(nr):
            cons.append(cp.bmat([[np.ones((1, 1)), xcol.T], [xcol, M[r]]]) >> eps * np.eye(nx + 1))
            cons.append(cp.bmat([[self._Z.expr, self._Y], [self._Y.T, XX - M[r]]])
                        >> eps * np.eye(nx + nu))
        g_eye = lambda k: self._g * np.eye(k)  # noqa: E731
        nz_q, nz_r = self._Qh.shape[0], self._Rh.shape[0]
        Zs = np.zeros
        for r in range(nr):
            AXBY = self._An[r] @ X + self._Bn[r] @ self._Y
            for j in range(nr):
                if self._Dn:
                    nw = self._Dn[r].shape[1]
                    Dr = self._dscale * self._Dn[r]
                    blk = cp.bmat([
                        [XX - M[r], Zs((nx, nw)), AXBY.T, (self._Qh @ X).T, (self._Rh @ self._Y).T],
                        [Zs((nw, nx)), self.mu_d * np.eye(nw), Dr.T, Zs((nw, nz_q)),
                         Zs((nw, nz_r))],
                        [AXBY, Dr, M[j], Zs((nx, nz_q)), Zs((nx, nz_r))],
                        [self._Qh @ X, Zs((nz_q, nw)), Zs((nz_q, nx)), g_eye(nz_q),
                         Zs((nz_q, nz_r))],
                        [self._Rh @ self._Y, Zs((nz_r, nw)), Zs((nz_r, nx)), Zs((nz_r, nz_q)),
                         g_eye(nz_r)],
                    ])
                else:
                    blk = cp.bmat([
                        [XX - M[r], AXBY.T, (self._Qh @ X).T, (self._Rh @ self._Y).T],
                        [AXBY, M[j], Zs((nx, nz_q)), Zs((nx, nz_r))],
                        [self._Qh @ X, Zs((nz_q, nx)), g_eye(nz_q), Zs((nz_q, nz_r))],
                        [self._Rh @ self._Y, Zs((nz_r, nx)), Zs((nz_r, nz_q)), g_eye(nz_r)],
                    ])
                cons.append(0.5 * (blk + blk.T) >> eps * np.eye(blk.shape[0]))
                if self.lyapunov == "common":
                    break  # M_j = X for every j: one block per r
        self.problem = cp.Problem(cp.Minimize(self._g), cons)
        if self.fast:
            self._compile()

    def _compile(self) -> None:
        """Compile once; keep ``b = b0 + Bx [d; ubound; dscale]`` (affine in the parameters)
        and the rest of the Clarabel data."""
        data, _, _ = self.problem.get_problem_data(cp.CLARABEL)
        pp = data[cp.settings.PARAM_PROB]
        nx = self.nx

        def b_of(d, ubound, dscale):
            return pp.apply_parameters({self._x.id: d, self._ubound.id: np.array(ubound),
                                        self._dscale.id: np.array(dscale),
                                        self._eps.id: np.array(self.strict)})
        _, _, A0, b0 = b_of(np.zeros(nx), 0.0, 0.0)
        cols = [b_of(e, 0.0, 0.0)[3] - b0 for e in np.eye(nx)]
        cols += [b_of(np.zeros(nx), 1.0, 0.0)[3] - b0, b_of(np.zeros(nx), 0.0, 1.0)[3] - b0]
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

    def _solve_fast(self, d: np.ndarray, ubound: float, dscale: float):
        P, q, A, cones, settings = self._data
        b = self._b0 + self._Bx @ np.r_[d, ubound, dscale]
        sol = clarabel.DefaultSolver(P, q, A, b, cones, settings).solve()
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

    def _solve_naive(self, d: np.ndarray, ubound: float, dscale: float):
        self._x.value, self._ubound.value, self._dscale.value = d, ubound, dscale
        self._eps.value = self.strict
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

    def certificate_margin(self, d, g, X, Y, Ms, Z, ubound: float = 1.0,
                           dscale: float = 1.0) -> float:
        """Smallest eigenvalue over every LMI (and ``ubound - Z_ii``) at a candidate solution
        of the scaled problem (see :meth:`design`), each relative to its size; ``>= -1e-7``
        passes."""
        nr, nx = len(self.A), self.nx
        M = Ms * nr if self.lyapunov == "common" else Ms
        XX = X + X.T
        worst = min((ubound - float(np.max(np.diag(Z)))) / max(1.0, ubound), g)

        def rel(m):
            m = 0.5 * (m + m.T)
            return float(np.min(np.linalg.eigvalsh(m))) / max(1.0, float(np.max(np.abs(m))))
        nq, nrr = self._Qh.shape[0], self._Rh.shape[0]
        QX, RY = self._Qh @ X, self._Rh @ Y
        for r in range(nr):
            worst = min(worst, rel(np.block([[np.ones((1, 1)), d[None, :]],
                                             [d[:, None], M[r]]])))
            worst = min(worst, rel(np.block([[Z, Y], [Y.T, XX - M[r]]])))
            AXBY = self._An[r] @ X + self._Bn[r] @ Y
            Dr = dscale * self._Dn[r] if self._Dn else np.zeros((nx, 0))
            nw = Dr.shape[1]
            for j in range(nr):
                z = np.zeros
                blk = np.block([
                    [XX - M[r], z((nx, nw)), AXBY.T, QX.T, RY.T],
                    [z((nw, nx)), (self.mu_d or 0.0) * np.eye(nw), Dr.T, z((nw, nq)),
                     z((nw, nrr))],
                    [AXBY, Dr, M[j], z((nx, nq)), z((nx, nrr))],
                    [QX, z((nq, nw)), z((nq, nx)), g * np.eye(nq), z((nq, nrr))],
                    [RY, z((nrr, nw)), z((nrr, nx)), z((nrr, nq)), g * np.eye(nrr)]])
                worst = min(worst, rel(blk))
        return worst

    def _scaled(self, x) -> tuple[np.ndarray, float]:
        xn = np.asarray(x, float).reshape(self.nx) / self.Sx
        return xn, float(np.linalg.norm(xn))

    def design(self, x, inside: Sequence[np.ndarray] | None = None,
               strict: float | None = None) -> LMISolution:
        r"""Solve the LMIs at state ``x`` (original coordinates), optionally with the nesting
        constraints ``M_r \preceq inside_r`` (Wan & Kothare 2003, normalized coordinates), and
        return the certified solution. ``strict`` overrides the constructor's tightening for
        this solve.

        The LMIs are homogeneous of degree one in ``(gamma, X, Y, M_r, Z)`` except for the
        constant ``1``, the input bound and ``D_r``: with ``s = |x_n|`` and ``d = x_n / s``,
        the substitution ``(gamma, X, Y, M_r, Z) = s^2 (...)~`` (and the congruences
        ``diag(1, s)``, ``diag(s, I)``, ``diag(I/s, I, I/s, I, I)``) turns them into the same
        LMIs at the unit state ``d`` with input bound ``Z~_ii <= 1 / s^2``, ``D_r / s`` and
        nesting bounds ``inside_r / s^2``. That scaled problem is what Clarabel solves, so
        the small states of an offline sequence are as well posed as the large ones;
        ``F = Y~ X~^-1``, ``gamma = s^2 gamma~``, ``M_r = s^2 M~_r``.

        Raises
        ------
        InfeasibleLMIError
            When Clarabel finds no solution, or the certificate (or the nesting) fails the
            eigenvalue check.
        """
        xn, sc = self._scaled(x)
        if sc == 0:
            raise InfeasibleLMIError("robust MPC LMI: the state is zero; the problem is "
                                     "degenerate there (method.md 5.2)")
        ub, ds = 1.0 / sc**2, 1.0 / sc
        cons = list(self.problem.constraints)
        bounds = [np.asarray(b, float) / sc**2 for b in inside or []]
        for m, bound in zip(self._Msym, bounds):
            gap = bound - m.expr
            cons.append(0.5 * (gap + gap.T) >> self._eps * np.eye(self.nx))
        eps = self.strict if strict is None else strict
        self._x.value, self._dscale.value, self._eps.value = xn / sc, ds, eps
        self._ubound.value = (1 - eps) * ub
        problem = cp.Problem(self.problem.objective, cons)
        try:
            problem.solve(solver=cp.CLARABEL, **self.solver_options)
        except cp.SolverError as exc:
            raise InfeasibleLMIError(f"robust MPC LMI: the solver failed ({exc}). "
                                     + self._hint(sc)) from None
        if problem.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
            raise InfeasibleLMIError(f"robust MPC LMI: solver status {problem.status}. "
                                     + self._hint(sc))
        Ms = [m.value_of(m.var.value) for m in self._Msym]
        X = Ms[0] if self.lyapunov == "common" else self._X.value
        Y, g = self._Y.value, float(self._g.value)
        margin = self.certificate_margin(xn / sc, g, X, Y, Ms,
                                         self._Z.value_of(self._Z.var.value), ub, ds)
        for M, bound in zip(Ms, bounds):
            margin = min(margin, float(np.min(np.linalg.eigvalsh(bound - M)))
                         / max(1.0, float(np.max(np.abs(bound)))))
        if margin < -1e-7:
            raise InfeasibleLMIError(f"robust MPC LMI: certificate margin {margin:.3g} < -1e-7. "
                                     + self._hint(sc))
        return LMISolution(gamma=g * sc**2, F=np.linalg.solve(X.T, Y.T).T,
                           M=[sc**2 * M for M in Ms], margin=margin)

    def _hint(self, sc: float) -> str:
        return (f"Likely cause: the state (normalized norm {sc:.3g}) is outside the region "
                "where |u| <= umax can be certified, or it lies outside the previous "
                "ellipsoid; start from a smaller state.")

    # ----- online -------------------------------------------------------------------------
    def solve(self, x) -> MPCSolution:
        """Solve at state ``x`` (original coordinates) and return the control.

        Solves the scaled problem of :meth:`design` (unit state ``d``), where the tightening
        ``strict`` means the same for every state (in ``x_n`` itself it would be an absolute
        margin, large against the ``M_r ~ x_n x_n^T`` of a small state). A failed or
        uncertified solve keeps the last certified gain and counts the event in
        :attr:`counts`; it never raises. ``u`` is clipped to ``umax`` as a last guard (the
        certificate already implies the bound).
        """
        t0 = time.perf_counter()
        x = np.asarray(x, float).reshape(self.nx)
        xn, sc = self._scaled(x)
        status, certified, solver_time, iters = "skipped", False, 0.0, 0
        if sc >= self.min_norm:
            args = (xn / sc, (1 - self.strict) / sc**2, 1.0 / sc)
            ok, inacc, g, X, Y, Ms, Z, solver_time, iters = (
                self._solve_fast(*args) if self.fast else self._solve_naive(*args))
            Fn = None
            if (ok or inacc) and X is not None and np.all(np.isfinite(X)):
                try:
                    Fn = np.linalg.solve(X.T, Y.T).T
                except np.linalg.LinAlgError:
                    Fn = None
                certified = (Fn is not None
                             and self.certificate_margin(xn / sc, g, X, Y, Ms, Z,
                                                         1.0 / sc**2, 1.0 / sc) >= -1e-7)
            if certified:
                self.F = np.diag(self.umax) @ Fn @ np.diag(1.0 / self.Sx)
                self.gamma = g * sc**2
                status = "optimal" if ok else "inaccurate"
            else:
                status = "failed"
        self.counts[status] += 1
        u = np.clip(self.F @ x, -self.umax, self.umax)
        return MPCSolution(u=u, F=self.F.copy(), gamma=self.gamma, status=status,
                           solve_time=time.perf_counter() - t0, solver_time=solver_time,
                           iterations=iters, certified=certified)
