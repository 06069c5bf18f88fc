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
to ``>= strict I``. The pieces, each in its module: the problem's data
(:mod:`~orftpc_cosim.control.problem`), the LMIs and the certificate
(:mod:`~orftpc_cosim.control.lmi`), the cvxpy program built once with the state as a
parameter (:mod:`~orftpc_cosim.control.program`), and the online solvers of its compiled
data (:class:`~orftpc_cosim.control.ipm.InteriorPointSolver`,
:class:`~orftpc_cosim.compiled.ClarabelSolver`; ``fast=False`` calls ``Problem.solve``
instead, for comparison). One sample, here: scale, walk the fallback chain (data,
:data:`CHAINS`), certify, update the gain. Offline and hybrid modes (method.md 5.3, 5.4):
:mod:`~orftpc_cosim.control.offline`, :mod:`~orftpc_cosim.control.hybrid`. The caller
normalizes the state (the controller hands this class the normalized model).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from orftpc_cosim.control.lmi import (
    certificate_margin,
    certified_bounds,
    compile_certificate,
    output_bounds,
    output_slack,
)
from orftpc_cosim.control.problem import mpc_problem
from orftpc_cosim.control.solution import (
    SOLVE_PATHS,
    SOLVERS,
    STATUS_CODES,
    Candidate,
    LMISolution,
    MPCSolution,
)
from orftpc_cosim.errors import InfeasibleLMIError, SettingError

if TYPE_CHECKING:
    from orftpc_cosim.control.program import LMIProgram

#: The solves each solver setting tries, in order, as ``(path, solver, warm)``: the first
#: whose candidate is final (solved; or infeasible from a cold start; or the last) gives the
#: sample's candidate, named by its path.
CHAINS = {"clarabel": (("clarabel", "clarabel", False),),
          "ipm": (("ipm", "ipm", True), ("ipm-cold", "ipm", False),
                  ("clarabel", "clarabel", False))}
#: The paths of :data:`CHAINS` (:data:`~orftpc_cosim.control.solution.SOLVE_PATHS` but one).
ONLINE_PATHS = tuple(p for p in SOLVE_PATHS
                     if any(p == q for chain in CHAINS.values() for q, _, _ in chain))


