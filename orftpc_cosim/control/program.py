r"""The robust MPC's LMI program in cvxpy (method.md 5.2), built once per MPC: design time.

The program of an :class:`~orftpc_cosim.control.problem.MPCProblem`: minimize ``gamma`` (plus
``slack_weight sum sigma`` in the soft form) over ``X``, ``Y``, ``M_r``, ``Zhat``, ``Z_o``
subject to the LMIs of :func:`~orftpc_cosim.control.lmi.mpc_lmis`, each ``>= strict I``,
``diag(Zhat) <= 1 - strict`` and ``diag(Z_o) <= zbound (+ sigma)``. The unit state ``d``, the
input LMI's ``s``, the disturbance scale and the output bounds are ``cp.Parameter`` s, so
that the program compiles once (:class:`~orftpc_cosim.compiled.CompiledProblem`) and
the online solvers (:class:`~orftpc_cosim.compiled.ClarabelSolver`,
:class:`~orftpc_cosim.control.ipm.InteriorPointSolver`) re-solve its data without cvxpy: the
:class:`~orftpc_cosim.control.lmi.Layout` it builds says where each matrix lies.
"""

from __future__ import annotations

import warnings

import cvxpy as cp
import numpy as np

from orftpc_cosim.compiled import ClarabelSolver, CompiledProblem
from orftpc_cosim.control.lmi import (
    Entry,
    Layout,
    LMIVariables,
    certificate_margin,
    certified_bounds,
    mpc_lmis,
    output_bounds,
    output_slack,
)
from orftpc_cosim.control.problem import MPCProblem
from orftpc_cosim.control.solution import Candidate, LMISolution
from orftpc_cosim.errors import InfeasibleLMIError
from orftpc_cosim.sdp import SymmetricVariable

#: Relative suboptimality of a design solve's selected point (:meth:`LMIProgram.design`).
DESIGN_DELTA = 1e-5


