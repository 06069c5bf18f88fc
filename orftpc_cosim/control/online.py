r"""Online robust MPC for polytopic systems (method.md 5.2): Kothare et al. (1996) with a common
Lyapunov matrix, or Mao (2003) with a parameter-dependent one (the default).

At each sample, for the current state ``x``, minimize ``gamma`` over ``X``, ``Y``, ``M_r``
and an input bound ``Z`` subject to the LMIs of :mod:`orftpc_cosim.control.lmi` and
``Z_ii <= 1``. The feedback is ``F = Y X^-1``, ``u = F x``; ``V(x) = gamma x^T M(theta)^-1 x``
decreases, ``J <= gamma`` and ``|u_i| <= umax_i``. With ``lyapunov="common"``,
``M_r = X = X^T`` (Kothare's ``Q``). With a disturbance weight the bound becomes
``J <= gamma (1 + mu_d sum |w|^2)``; the ellipsoid is then no longer invariant: a new gain
still keeps ``|u| <= umax`` at its own state, but a gain kept to later samples has no
guarantee there, and the final clipping enforces the bound (the samples it changes are
counted).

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
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import cvxpy as cp
import numpy as np

from orftpc_cosim.control.compiled import CompiledProblem
from orftpc_cosim.control.lmi import certificate_margin, mpc_lmis
from orftpc_cosim.control.solution import (
    LYAPUNOV,
    SOLVE_PATHS,
    SOLVERS,
    STATUS_CODES,
    LMISolution,
    MPCSolution,
)
from orftpc_cosim.errors import DimensionError, InfeasibleLMIError, SettingError
from orftpc_cosim.model.lpv import as_matrix
from orftpc_cosim.sdp import SymmetricVariable, solve_well_posed

#: Relative suboptimality of a design solve's selected point (:meth:`RobustMPC.design`).
DESIGN_DELTA = 1e-5
#: Centrality at which the online ipm stops: the point on the central path whose gap is
#: ``gap_rel`` of gamma, to this relative accuracy (a unique point, where the optimum's face
#: leaves the gain free; :class:`~orftpc_cosim.control.ipm.InteriorPoint`'s ``center``).
CENTRALITY = 1e-6


@dataclass
class Candidate:
    """A solver's answer for the scaled problem, before the certificate check.

    Attributes
    ----------
    outcome : str
        ``"solved"``, ``"inaccurate"`` (Clarabel's "almost solved"), ``"infeasible"`` or
        ``"stall"`` (anything else: iteration limit, numerical trouble).
    gamma : float
        Scaled cost bound.
    X, Y, Z : ndarray or None
        The decision matrices (``None`` when the solver returned nothing).
    M : list of ndarray
        ``M_r``.
    solver_time : float
        The solvers' own time [s].
    iterations : int
        Their iterations.
    Zo : ndarray or None
        Output bound matrix (with output constraints).
    sigma : ndarray or None
        Slack of the soft output bounds.
    path : str
        Which solve gave it: ``"ipm"`` (warm-started), ``"ipm-cold"`` or ``"clarabel"``.
    """

    outcome: str
    gamma: float
    X: np.ndarray | None
    Y: np.ndarray | None
    M: list
    Z: np.ndarray | None
    solver_time: float = 0.0
    iterations: int = 0
    Zo: np.ndarray | None = None
    sigma: np.ndarray | None = None
    path: str = "clarabel"


def _clarabel_outcome(status: str) -> str:
    """Clarabel's status as a :class:`Candidate` outcome."""
    if status == "Solved":
        return "solved"
    if status == "AlmostSolved":
        return "inaccurate"
    return "infeasible" if "PrimalInfeasible" in status else "stall"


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


class _Program:
    """The LMI program of a :class:`RobustMPC`: its cvxpy variables and parameters, the
    problem, and (for the fast path) the compiled Clarabel data. ``soft`` adds the slack of
    the output bounds and its weight in the objective."""

    def __init__(self, mpc: RobustMPC, soft: bool):
        nx, nu = mpc.nx, mpc.nu
        self.common = mpc.lyapunov == "common"
        self.x = cp.Parameter(nx, name="d")
        self.x.value = np.ones(nx)
        self.uscale = cp.Parameter(nonneg=True, name="uscale")
        self.uscale.value = 1.0
        self.dscale = cp.Parameter(nonneg=True, name="dscale")
        self.dscale.value = 1.0
        self.eps = cp.Parameter(nonneg=True, name="strict")
        self.eps.value = mpc.strict
        self.g = cp.Variable(name="gamma")
        self.X = cp.Variable((nx, nx), name="X")
        self.Y = cp.Variable((nu, nx), name="Y")
        # Zhat of the input LMI: with one input fixed at its bound (module lmi)
        self.Z = SymmetricVariable(nu) if nu > 1 else None
        Zhat = self.Z.expr if self.Z is not None else (1 - self.eps) * np.ones((1, 1))
        self.Msym = ([SymmetricVariable(nx)] if self.common
                     else [SymmetricVariable(nx) for _ in mpc.A])
        if self.common:
            X = self.Msym[0].expr
            M, XX = [X] * len(mpc.A), 2 * X  # X + X^T with X = M symmetric
        else:
            M, X = [m.expr for m in self.Msym], self.X
            XX = X + X.T
        xcol = cp.reshape(self.x, (nx, 1), order="F")
        cons = [self.g >= 0]
        if self.Z is not None:
            cons.append(cp.diag(self.Z.expr) <= 1 - self.eps)
        objective = self.g
        nz = len(mpc.zmax)
        self.Zo = SymmetricVariable(nz) if nz else None
        # a plain variable with its sign as a constraint: cvxpy replaces variables that carry
        # attributes, and the compiled path reads this one by its id
        self.sigma = cp.Variable(nz, name="sigma") if nz and soft else None
        self.zbound = cp.Parameter(nz, nonneg=True, name="zbound") if nz else None
        parameters = [self.x, self.uscale, self.dscale]
        if nz:
            self.zbound.value = np.ones(nz)
            bound = self.zbound + self.sigma if soft else self.zbound
            cons.append(cp.diag(self.Zo.expr) <= bound)
            parameters.append(self.zbound)
            if soft:
                cons.append(self.sigma >= 0)
                objective = self.g + mpc.slack_weight * cp.sum(self.sigma)
        for kind, m in mpc_lmis(cp, xcol, self.g, X, XX, self.Y, M, Zhat, mpc._An,
                                mpc._Bn, mpc._Dn, mpc._Qh, mpc._Rh, mpc.mu_d, self.dscale,
                                self.common, mpc.Cz if nz else None,
                                self.Zo.expr if nz else None, self.uscale):
            if kind in ("cost", "output"):
                m = 0.5 * (m + m.T)
            cons.append(m >> self.eps * np.eye(m.shape[0]))
        self.problem = cp.Problem(cp.Minimize(objective), cons)
        self.strict = mpc.strict
        self.compiled = (CompiledProblem(self.problem, parameters, {self.eps: mpc.strict},
                                         mpc.solver_options) if mpc.fast else None)
        self.ipm = None
        if mpc.solver == "ipm":
            # imported here: numba (and its compilation, cached) only where it is used
            from orftpc_cosim.control.ipm import InteriorPoint

            c = self.compiled
            if c.dims.zero or c.dims.soc or c.dims.exp or c.dims.p3d:
                raise SettingError("solver 'ipm' handles nonnegative and PSD cones only; "
                                   f"this problem has {c.dims}")
            self.ipm = InteriorPoint(c.c, c.dims.nonneg, c.dims.psd,
                                     **{"center": CENTRALITY, **mpc.ipm_options})

    def zhat(self, x: np.ndarray | None = None) -> np.ndarray:
        """``Zhat`` of a solution vector (cvxpy's values when ``x`` is ``None``)."""
        if self.Z is None:
            return np.full((1, 1), 1 - self.eps.value)
        if x is None:
            return self.Z.value_of(self.Z.var.value)
        return self.Z.value_of(self.compiled.value(self.Z.var, x))

    def candidate_fast(self, d: np.ndarray, uscale: float, dscale: float,
                       zbound: np.ndarray) -> Candidate:
        """Solve the compiled data at these parameters: with Clarabel, or with the
        interior-point method warm-started, then cold-started, then Clarabel (the first
        solve that ends solved, or, cold, infeasible)."""
        c = self.compiled
        values = np.r_[d, uscale, dscale, zbound]
        if self.ipm is not None:
            t0, iterations = time.perf_counter(), 0
            A, b = c.dense_data(values)
            for path, warm in (("ipm", True), ("ipm-cold", False)):
                if warm and self.ipm.warm is None:
                    continue
                r = self.ipm.solve(A, b, warm=warm)
                iterations += r.iterations
                if r.status == "solved" or (r.status == "infeasible" and not warm):
                    return self._candidate(r.x, r.status, time.perf_counter() - t0,
                                           iterations, path)
        s = c.solve(values)
        return self._candidate(s.x, _clarabel_outcome(s.status), s.solver_time, s.iterations,
                               "clarabel")

    def _candidate(self, x: np.ndarray, outcome: str, solver_time: float, iterations: int,
                   path: str) -> Candidate:
        c = self.compiled
        Ms = [m.value_of(c.value(m.var, x)) for m in self.Msym]
        X = Ms[0] if self.common else c.value(self.X, x)
        Zo = self.Zo.value_of(c.value(self.Zo.var, x)) if self.Zo is not None else None
        sigma = c.value(self.sigma, x) if self.sigma is not None else None
        return Candidate(outcome, float(c.value(self.g, x)), X, c.value(self.Y, x), Ms,
                         self.zhat(x), solver_time, iterations, Zo, sigma, path)

    def candidate_naive(self, d: np.ndarray, uscale: float, dscale: float,
                        zbound: np.ndarray) -> Candidate:
        """Solve through ``Problem.solve`` at these parameters."""
        self.x.value, self.uscale.value, self.dscale.value = d, uscale, dscale
        if self.zbound is not None:
            self.zbound.value = zbound
        self.eps.value = self.strict
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # the status is the candidate's, counted
                self.problem.solve(solver=cp.CLARABEL)
        except cp.SolverError:
            return Candidate("stall", np.nan, None, None, [], None)
        st = self.problem.status
        if st in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
            return Candidate("infeasible", np.nan, None, None, [], None)
        if self.g.value is None:
            return Candidate("stall", np.nan, None, None, [], None)
        stats = self.problem.solver_stats
        return self.values("solved" if st == cp.OPTIMAL else "inaccurate",
                           stats.solve_time or 0.0, stats.num_iters or 0)

    def values(self, outcome: str, solver_time: float = 0.0,
               iterations: int = 0) -> Candidate:
        """The candidate of the last cvxpy solve."""
        Ms = [m.value_of(m.var.value) for m in self.Msym]
        X = Ms[0] if self.common else self.X.value
        Zo = self.Zo.value_of(self.Zo.var.value) if self.Zo is not None else None
        sigma = np.asarray(self.sigma.value) if self.sigma is not None else None
        return Candidate(outcome, float(self.g.value), X, self.Y.value, Ms, self.zhat(),
                         solver_time, iterations, Zo, sigma)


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
        Re-solve the compiled data directly (default) or call ``Problem.solve`` (Clarabel).
    solver : {"clarabel", "ipm"}
        The online solver of the compiled data: Clarabel, or the warm-started interior-point
        method of :mod:`~orftpc_cosim.control.ipm` (then a cold start, then Clarabel, as
        fallbacks; :attr:`paths` counts which gave each gain), compiled with numba when the
        MPC is built (from numba's on-disk cache after the first time on a machine). Design
        solves (:meth:`design`) use :func:`~orftpc_cosim.sdp.solve_well_posed`. The
        scenarios' default is ``"ipm"`` (:class:`~orftpc_cosim.control.settings.
        ORFTPCSettings`); this class keeps ``"clarabel"``, which ``fast=False`` needs.
    ipm_options : dict, optional
        Keyword arguments of :class:`~orftpc_cosim.control.ipm.InteriorPoint`.
    strict : float
        Every LMI of the scaled problem is posed as ``>= strict I`` and the input and output
        bounds as ``(1 - strict)`` of theirs: a slightly tighter problem whose solution
        passes the (absolute) certificate check at the solvers' tolerances.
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
                 slack_weight: float = 1e3, solver: str = "clarabel",
                 ipm_options: dict | None = None):
        self._arguments = dict(vertices=vertices, Q=Q, R=R, umax=umax, lyapunov=lyapunov,
                               disturbance_weight=disturbance_weight, min_norm=min_norm,
                               fast=fast, strict=strict, solver_options=solver_options,
                               output_constraints=output_constraints, soft=soft,
                               slack_weight=slack_weight, solver=solver,
                               ipm_options=ipm_options)
        if solver not in SOLVERS:
            raise SettingError(f"solver {solver!r} is unknown; expected one of {list(SOLVERS)}")
        if solver == "ipm" and not fast:
            raise SettingError("solver 'ipm' needs fast=True (it solves the compiled data)")
        self.solver, self.ipm_options = solver, dict(ipm_options or {})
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
        #: Samples whose gain came from each solve (``"ipm"`` warm-started, ``"ipm-cold"``,
        #: ``"clarabel"``, the last a fallback of ``solver="ipm"``).
        self.paths = dict.fromkeys(SOLVE_PATHS, 0)
        #: Samples whose ``u`` the final clipping changed.
        self.clipped = 0

    def __getstate__(self) -> dict:
        """Pickled as its arguments and its state between samples (the last certified gain,
        its bound and the counts): the cvxpy problem is rebuilt on loading, the same."""
        return dict(arguments=self._arguments, F=self.F, gamma=self.gamma, counts=self.counts,
                    paths=self.paths, clipped=self.clipped)

    def __setstate__(self, state: dict) -> None:
        self.__init__(**state["arguments"])
        self.F, self.gamma, self.counts = state["F"], state["gamma"], state["counts"]
        self.paths, self.clipped = state["paths"], state["clipped"]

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

    def certificate_margin(self, d, g, X, Y, Ms, Z, uscale: float = 1.0,
                           dscale: float = 1.0, Zo=None, zbound=None) -> float:
        """:func:`~orftpc_cosim.control.lmi.certificate_margin` of a candidate of the scaled
        problem (see :meth:`design`).

        Parameters
        ----------
        d, g, X, Y, Ms, Z
            The candidate (see :func:`~orftpc_cosim.control.lmi.certificate_margin`).
        uscale, dscale : float
            ``s`` of the input LMI and the disturbance scale of the scaled problem.
        Zo, zbound : ndarray, optional
            Output bound matrix and the output bounds (with outputs).
        """
        M = Ms * len(self.A) if self.lyapunov == "common" else Ms
        nz = len(self.zmax)
        return certificate_margin(d, g, X, Y, M, Z, self._An, self._Bn, self._Dn, self._Qh,
                                  self._Rh, self.mu_d or 0.0, 1.0, dscale,
                                  self.lyapunov == "common", self.Cz if nz else None, Zo,
                                  zbound, uscale)

    def design(self, x, inside: Sequence[np.ndarray] | None = None,
               strict: float | None = None) -> LMISolution:
        r"""Solve the LMIs at state ``x``, optionally with the nesting constraints
        ``M_r \preceq inside_r`` (Wan & Kothare 2003), and return the certified solution.
        ``strict`` overrides the constructor's tightening for this solve.

        The LMIs are homogeneous of degree one in ``(gamma, X, Y, M_r, Z)`` except for the
        constant ``1``, the input bound and ``D_r``: with ``s = |x|`` and ``d = x / s``,
        the substitution ``(gamma, X, Y, M_r, Z) = s^2 (...)~`` (and the congruences
        ``diag(1, s)``, ``diag(s, I)``, ``diag(I/s, I, I/s, I, I)``) turns them into the same
        LMIs at the unit state ``d`` with input bound ``Z~_ii <= 1 / s^2`` (written as
        ``Zhat = s^2 Z~``, :mod:`~orftpc_cosim.control.lmi`), ``D_r / s`` and nesting bounds
        ``inside_r / s^2``. That scaled problem is what is solved, so the small states of
        an offline sequence are as well posed as the large ones; ``F = Y~ X~^-1``,
        ``gamma = s^2 gamma~``, ``M_r = s^2 M~_r``.

        Its optimum is flat (the gains of Clarabel's point moved by 1.6e-3 with the CPU):
        the solution is the central-path point of :func:`~orftpc_cosim.sdp.solve_well_posed`
        whose gap is ``DESIGN_DELTA = 1e-5`` of its ``gamma``, unique and interior (a closed-form
        optimum, such as the LQR gain of one vertex, is met to about 1e-5).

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
            When the LMIs have no strictly feasible point, the selection fails, or the
            certificate (or the nesting) fails the eigenvalue check.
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
        ds = 1.0 / sc
        cons = list(prog.problem.constraints)
        bounds = [np.asarray(b, float) / sc**2 for b in inside or []]
        for m, bound in zip(prog.Msym, bounds):
            gap = bound - m.expr
            cons.append(0.5 * (gap + gap.T) >> prog.eps * np.eye(self.nx))
        eps = self.strict if strict is None else strict
        prog.x.value, prog.dscale.value, prog.eps.value = xn / sc, ds, eps
        prog.uscale.value = sc
        zbound = self._zbound_at(sc, eps) if prog.zbound is not None else None
        if zbound is not None:
            prog.zbound.value = zbound
        what = "robust MPC LMI" + (" with the output limits" if zbound is not None else "")
        try:
            # the level's point that rounding cannot move (its optimum is flat): the
            # central-path point of orftpc_cosim.sdp, within delta of the least gamma
            solve_well_posed(prog.problem.objective.args[0], cons, what, delta=DESIGN_DELTA)
        except InfeasibleLMIError as exc:
            raise InfeasibleLMIError(f"{exc}. " + self._hint(sc)) from None
        c = prog.values("solved")
        margin = self.certificate_margin(xn / sc, c.gamma, c.X, c.Y, c.M, c.Z, sc, ds, c.Zo,
                                         self._relaxed(sc, c.sigma))
        for M, bound in zip(c.M, bounds):
            margin = min(margin, float(np.linalg.eigvalsh(bound - M)[0]))
        if margin < 0:
            raise InfeasibleLMIError(f"{what}: certificate margin {margin:.3g} < 0 (an LMI "
                                     "is violated). " + self._hint(sc))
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

    def _relaxed(self, sc: float, sigma: np.ndarray | None) -> np.ndarray | None:
        """The output bounds a candidate is certified against: the limits, untightened, in
        the scaled problem (``1 / s^2``), plus the slack of the soft form."""
        if not len(self.zmax):
            return None
        return self._zbound_at(sc, 0.0) + (np.maximum(sigma, 0.0) if sigma is not None else 0.0)

    def _certified_gain(self, c: Candidate, d: np.ndarray, sc: float) -> np.ndarray | None:
        """``Y X^-1`` of a candidate that passes the certificate check, else ``None``."""
        if c.outcome not in ("solved", "inaccurate") or c.X is None \
                or not np.all(np.isfinite(c.X)):
            return None
        try:
            Fn = np.linalg.solve(c.X.T, c.Y.T).T
        except np.linalg.LinAlgError:
            return None
        margin = self.certificate_margin(d, c.gamma, c.X, c.Y, c.M, c.Z, sc, 1.0 / sc,
                                         c.Zo, self._relaxed(sc, c.sigma))
        return Fn if margin >= 0 else None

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
        ``strict`` means the same for every state. A solve without a certified solution
        (``"infeasible"``, ``"stall"`` or ``"uncertified"``) keeps the last certified gain; every
        sample's status is counted in :attr:`counts`, the solve that gave the gain in
        :attr:`paths`; it never raises. ``u`` is clipped to ``umax``: a new gain's certificate
        implies the bound at its state; a kept gain at a new state is bounded only by the
        clipping (with a disturbance row the ellipsoid is not even invariant), and the
        samples it changes are counted in :attr:`clipped`.

        Parameters
        ----------
        x : array_like
            State.
        """
        t0 = time.perf_counter()
        x = np.asarray(x, float).reshape(self.nx)
        xn, sc = self._scaled(x)
        status, certified, solver_time, iters, slack, path = "skipped", False, 0.0, 0, 0.0, ""
        if sc >= self.min_norm:
            zbound = self._zbound_at(sc, self.strict)
            args = (xn / sc, sc, 1.0 / sc, zbound)
            for prog in (self._hard, self._soft):  # the soft bounds only where hard ones fail
                if prog is None:
                    break
                c = prog.candidate_fast(*args) if self.fast else prog.candidate_naive(*args)
                solver_time, iters = solver_time + c.solver_time, iters + c.iterations
                Fn = self._certified_gain(c, xn / sc, sc)
                if Fn is not None:
                    certified, path = True, c.path
                    self.F = np.diag(self.umax) @ Fn
                    self.gamma = c.gamma * sc**2
                    status = "optimal" if c.outcome == "solved" else "inaccurate"
                    slack = self._slack(c, sc)
                    break
                status = c.outcome if c.outcome in ("infeasible", "stall") else "uncertified"
        self.counts[status] += 1
        if path:
            self.paths[path] += 1
        raw = self.F @ x
        u = np.clip(raw, -self.umax, self.umax)
        clipped = bool(np.any(u != raw))
        self.clipped += clipped
        return MPCSolution(u=u, F=self.F.copy(), gamma=self.gamma, status=status,
                           solve_time=time.perf_counter() - t0, solver_time=solver_time,
                           iterations=iters, certified=certified, slack=slack, path=path,
                           clipped=clipped)
