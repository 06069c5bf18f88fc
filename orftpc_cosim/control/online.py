r"""Online robust MPC for polytopic systems (method.md 5.2): Kothare et al. (1996) with a common
Lyapunov matrix, or Mao (2003) with a parameter-dependent one (the default).

At each sample, for the current state ``x``, minimize ``gamma`` over ``X``, ``Y``, ``M_r``
and an input bound ``Z`` subject to the LMIs of :mod:`orftpc_cosim.control.lmi` and
``Z_ii <= 1``. The feedback is ``F = Y X^-1``, ``u = F x``; ``V(x) = gamma x^T M(theta)^-1 x``
decreases, ``J <= gamma`` and ``|u_i| <= umax_i``. With ``lyapunov="common"``,
``M_r = X = X^T`` (Kothare's ``Q``). With a disturbance weight the bound becomes
``J <= gamma (1 + mu_d sum |w|^2)``; the ellipsoid is then no longer invariant, and
``|u| <= umax`` holds by the final clipping, not by the certificate.

Numerics: the input is normalized by ``umax`` (the LMIs' bound is ``Z_ii <= 1``), and every
solve is rescaled to the unit state ``x / |x|`` (:meth:`RobustMPC.design`), each LMI tightened
to ``>= strict I``. The problem is built once with the state, the input bound, the disturbance
scale and the tightening as ``cp.Parameter`` s, so that :class:`~orftpc_cosim.control.compiled.
CompiledProblem` re-solves it with Clarabel directly (``fast=True``, the default;
``fast=False`` calls ``Problem.solve``, for comparison). The offline mode of method.md 5.3 is
:mod:`orftpc_cosim.control.offline`. State normalization is the caller's: the controller
block hands this class the normalized model.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import cvxpy as cp
import numpy as np

from orftpc_cosim.control.compiled import CompiledProblem
from orftpc_cosim.control.lmi import CERTIFICATE_TOL, certificate_margin, mpc_lmis
from orftpc_cosim.errors import DimensionError, InfeasibleLMIError, SettingError
from orftpc_cosim.model.lpv import as_matrix

#: Status codes recorded in traces.
STATUS_CODES = {"optimal": 0, "skipped": 1, "inaccurate": 2, "failed": 3, "outside": 4}
LYAPUNOV = ("parameter-dependent", "common")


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
        Wall time of the whole call [s].
    solver_time : float
        Clarabel's own share of it [s].
    iterations : int
        Clarabel's iterations.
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
    """A certified solution of the LMIs at one state (input normalized by ``umax``).

    Attributes
    ----------
    gamma : float
        Cost bound.
    F : ndarray, shape (nu, nx)
        Gain ``Y X^-1`` (to the normalized input).
    M : list of ndarray
        ``M_r`` per vertex (one matrix for ``lyapunov="common"``): the set
        ``{x : x^T M_r^-1 x <= 1 for all r}`` is invariant under ``F`` and ``|F x| <= 1`` on it.
    margin : float
        :func:`~orftpc_cosim.control.lmi.certificate_margin` at the solution.
    """

    gamma: float
    F: np.ndarray
    M: list
    margin: float


@dataclass
class Candidate:
    """A solver's answer for the scaled problem, before the certificate check.

    Attributes
    ----------
    solved, almost : bool
        Clarabel's "Solved" and "AlmostSolved".
    gamma : float
        Scaled cost bound.
    X, Y, Z : ndarray or None
        The decision matrices (``None`` when the solver returned nothing).
    M : list of ndarray
        ``M_r``.
    solver_time : float
        Clarabel's own time [s].
    iterations : int
        Clarabel's iterations.
    """

    solved: bool
    almost: bool
    gamma: float
    X: np.ndarray | None
    Y: np.ndarray | None
    M: list
    Z: np.ndarray | None
    solver_time: float = 0.0
    iterations: int = 0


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
    min_norm : float
        Below this ``|x|`` the solve is skipped and the last gain kept (the problem is
        homogeneous and degenerate at ``x = 0``).
    fast : bool
        Re-solve the compiled Clarabel instance directly (default) or call ``Problem.solve``.
    strict : float
        Every LMI of the scaled problem is posed as ``>= strict I`` and the input bound as
        ``Z_ii <= (1 - strict) / s^2``: a slightly tighter problem whose solution passes the
        eigenvalue certificate check at Clarabel's default tolerances (the README gives the
        measured effect).
    solver_options : dict, optional
        Clarabel settings (attribute name -> value).

    Raises
    ------
    DimensionError
        For an empty vertex list, non-square or mismatched matrices.
    SettingError
        For ``umax <= 0``, ``Q`` not positive semidefinite, ``R`` not positive definite, an
        unknown ``lyapunov``, ``strict`` outside ``[0, 1)``, a bad ``disturbance_weight``.
    """

    def __init__(self, vertices: Sequence, Q, R, umax, lyapunov: str = "parameter-dependent",
                 disturbance_weight: float | None = None, min_norm: float = 1e-3,
                 fast: bool = True, strict: float = 1e-4, solver_options: dict | None = None):
        self.A, self.B, self.D = _vertices(vertices)
        nx, nu = self.A[0].shape[0], self.B[0].shape[1]
        if lyapunov not in LYAPUNOV:
            raise SettingError(f"lyapunov {lyapunov!r} is unknown; expected one of "
                               f"{list(LYAPUNOV)}")
        if disturbance_weight is not None:
            if len(self.D) != len(self.A):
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
        self.nx, self.nu, self.umax, self.lyapunov = nx, nu, umax, lyapunov
        self.min_norm, self.fast, self.strict = min_norm, fast, strict
        Su = np.diag(umax)
        self._An = list(self.A)
        self._Bn = [b @ Su for b in self.B]
        self._Dn = list(self.D) if disturbance_weight is not None else []
        self._Qh, self._Rh = _psd_sqrt(Q), _psd_sqrt(Su @ R @ Su)
        self.mu_d = disturbance_weight
        self.solver_options = dict(solver_options or {})
        self._build()
        self.F = np.zeros((nu, nx))
        self.gamma = float("nan")
        self.counts = dict.fromkeys(STATUS_CODES, 0)

    @property
    def normalized_vertices(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """The vertices ``(A, B diag(umax))`` the LMIs are posed with."""
        return list(zip(self._An, self._Bn))

    # ----- problem -------------------------------------------------------------------------
    def _build(self) -> None:
        nx, nu = self.nx, self.nu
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
        common = self.lyapunov == "common"
        self._Msym = [_SymVar(nx)] if common else [_SymVar(nx) for _ in self.A]
        if common:
            X = self._Msym[0].expr
            M, XX = [X] * len(self.A), 2 * X  # X + X^T with X = M symmetric
        else:
            M, X = [m.expr for m in self._Msym], self._X
            XX = X + X.T
        xcol = cp.reshape(self._x, (nx, 1), order="F")
        cons = [self._g >= 0, cp.diag(self._Z.expr) <= self._ubound]
        for kind, m in mpc_lmis(cp, xcol, self._g, X, XX, self._Y, M, self._Z.expr, self._An,
                                self._Bn, self._Dn, self._Qh, self._Rh, self.mu_d,
                                self._dscale, common):
            if kind == "cost":
                m = 0.5 * (m + m.T)
            cons.append(m >> self._eps * np.eye(m.shape[0]))
        self.problem = cp.Problem(cp.Minimize(self._g), cons)
        self._compiled = (CompiledProblem(self.problem, [self._x, self._ubound, self._dscale],
                                          {self._eps: self.strict}, self.solver_options)
                          if self.fast else None)

    def _candidate_fast(self, d: np.ndarray, ubound: float, dscale: float) -> Candidate:
        c = self._compiled
        s = c.solve(np.r_[d, ubound, dscale])
        Ms = [m.value_of(c.value(m.var, s.x)) for m in self._Msym]
        X = Ms[0] if self.lyapunov == "common" else c.value(self._X, s.x)
        return Candidate("Solved" in s.status and "Almost" not in s.status,
                         "AlmostSolved" in s.status, float(c.value(self._g, s.x)), X,
                         c.value(self._Y, s.x), Ms, self._Z.value_of(c.value(self._Z.var, s.x)),
                         s.solver_time, s.iterations)

    def _candidate_naive(self, d: np.ndarray, ubound: float, dscale: float) -> Candidate:
        self._x.value, self._ubound.value, self._dscale.value = d, ubound, dscale
        self._eps.value = self.strict
        try:
            self.problem.solve(solver=cp.CLARABEL)
        except cp.SolverError:
            return Candidate(False, False, np.nan, None, None, [], None)
        if self._g.value is None:
            return Candidate(False, False, np.nan, None, None, [], None)
        Ms = [m.value_of(m.var.value) for m in self._Msym]
        X = Ms[0] if self.lyapunov == "common" else self._X.value
        stats = self.problem.solver_stats
        st = self.problem.status
        return Candidate(st == cp.OPTIMAL, st == cp.OPTIMAL_INACCURATE, float(self._g.value), X,
                         self._Y.value, Ms, self._Z.value_of(self._Z.var.value),
                         stats.solve_time or 0.0, stats.num_iters or 0)

    def certificate_margin(self, d, g, X, Y, Ms, Z, ubound: float = 1.0,
                           dscale: float = 1.0) -> float:
        """:func:`~orftpc_cosim.control.lmi.certificate_margin` of a candidate of the scaled
        problem (see :meth:`design`).

        Parameters
        ----------
        d, g, X, Y, Ms, Z
            The candidate (see :func:`~orftpc_cosim.control.lmi.certificate_margin`).
        ubound, dscale : float
            Input bound and disturbance scale of the scaled problem.
        """
        M = Ms * len(self.A) if self.lyapunov == "common" else Ms
        return certificate_margin(d, g, X, Y, M, Z, self._An, self._Bn, self._Dn, self._Qh,
                                  self._Rh, self.mu_d or 0.0, ubound, dscale,
                                  self.lyapunov == "common")

    def design(self, x, inside: Sequence[np.ndarray] | None = None,
               strict: float | None = None) -> LMISolution:
        r"""Solve the LMIs at state ``x``, optionally with the nesting constraints
        ``M_r \preceq inside_r`` (Wan & Kothare 2003), and return the certified solution.
        ``strict`` overrides the constructor's tightening for this solve.

        The LMIs are homogeneous of degree one in ``(gamma, X, Y, M_r, Z)`` except for the
        constant ``1``, the input bound and ``D_r``: with ``s = |x|`` and ``d = x / s``,
        the substitution ``(gamma, X, Y, M_r, Z) = s^2 (...)~`` (and the congruences
        ``diag(1, s)``, ``diag(s, I)``, ``diag(I/s, I, I/s, I, I)``) turns them into the same
        LMIs at the unit state ``d`` with input bound ``Z~_ii <= 1 / s^2``, ``D_r / s`` and
        nesting bounds ``inside_r / s^2``. That scaled problem is what Clarabel solves, so
        the small states of an offline sequence are as well posed as the large ones;
        ``F = Y~ X~^-1``, ``gamma = s^2 gamma~``, ``M_r = s^2 M~_r``.
        Parameters
        ----------
        x : array_like
            State.
        inside : sequence of ndarray, optional
            Nesting bounds ``M_r <= inside_r``.
        strict : float, optional
            Tightening for this solve.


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
        if margin < -CERTIFICATE_TOL:
            raise InfeasibleLMIError(f"robust MPC LMI: certificate margin {margin:.3g} < "
                                     f"-{CERTIFICATE_TOL:g}. " + self._hint(sc))
        return LMISolution(gamma=g * sc**2, F=np.linalg.solve(X.T, Y.T).T,
                           M=[sc**2 * M for M in Ms], margin=margin)

    def _scaled(self, x) -> tuple[np.ndarray, float]:
        xn = np.asarray(x, float).reshape(self.nx)
        return xn, float(np.linalg.norm(xn))

    def _hint(self, sc: float) -> str:
        return (f"Likely cause: the state (norm {sc:.3g}) is outside the region where "
                "|u| <= umax can be certified, or it lies outside the previous ellipsoid; "
                "start from a smaller state.")

    # ----- online -------------------------------------------------------------------------
    def solve(self, x) -> MPCSolution:
        """Solve at state ``x`` and return the control.

        Solves the scaled problem of :meth:`design` (unit state ``d``), where the tightening
        ``strict`` means the same for every state. A failed or uncertified solve keeps the
        last certified gain and counts the event in :attr:`counts`; it never raises. ``u``
        is clipped to ``umax`` as a last guard (without a disturbance row the certificate
        already implies the bound).

        Parameters
        ----------
        x : array_like
            State.
        """
        t0 = time.perf_counter()
        x = np.asarray(x, float).reshape(self.nx)
        xn, sc = self._scaled(x)
        status, certified, solver_time, iters = "skipped", False, 0.0, 0
        if sc >= self.min_norm:
            args = (xn / sc, (1 - self.strict) / sc**2, 1.0 / sc)
            c = self._candidate_fast(*args) if self.fast else self._candidate_naive(*args)
            solver_time, iters = c.solver_time, c.iterations
            Fn = None
            if (c.solved or c.almost) and c.X is not None and np.all(np.isfinite(c.X)):
                try:
                    Fn = np.linalg.solve(c.X.T, c.Y.T).T
                except np.linalg.LinAlgError:
                    Fn = None
                certified = (Fn is not None
                             and self.certificate_margin(xn / sc, c.gamma, c.X, c.Y, c.M, c.Z,
                                                         1.0 / sc**2, 1.0 / sc)
                             >= -CERTIFICATE_TOL)
            if certified:
                self.F = np.diag(self.umax) @ Fn
                self.gamma = c.gamma * sc**2
                status = "optimal" if c.solved else "inaccurate"
            else:
                status = "failed"
        self.counts[status] += 1
        u = np.clip(self.F @ x, -self.umax, self.umax)
        return MPCSolution(u=u, F=self.F.copy(), gamma=self.gamma, status=status,
                           solve_time=time.perf_counter() - t0, solver_time=solver_time,
                           iterations=iters, certified=certified)