class LMIProgram:
    """The program of the module docstring for one problem.

    Parameters
    ----------
    p : MPCProblem
        The problem.
    soft : bool
        The soft form (the output bounds relaxed by ``sigma >= 0``).
    fast : bool
        Compile the data for the online solvers (else only ``Problem.solve``).
    solver : {"clarabel", "ipm"}
        The online solvers to build: Clarabel, and with ``"ipm"`` the interior-point method.
    solver_options, ipm_options : dict, optional
        Clarabel's settings; :class:`~orftpc_cosim.control.ipm.InteriorPoint`'s arguments.
    """

    def __init__(self, p: MPCProblem, soft: bool, fast: bool = True, solver: str = "clarabel",
                 solver_options: dict | None = None, ipm_options: dict | None = None):
        nx, nu, nz = p.nx, p.nu, p.nz
        self.p, self.common = p, p.common
        self.x = cp.Parameter(nx, name="d")
        self.x.value = np.ones(nx)
        self.uscale = cp.Parameter(nonneg=True, name="uscale")
        self.uscale.value = 1.0
        self.dscale = cp.Parameter(nonneg=True, name="dscale")
        self.dscale.value = 1.0
        self.eps = cp.Parameter(nonneg=True, name="strict")
        self.eps.value = p.strict
        self.g = cp.Variable(name="gamma")
        self.X = cp.Variable((nx, nx), name="X")
        self.Y = cp.Variable((nu, nx), name="Y")
        # Zhat of the input LMI: with one input fixed at its bound (module lmi)
        self.Z = SymmetricVariable(nu) if nu > 1 else None
        Zhat = self.Z.expr if self.Z is not None else (1 - self.eps) * np.ones((1, 1))
        self.Msym = [SymmetricVariable(nx) for _ in (p.A[:1] if self.common else p.A)]
        if self.common:
            X = self.Msym[0].expr
            M, XX = [X] * len(p.A), 2 * X  # X + X^T with X = M symmetric
        else:
            M, X = [m.expr for m in self.Msym], self.X
            XX = X + X.T
        cons = [self.g >= 0]
        if self.Z is not None:
            cons.append(cp.diag(self.Z.expr) <= 1 - self.eps)
        objective = self.g
        self.Zo = SymmetricVariable(nz) if nz else None
        # a plain variable with its sign as a constraint: cvxpy replaces variables that carry
        # attributes, and the layout reads this one by its id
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
                objective = self.g + p.slack_weight * cp.sum(self.sigma)
        v = LMIVariables(self.g, X, XX, self.Y, M, Zhat, self.Zo.expr if nz else None)
        for kind, m in mpc_lmis(cp, p, v, cp.reshape(self.x, (nx, 1), order="F"),
                                uscale=self.uscale, dscale=self.dscale):
            if kind in ("cost", "output"):
                m = 0.5 * (m + m.T)
            cons.append(m >> self.eps * np.eye(m.shape[0]))
        self.problem = cp.Problem(cp.Minimize(objective), cons)
        #: The online solvers by name (:data:`~orftpc_cosim.control.online.CHAINS`).
        self.solvers: dict = {}
        #: The compiled data they solve (``None`` unless ``fast``).
        self.compiled = None
        if fast:
            self.compiled = CompiledProblem(self.problem, parameters, {self.eps: p.strict},
                                            solver_options)
            layout = self._layout(self.compiled)
            self.solvers["clarabel"] = ClarabelSolver(self.compiled, layout)
            if solver == "ipm":  # numba (and its compilation, cached) only where it is used
                from orftpc_cosim.control.ipm import InteriorPointSolver

                self.solvers["ipm"] = InteriorPointSolver(self.compiled, layout, ipm_options)

    def _layout(self, compiled: CompiledProblem) -> Layout:
        """Where the compiled data puts each decision matrix."""
        col = compiled.columns

        def entry(var: cp.Variable) -> Entry:
            return Entry(col[var.id], var.shape)

        def sym(s: SymmetricVariable) -> Entry:
            return Entry(col[s.var.id], (s.n, s.n), s.T)

        return Layout(gamma=entry(self.g), X=None if self.common else entry(self.X),
                      Y=entry(self.Y), M=tuple(sym(m) for m in self.Msym),
                      Z=sym(self.Z) if self.Z is not None else None,
                      Zfixed=1 - self.p.strict,
                      Zo=sym(self.Zo) if self.Zo is not None else None,
                      sigma=entry(self.sigma) if self.sigma is not None else None)

    def set_values(self, d: np.ndarray, s: float, eps: float,
                   zbound: np.ndarray | None) -> None:
        """Set the parameters for a ``Problem.solve``: unit state ``d``, norm ``s`` (the input
        LMI's ``s``, the disturbance scale ``1 / s``), the tightening and the output bounds.

        Parameters
        ----------
        d : ndarray
            Unit state.
        s : float
            The state's norm.
        eps : float
            Tightening.
        zbound : ndarray or None
            The output bounds (with outputs).
        """
        self.x.value, self.uscale.value, self.dscale.value = d, s, 1.0 / s
        self.eps.value = eps
        if self.zbound is not None:
            self.zbound.value = zbound

    def design(self, xn: np.ndarray, sc: float, inside, eps: float) -> LMISolution:
        r"""The certified solution of this program at state ``xn`` (norm ``sc``), scaled to the
        unit state (:meth:`~orftpc_cosim.control.online.RobustMPC.design`), with the nesting
        bounds ``M_r \preceq inside_r`` and the tightening ``eps``: the central-path point of
        :func:`~orftpc_cosim.sdp.solve_well_posed` within ``DESIGN_DELTA`` of the least
        ``gamma`` (the optimum is flat), checked by
        :func:`~orftpc_cosim.control.lmi.certificate_margin` and by the nesting's eigenvalues.

        Parameters
        ----------
        xn : ndarray
            The state.
        sc : float
            Its norm.
        inside : sequence of ndarray or None
            Nesting bounds.
        eps : float
            Tightening.

        Raises
        ------
        InfeasibleLMIError
            When the LMIs have no strictly feasible point, the selection fails, or the
            certificate (or the nesting) fails the eigenvalue check.
        """
        from orftpc_cosim.sdp import solve_well_posed

        p, cons = self.p, list(self.problem.constraints)
        bounds = [np.asarray(b, float) / sc**2 for b in inside or []]
        for m, bound in zip(self.Msym, bounds):
            gap = bound - m.expr
            cons.append(0.5 * (gap + gap.T) >> self.eps * np.eye(p.nx))
        limits = output_bounds(p, sc, eps) if self.zbound is not None else None
        self.set_values(xn / sc, sc, eps, limits)
        what = "robust MPC LMI" + (" with the output limits" if limits is not None else "")
        hint = (f"Likely cause: the state (norm {sc:.3g}) is outside the region where "
                "|u| <= umax can be certified, or it lies outside the previous ellipsoid; "
                "start from a smaller state.")
        try:
            solve_well_posed(self.problem.objective.args[0], cons, what, delta=DESIGN_DELTA)
        except InfeasibleLMIError as exc:
            raise InfeasibleLMIError(f"{exc}. {hint}") from None
        c = self.values("solved")
        margin = certificate_margin(p, c, xn / sc, sc, certified_bounds(p, sc, c.sigma))
        for M, bound in zip(c.M, bounds):
            margin = min(margin, float(np.linalg.eigvalsh(bound - M)[0]))
        if margin < 0:
            raise InfeasibleLMIError(f"{what}: certificate margin {margin:.3g} < 0 (an LMI "
                                     f"is violated). {hint}")
        return LMISolution(gamma=c.gamma * sc**2, F=np.linalg.solve(c.X.T, c.Y.T).T,
                           M=[sc**2 * M for M in c.M], margin=margin,
                           slack=output_slack(p, c, sc))

    def solve_naive(self, d: np.ndarray, s: float, zbound: np.ndarray | None) -> Candidate:
        """Solve through ``Problem.solve`` (Clarabel) at these parameters, the constructor's
        tightening; the candidate of its outcome.

        Parameters
        ----------
        d : ndarray
            Unit state.
        s : float
            The state's norm.
        zbound : ndarray or None
            The output bounds (with outputs).
        """
        self.set_values(d, s, self.p.strict, zbound)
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
        """The candidate of the last cvxpy solve.

        Parameters
        ----------
        outcome : str
            Its outcome.
        solver_time : float
            The solver's time [s].
        iterations : int
            Its iterations.
        """
        Ms = [m.value for m in self.Msym]
        X = Ms[0] if self.common else self.X.value
        Z = self.Z.value if self.Z is not None else np.full((1, 1), 1 - self.eps.value)
        Zo = self.Zo.value if self.Zo is not None else None
        sigma = np.asarray(self.sigma.value) if self.sigma is not None else None
        return Candidate(outcome, float(self.g.value), X, self.Y.value, Ms, Z,
                         solver_time, iterations, Zo, sigma)
