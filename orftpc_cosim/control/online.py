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
from orftpc_cosim.control.solution import LYAPUNOV, STATUS_CODES, LMISolution, MPCSolution
from orftpc_cosim.errors import DimensionError, InfeasibleLMIError, SettingError
from orftpc_cosim.model.lpv import as_matrix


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
    Zo : ndarray or None
        Output bound matrix (with output constraints).
    sigma : ndarray or None
        Slack of the soft output bounds.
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
    Zo: np.ndarray | None = None
    sigma: np.ndarray | None = None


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


class _Program:
    """The LMI program of a :class:`RobustMPC`: its cvxpy variables and parameters, the
    problem, and (for the fast path) the compiled Clarabel data. ``soft`` adds the slack of
    the output bounds and its weight in the objective."""

    def __init__(self, mpc: RobustMPC, soft: bool):
        nx, nu = mpc.nx, mpc.nu
        self.common = mpc.lyapunov == "common"
        self.x = cp.Parameter(nx, name="d")
        self.x.value = np.ones(nx)
        self.ubound = cp.Parameter(nonneg=True, name="ubound")
        self.ubound.value = 1.0
        self.dscale = cp.Parameter(nonneg=True, name="dscale")
        self.dscale.value = 1.0
        self.eps = cp.Parameter(nonneg=True, name="strict")
        self.eps.value = mpc.strict
        self.g = cp.Variable(name="gamma")
        self.X = cp.Variable((nx, nx), name="X")
        self.Y = cp.Variable((nu, nx), name="Y")
        self.Z = _SymVar(nu)
        self.Msym = [_SymVar(nx)] if self.common else [_SymVar(nx) for _ in mpc.A]
        if self.common:
            X = self.Msym[0].expr
            M, XX = [X] * len(mpc.A), 2 * X  # X + X^T with X = M symmetric
        else:
            M, X = [m.expr for m in self.Msym], self.X
            XX = X + X.T
        xcol = cp.reshape(self.x, (nx, 1), order="F")
        cons = [self.g >= 0, cp.diag(self.Z.expr) <= self.ubound]
        objective = self.g
        nz = len(mpc.zmax)
        self.Zo = _SymVar(nz) if nz else None
        # a plain variable with its sign as a constraint: cvxpy replaces variables that carry
        # attributes, and the compiled path reads this one by its id
        self.sigma = cp.Variable(nz, name="sigma") if nz and soft else None
        self.zbound = cp.Parameter(nz, nonneg=True, name="zbound") if nz else None
        parameters = [self.x, self.ubound, self.dscale]
        if nz:
            self.zbound.value = np.ones(nz)
            bound = self.zbound + self.sigma if soft else self.zbound
            cons.append(cp.diag(self.Zo.expr) <= bound)
            parameters.append(self.zbound)
            if soft:
                cons.append(self.sigma >= 0)
                objective = self.g + mpc.slack_weight * cp.sum(self.sigma)
        for kind, m in mpc_lmis(cp, xcol, self.g, X, XX, self.Y, M, self.Z.expr, mpc._An,
                                mpc._Bn, mpc._Dn, mpc._Qh, mpc._Rh, mpc.mu_d, self.dscale,
                                self.common, mpc.Cz if nz else None,
                                self.Zo.expr if nz else None):
            if kind in ("cost", "output"):
                m = 0.5 * (m + m.T)
            cons.append(m >> self.eps * np.eye(m.shape[0]))
        self.problem = cp.Problem(cp.Minimize(objective), cons)
        self.strict = mpc.strict
        self.compiled = (CompiledProblem(self.problem, parameters, {self.eps: mpc.strict},
                                         mpc.solver_options) if mpc.fast else None)

    def candidate_fast(self, d: np.ndarray, ubound: float, dscale: float,
                       zbound: np.ndarray) -> Candidate:
        """Solve the compiled data at these parameters."""
        c = self.compiled
        s = c.solve(np.r_[d, ubound, dscale, zbound])
        Ms = [m.value_of(c.value(m.var, s.x)) for m in self.Msym]
        X = Ms[0] if self.common else c.value(self.X, s.x)
        Zo = self.Zo.value_of(c.value(self.Zo.var, s.x)) if self.Zo is not None else None
        sigma = c.value(self.sigma, s.x) if self.sigma is not None else None
        return Candidate("Solved" in s.status and "Almost" not in s.status,
                         "AlmostSolved" in s.status, float(c.value(self.g, s.x)), X,
                         c.value(self.Y, s.x), Ms, self.Z.value_of(c.value(self.Z.var, s.x)),
                         s.solver_time, s.iterations, Zo, sigma)

    def candidate_naive(self, d: np.ndarray, ubound: float, dscale: float,
                        zbound: np.ndarray) -> Candidate:
        """Solve through ``Problem.solve`` at these parameters."""
        self.x.value, self.ubound.value, self.dscale.value = d, ubound, dscale
        if self.zbound is not None:
            self.zbound.value = zbound
        self.eps.value = self.strict
        try:
            self.problem.solve(solver=cp.CLARABEL)
        except cp.SolverError:
            return Candidate(False, False, np.nan, None, None, [], None)
        if self.g.value is None:
            return Candidate(False, False, np.nan, None, None, [], None)
        stats = self.problem.solver_stats
        st = self.problem.status
        return self.values(st == cp.OPTIMAL, st == cp.OPTIMAL_INACCURATE,
                           stats.solve_time or 0.0, stats.num_iters or 0)

    def values(self, solved: bool, almost: bool, solver_time: float = 0.0,
               iterations: int = 0) -> Candidate:
        """The candidate of the last cvxpy solve."""
        Ms = [m.value_of(m.var.value) for m in self.Msym]
        X = Ms[0] if self.common else self.X.value
        Zo = self.Zo.value_of(self.Zo.var.value) if self.Zo is not None else None
        sigma = np.asarray(self.sigma.value) if self.sigma is not None else None
        return Candidate(solved, almost, float(self.g.value), X, self.Y.value, Ms,
                         self.Z.value_of(self.Z.var.value), solver_time, iterations, Zo, sigma)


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
    output_constraints : sequence of (row, limit), optional
        Constrained outputs ``z_j = row_j x`` (``row`` of length ``nx``, in the coordinates of
        the vertices) with ``|z_j| <= limit_j`` (:mod:`~orftpc_cosim.control.lmi`).
    soft : bool
        Soft output bounds (default): where the hard problem has no certified solution, a
        second problem with ``(Z_o)_jj <= z_max,j^2 + sigma_j``, ``sigma >= 0`` and
        ``slack_weight * sum(sigma)`` added to the objective gives a certified gain with a
        relaxed bound (recorded as :attr:`MPCSolution.slack`), so the slack is zero whenever
        the hard problem is feasible. ``False``: such a solve fails (the last gain is kept).
    slack_weight : float
        Weight of the slack in the soft problem (in the units of the scaled problem, the
        outputs normalized by their limits).

    Raises
    ------
    DimensionError
        For an empty vertex list, non-square or mismatched matrices.
    SettingError
        For ``umax <= 0``, ``Q`` not positive semidefinite, ``R`` not positive definite, an
        unknown ``lyapunov``, ``strict`` outside ``[0, 1)``, a bad ``disturbance_weight``,
        output limits that are not positive.
    """

    def __init__(self, vertices: Sequence, Q, R, umax, lyapunov: str = "parameter-dependent",
                 disturbance_weight: float | None = None, min_norm: float = 1e-3,
                 fast: bool = True, strict: float = 1e-4, solver_options: dict | None = None,
                 output_constraints: Sequence | None = None, soft: bool = True,
                 slack_weight: float = 1e3):
        self._arguments = dict(vertices=vertices, Q=Q, R=R, umax=umax, lyapunov=lyapunov,
                               disturbance_weight=disturbance_weight, min_norm=min_norm,
                               fast=fast, strict=strict, solver_options=solver_options,
                               output_constraints=output_constraints, soft=soft,
                               slack_weight=slack_weight)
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
        rows = [np.asarray(r, float).reshape(nx) for r, _ in output_constraints or []]
        self.zmax = np.array([float(lim) for _, lim in output_constraints or []])
        if not np.all(self.zmax > 0) or not np.all(np.isfinite(self.zmax)):
            raise SettingError(f"output constraint limits must be > 0; got {self.zmax.tolist()}")
        # each output normalized by its limit, so that the LMIs' bound is 1 (as for the input)
        self.Cz = (np.array(rows).reshape(len(rows), nx) / self.zmax[:, None]
                   if rows else np.zeros((0, nx)))
        if not slack_weight > 0:
            raise SettingError(f"slack_weight = {slack_weight} must be > 0")
        self.soft, self.slack_weight = soft, slack_weight
        self._build()
        self.F = np.zeros((nu, nx))
        self.gamma = float("nan")
        self.counts = dict.fromkeys(STATUS_CODES, 0)

    def __getstate__(self) -> dict:
        """Pickled as its arguments and its state between samples (the last certified gain,
        its bound and the counts): the cvxpy problem is rebuilt on loading, the same."""
        return dict(arguments=self._arguments, F=self.F, gamma=self.gamma, counts=self.counts)

    def __setstate__(self, state: dict) -> None:
        self.__init__(**state["arguments"])
        self.F, self.gamma, self.counts = state["F"], state["gamma"], state["counts"]

    @property
    def normalized_vertices(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """The vertices ``(A, B diag(umax))`` the LMIs are posed with."""
        return list(zip(self._An, self._Bn))

    # ----- problem -------------------------------------------------------------------------
    def _build(self) -> None:
        self._hard = _Program(self, soft=False)
        self._soft = _Program(self, soft=True) if len(self.zmax) and self.soft else None
        self.problem = self._hard.problem

    def _zbound_at(self, sc: float, eps: float) -> np.ndarray:
        """The bounds on ``(Z_o)_jj`` of the problem scaled to the unit state, the outputs
        normalized by their limits: ``(1 - eps) / s^2``."""
        return np.full(len(self.zmax), (1 - eps) / sc**2)

    def certificate_margin(self, d, g, X, Y, Ms, Z, ubound: float = 1.0,
                           dscale: float = 1.0, Zo=None, zbound=None) -> float:
        """:func:`~orftpc_cosim.control.lmi.certificate_margin` of a candidate of the scaled
        problem (see :meth:`design`).

        Parameters
        ----------
        d, g, X, Y, Ms, Z
            The candidate (see :func:`~orftpc_cosim.control.lmi.certificate_margin`).
        ubound, dscale : float
            Input bound and disturbance scale of the scaled problem.
        Zo, zbound : ndarray, optional
            Output bound matrix and the output bounds (with outputs).
        """
        M = Ms * len(self.A) if self.lyapunov == "common" else Ms
        nz = len(self.zmax)
        return certificate_margin(d, g, X, Y, M, Z, self._An, self._Bn, self._Dn, self._Qh,
                                  self._Rh, self.mu_d or 0.0, ubound, dscale,
                                  self.lyapunov == "common", self.Cz if nz else None, Zo,
                                  zbound)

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
        try:
            return self._design(self._hard, xn, sc, inside, strict)
        except InfeasibleLMIError:
            if self._soft is None:
                raise
            return self._design(self._soft, xn, sc, inside, strict)

    def _design(self, prog: _Program, xn: np.ndarray, sc: float, inside, strict) -> LMISolution:
        ub, ds = 1.0 / sc**2, 1.0 / sc
        cons = list(prog.problem.constraints)
        bounds = [np.asarray(b, float) / sc**2 for b in inside or []]
        for m, bound in zip(prog.Msym, bounds):
            gap = bound - m.expr
            cons.append(0.5 * (gap + gap.T) >> prog.eps * np.eye(self.nx))
        eps = self.strict if strict is None else strict
        prog.x.value, prog.dscale.value, prog.eps.value = xn / sc, ds, eps
        prog.ubound.value = (1 - eps) * ub
        zbound = self._zbound_at(sc, eps) if prog.zbound is not None else None
        if zbound is not None:
            prog.zbound.value = zbound
        problem = cp.Problem(prog.problem.objective, cons)
        what = "robust MPC LMI" + (" with the output limits" if zbound is not None else "")
        try:
            problem.solve(solver=cp.CLARABEL, **self.solver_options)
        except cp.SolverError as exc:
            raise InfeasibleLMIError(f"{what}: the solver failed ({exc}). "
                                     + self._hint(sc)) from None
        if problem.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
            raise InfeasibleLMIError(f"{what}: solver status {problem.status}. "
                                     + self._hint(sc))
        c = prog.values(True, False)
        margin = self.certificate_margin(xn / sc, c.gamma, c.X, c.Y, c.M, c.Z, ub, ds, c.Zo,
                                         self._relaxed(zbound, c.sigma))
        for M, bound in zip(c.M, bounds):
            margin = min(margin, float(np.min(np.linalg.eigvalsh(bound - M)))
                         / max(1.0, float(np.max(np.abs(bound)))))
        if margin < -CERTIFICATE_TOL:
            raise InfeasibleLMIError(f"{what}: certificate margin {margin:.3g} < "
                                     f"-{CERTIFICATE_TOL:g}. " + self._hint(sc))
        return LMISolution(gamma=c.gamma * sc**2, F=np.linalg.solve(c.X.T, c.Y.T).T,
                           M=[sc**2 * M for M in c.M], margin=margin,
                           slack=self._slack(c, sc))

    def _slack(self, c: Candidate, sc: float) -> float:
        """How far a soft candidate's certified output bound lies beyond the limit [output
        units]; 0 for a hard one."""
        if c.sigma is None:
            return 0.0
        bound = np.sqrt(np.maximum(c.Zo.diagonal(), 0.0)) * sc * self.zmax
        return float(np.max(np.maximum(bound - self.zmax, 0.0)))

    @staticmethod
    def _relaxed(zbound: np.ndarray | None, sigma: np.ndarray | None) -> np.ndarray | None:
        """The output bounds a candidate is certified against (bound plus slack)."""
        if zbound is None:
            return None
        return zbound + (np.maximum(sigma, 0.0) if sigma is not None else 0.0)

    def _certified_gain(self, c: Candidate, d: np.ndarray, sc: float,
                        zbound: np.ndarray) -> np.ndarray | None:
        """``Y X^-1`` of a candidate that passes the certificate check, else ``None``."""
        if not (c.solved or c.almost) or c.X is None or not np.all(np.isfinite(c.X)):
            return None
        try:
            Fn = np.linalg.solve(c.X.T, c.Y.T).T
        except np.linalg.LinAlgError:
            return None
        margin = self.certificate_margin(d, c.gamma, c.X, c.Y, c.M, c.Z, 1.0 / sc**2, 1.0 / sc,
                                         c.Zo, self._relaxed(zbound if len(zbound) else None,
                                                             c.sigma))
        return Fn if margin >= -CERTIFICATE_TOL else None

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
        status, certified, solver_time, iters, slack = "skipped", False, 0.0, 0, 0.0
        if sc >= self.min_norm:
            status = "failed"
            zbound = self._zbound_at(sc, self.strict)
            args = (xn / sc, (1 - self.strict) / sc**2, 1.0 / sc, zbound)
            for prog in (self._hard, self._soft):  # the soft bounds only where hard ones fail
                if prog is None:
                    break
                c = prog.candidate_fast(*args) if self.fast else prog.candidate_naive(*args)
                solver_time, iters = solver_time + c.solver_time, iters + c.iterations
                Fn = self._certified_gain(c, xn / sc, sc, zbound)
                if Fn is not None:
                    certified = True
                    self.F = np.diag(self.umax) @ Fn
                    self.gamma = c.gamma * sc**2
                    status = "optimal" if c.solved else "inaccurate"
                    slack = self._slack(c, sc)
                    break
        self.counts[status] += 1
        u = np.clip(self.F @ x, -self.umax, self.umax)
        return MPCSolution(u=u, F=self.F.copy(), gamma=self.gamma, status=status,
                           solve_time=time.perf_counter() - t0, solver_time=solver_time,
                           iterations=iters, certified=certified, slack=slack)