def solve_chain(solvers: dict, chain: tuple, values: np.ndarray) -> Candidate:
    """Walk ``chain`` (an entry of :data:`CHAINS`): the first final candidate, with the time
    and the iterations of every solve tried. A warm start is skipped where there is no
    point to start from.

    Parameters
    ----------
    solvers : dict
        Solver name -> solver (``solve(values, warm) -> Candidate``).
    chain : tuple of (path, solver, warm)
        The solves to try.
    values : ndarray
        The program's parameter values, concatenated.
    """
    spent, iterations = 0.0, 0
    for k, (path, name, warm) in enumerate(chain):
        solver = solvers[name]
        if warm and not solver.can_warm:
            continue
        c = solver.solve(values, warm=warm)
        spent, iterations = spent + c.solver_time, iterations + c.iterations
        if c.outcome == "solved" or (c.outcome == "infeasible" and not warm) \
                or k == len(chain) - 1:
            c.solver_time, c.iterations, c.path = spent, iterations, path
            return c
    raise AssertionError("a chain ends with a solve that is always final")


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
        Soft output bounds (default), one solve per sample: the bounds relaxed to
        ``(Z_o)_jj <= z_max,j^2 + sigma_j``, ``sigma >= 0``, with the exact penalty
        ``slack_weight * sum(sigma)`` in the objective (method.md 7.4). Where the hard
        problem is feasible and ``slack_weight`` exceeds the multiplier of its output
        bounds, its solution is the hard optimum (``sigma = 0``); elsewhere it is the
        relaxation where one more unit of slack would lower ``gamma`` by less than
        ``slack_weight`` (recorded as :attr:`MPCSolution.slack`). The least relaxation
        itself is no solution: ``gamma`` grows without bound towards it. ``False``: the hard
        problem, whose failure keeps the last gain.
    slack_weight : float
        The slack's penalty ``rho`` (outputs normalized by their limits): 1e6 is above the
        multiplier of every hard-feasible sample measured (tests/unit/test_output_constraints).
    performance : sequence of (C_p, D_p), optional
        A performance output ``z_p = C_p x + D_p u`` per vertex (or one for all), whose
        ``|z_p|^2`` the stage cost adds (:mod:`~orftpc_cosim.control.lmi`).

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
                 slack_weight: float = 1e6, solver: str = "clarabel",
                 ipm_options: dict | None = None, performance: Sequence | None = None):
        self._arguments = dict(vertices=vertices, Q=Q, R=R, umax=umax, lyapunov=lyapunov,
                               disturbance_weight=disturbance_weight, min_norm=min_norm,
                               fast=fast, strict=strict, solver_options=solver_options,
                               output_constraints=output_constraints, soft=soft,
                               slack_weight=slack_weight, solver=solver,
                               ipm_options=ipm_options, performance=performance)
        if solver not in SOLVERS:
            raise SettingError(f"solver {solver!r} is unknown; expected one of {list(SOLVERS)}")
        if solver == "ipm" and not fast:
            raise SettingError("solver 'ipm' needs fast=True (it solves the compiled data)")
        #: The problem's data (:class:`~orftpc_cosim.control.problem.MPCProblem`).
        self.p = p = mpc_problem(vertices, Q, R, umax, lyapunov, disturbance_weight,
                                 output_constraints, soft, slack_weight, strict, performance)
        self.nx, self.nu, self.umax, self.lyapunov = p.nx, p.nu, p.umax, lyapunov
        self.min_norm, self.fast, self.strict, self.solver = min_norm, fast, strict, solver
        self.chain = CHAINS[solver]
        compile_certificate()  # the certificate's compiled code, before the first sample
        self._program: LMIProgram | None = None
        #: The online solvers of the program, by name; empty without ``fast``.
        self.solvers = self.program.solvers
        self.F = np.zeros((p.nu, p.nx))
        self.gamma = float("nan")
        self.counts = dict.fromkeys(STATUS_CODES, 0)
        #: Samples whose gain came from each solve (``"ipm"`` warm-started, ``"ipm-cold"``,
        #: ``"clarabel"``, the last a fallback of ``solver="ipm"``).
        self.paths = dict.fromkeys(ONLINE_PATHS, 0)
        #: Samples whose ``u`` the final clipping changed.
        self.clipped = 0
        #: The certified candidate of the last new gain (the scaled problem's) and its
        #: state's norm: what the hybrid MPC's library keeps (``None`` before one).
        self.candidate: tuple[Candidate, float] | None = None

    @property
    def program(self) -> LMIProgram:
        """The program in cvxpy (:class:`~orftpc_cosim.control.program.LMIProgram`; the soft
        form with soft outputs, else the hard one): built with the MPC, and after loading
        only when :meth:`design` or ``fast=False`` needs it."""
        if self._program is None:
            from orftpc_cosim.control.program import LMIProgram  # design time: cvxpy

            a, p = self._arguments, self.p
            self._program = LMIProgram(p, soft=bool(p.nz and a["soft"]), fast=self.fast,
                                       solver=self.solver, ipm_options=a["ipm_options"],
                                       solver_options=a["solver_options"])
        return self._program

    def __getstate__(self) -> dict:
        """Pickled as its arguments, its online solvers (their compiled data, numpy only) and
        its state between samples (the last certified gain, its bound, the counts, the
        warm start): it loads and solves without cvxpy."""
        return {k: v for k, v in self.__dict__.items() if k != "_program"}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state, _program=None)
        compile_certificate()

    @property
    def normalized_vertices(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """The vertices ``(A, B diag(umax))`` the LMIs are posed with."""
        return list(zip(self.p.A, self.p.B))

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
        whose gap is ``DESIGN_DELTA = 1e-5`` of its ``gamma``
        (:mod:`~orftpc_cosim.control.program`), unique and interior (a closed-form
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
        xn = np.asarray(x, float).reshape(self.nx)
        sc = float(np.linalg.norm(xn))
        if sc == 0:
            raise InfeasibleLMIError("robust MPC LMI: the state is zero, where the problem is "
                                     "degenerate (method.md 5.2)")
        return self.program.design(xn, sc, inside, self.strict if strict is None else strict)

    def parameters(self, x: np.ndarray) -> np.ndarray:
        """The program's parameter values at state ``x`` (:meth:`design`): ``x / |x|``,
        ``|x|``, ``1 / |x|``, the output bounds.

        Parameters
        ----------
        x : ndarray
            State, ``|x| > 0``.
        """
        sc = float(np.linalg.norm(x))
        return np.r_[x / sc, sc, 1.0 / sc, output_bounds(self.p, sc, self.strict)]

    def output_multipliers(self, x: np.ndarray) -> np.ndarray | None:
        r"""The multipliers of the hard output bounds ``diag(Z_o) <= zbound`` at state ``x``
        (method.md 7.4: one soft solve is the hard optimum where ``slack_weight`` exceeds
        them): the duals of their rows at the interior-point method's central point, solved
        cold, so a function of ``x`` alone (where a bound binds, its multiplier to the
        solver's gap; where it does not, ``mu / slack``, near zero); ``None`` where the hard
        problem has no solution. The MPC's warm start is left as it was.

        Parameters
        ----------
        x : ndarray
            State (normalized), ``|x| > 0``.

        Raises
        ------
        SettingError
            For an MPC without hard output bounds or without the compiled ``solver="ipm"``.
        """
        a = self._arguments
        if not self.p.nz or a["soft"] or not self.fast or self.solver != "ipm":
            raise SettingError("output multipliers need hard output bounds and the compiled "
                               f"ipm; got outputs {self.p.nz}, soft = {a['soft']!r}, fast = "
                               f"{self.fast!r}, solver = {self.solver!r}")
        ipm = self.solvers["ipm"]
        warm = ipm.ipm.warm
        r = ipm.ipm.solve(*ipm.data(self.parameters(np.asarray(x, float))), warm=False)
        ipm.ipm.warm = warm
        if r.status != "solved":
            return None
        # the orthant's rows: gamma >= 0, the input bounds (nu > 1), the output bounds
        first = 1 + (self.p.nu if self.p.nu > 1 else 0)
        return r.z[first:first + self.p.nz].copy()

    def certified_gain(self, c: Candidate, d: np.ndarray, sc: float) -> np.ndarray | None:
        """``Y X^-1`` of a candidate where it passes the certificate check, else ``None``.

        Parameters
        ----------
        c, d, sc
            The candidate, the unit state and the norm of the state it was solved at.
        """
        if c.outcome not in ("solved", "inaccurate") or c.X is None \
                or not np.all(np.isfinite(c.X)):
            return None
        try:
            Fn = np.linalg.solve(c.X.T, c.Y.T).T
        except np.linalg.LinAlgError:
            return None
        margin = certificate_margin(self.p, c, d, sc, certified_bounds(self.p, sc, c.sigma))
        return Fn if margin >= 0 else None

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
        x = xn = np.asarray(x, float).reshape(self.nx)
        sc = float(np.linalg.norm(xn))
        status, certified, solver_time, iters, excess, path = "skipped", False, 0.0, 0, 0.0, ""
        if sc >= self.min_norm:
            values = self.parameters(xn)
            c = solve_chain(self.solvers, self.chain, values) if self.fast else \
                self.program.solve_naive(xn / sc, sc, values[self.nx + 2:])
            solver_time, iters = c.solver_time, c.iterations
            Fn = self.certified_gain(c, xn / sc, sc)
            if Fn is not None:
                certified, path = True, c.path
                self.F = np.diag(self.umax) @ Fn
                self.gamma = c.gamma * sc**2
                status = "optimal" if c.outcome == "solved" else "inaccurate"
                excess = output_slack(self.p, c, sc)
                self.candidate = (c, sc)
            else:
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
                           iterations=iters, certified=certified, slack=excess, path=path,
                           clipped=clipped)
