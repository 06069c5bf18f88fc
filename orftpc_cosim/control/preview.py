r"""Robust MPC with road preview (method.md 5.5): the previewed road over a horizon of ``N``
samples as a known disturbance in the prediction, and the robust MPC's LMIs as the terminal
ingredients beyond it.

At sample ``k``, with the estimate ``x_0`` (normalized), the road velocities
``w_0 .. w_{N-1}`` to be held over the coming ``N`` samples and the scheduling weights
``rho_i`` along the prediction, solve

.. math::

    \min_{u, \sigma, \sigma_T} \sum_{i=0}^{N-1} \left( |Q^{1/2} x_i|^2 + |R^{1/2} u_i|^2
        + |C_{p,\rho_i} x_i + D_{p,\rho_i} u_i|^2 \right)
        + \gamma_T\, x_N^T M_T^{-1} x_N + \mu (\sigma + \sigma_T)

.. math::

    x_{i+1} = \sum_r \rho_{i,r} (A_r x_i + B_r u_i + D_r w_i), \quad |u_i| \le 1, \quad
    |c_{z,j} x_{i+1}| \le 1 + \sigma, \quad x_N^T M_T^{-1} x_N \le 1 + \sigma_T,
    \quad \sigma, \sigma_T \ge 0

and apply ``u_0`` (receding horizon). ``(gamma_T, M_T, F_T)`` is the robust MPC's solution
with a common Lyapunov matrix (method.md 5.2, Kothare et al. 1996) at the design state
``x_T``: on the ellipsoid ``x^T M_T^{-1} x <= 1`` the feedback ``F_T`` keeps ``|u| <= 1`` for
every vertex sequence and bounds the cost to go on a flat road by ``gamma_T x^T M_T^{-1} x``, so
the terminal term is a certified bound of the tail the preview no longer sees (the road beyond
the horizon is predicted flat). The stroke is constrained over the horizon (``c_z`` each
output row divided by its limit). The slacks' exact penalty ``mu`` (``slack_weight``) makes
them zero wherever the limits can be kept, and the least relaxation where they cannot, as
long as one more unit of relaxation lowers the rest of the cost by less than ``mu`` (tested
against a linear program). ``rho_0`` is the estimate's scheduling and
``rho_i`` that of the previous sample's plan shifted by one (the quasi-LPV prediction of the
cubic spring).

The program is a second-order cone program with a quadratic objective, built once with
``x_0``, ``rho`` and the road terms ``sum_r rho_{i,r} D_r w_i`` as parameters and compiled for
Clarabel (:class:`~orftpc_cosim.compiled.CompiledProblem`: a sample needs numpy, scipy and
Clarabel, not cvxpy). Its objective is strictly
convex in ``u`` (``R > 0``, every other term convex in ``u``), so the input sequence it applies is
unique: rounding moves it by the solver's tolerance, not along a flat optimum.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

import numpy as np

from orftpc_cosim.compiled import clarabel_outcome
from orftpc_cosim.control.lmi import Entry
from orftpc_cosim.control.problem import MPCProblem
from orftpc_cosim.control.solution import LMISolution, MPCSolution
from orftpc_cosim.errors import DimensionError, SettingError

#: Below this (relative to the bound) a slack or an input beyond its bound is the solver's
#: tolerance (Clarabel's is 1e-8), not a relaxation: the counts in the metrics do not move
#: with rounding.
TOLERANCE = 1e-6
#: Clarabel's outcome -> the sample's status (anything else: ``"stall"``).
STATUSES = {"solved": "optimal", "inaccurate": "inaccurate"}


class PreviewMPC:
    r"""Robust MPC with a road preview of ``horizon`` samples (module docstring).

    Parameters
    ----------
    problem : MPCProblem
        The robust MPC's data (:func:`~orftpc_cosim.control.problem.mpc_problem`): vertices
        ``A_r``, ``B_r`` (input normalized, ``|u| <= 1``), ``Q^{1/2}``, ``R^{1/2}``, the
        performance output and the constrained outputs with their limits.
    D : sequence of ndarray
        ``D_r`` (nx, nw) per vertex: how the road enters.
    terminal : LMISolution
        The robust MPC's certified solution with a common Lyapunov matrix
        (``gamma_T``, ``F_T``, ``M_T``).
    weights : callable
        ``weights(x) -> rho`` of a normalized state.
    horizon : int
        ``N``, the samples of road preview, >= 1.
    """

    def __init__(self, problem: MPCProblem, D: Sequence, terminal: LMISolution,
                 weights: Callable[[np.ndarray], np.ndarray], horizon: int):
        if not (isinstance(horizon, int) and horizon >= 1):
            raise SettingError(f"preview horizon {horizon!r} must be an integer >= 1")
        if len(terminal.M) != 1:
            raise SettingError("the preview MPC's terminal solution needs a common Lyapunov "
                               f"matrix; got {len(terminal.M)} matrices M_r")
        self.p, self.horizon, self.weights = problem, horizon, weights
        self.D = [np.asarray(d, float).reshape(problem.nx, -1) for d in D]
        if len(self.D) != len(problem.A):
            raise DimensionError(f"preview MPC has {len(self.D)} D matrices for "
                                 f"{len(problem.A)} vertices; expected one per vertex")
        self.terminal = terminal
        # x^T M_T^-1 x = |L^T x|^2
        self._L = np.linalg.cholesky(np.linalg.inv(0.5 * (terminal.M[0] + terminal.M[0].T)))
        self.nx, self.nu, self.nw = problem.nx, problem.nu, self.D[0].shape[1]
        self.F = np.asarray(terminal.F, float).copy()
        self.gamma = float("nan")
        self._plan: np.ndarray | None = None  # the last sample's predicted states x_1..x_N
        self._compile()

    def _compile(self) -> None:
        """Build the cvxpy program of the module docstring with ``x_0``, ``rho`` and the road
        terms as parameters, and compile it for Clarabel
        (:class:`~orftpc_cosim.compiled.CompiledProblem`): a sample is then one product and
        one Clarabel solve, without cvxpy. The performance output is a variable ``z_i`` equal
        to its scheduled row, so that no parameter enters the quadratic objective."""
        import cvxpy as cp

        from orftpc_cosim.compiled import CompiledProblem

        p, N, nx, nr = self.p, self.horizon, self.nx, len(self.p.A)
        x0 = cp.Parameter(nx, name="x0")
        rho = cp.Parameter((N, nr), name="rho")
        d = cp.Parameter((N, nx), name="road")
        u = cp.Variable((N, self.nu), name="u")
        x = cp.Variable((N + 1, nx), name="x")
        sigma = cp.Variable(2, name="sigma")  # no attribute: cvxpy would substitute it
        cons = [x[0] == x0, cp.abs(u) <= 1.0, sigma >= 0]
        cost = cp.sum_squares(x[:N] @ p.Qh.T) + cp.sum_squares(u @ p.Rh.T)
        if p.Cp:
            z = cp.Variable((N, p.Cp[0].shape[0]), name="z_p")
            cost += cp.sum_squares(z)
        for i in range(N):
            if p.Cp:
                cons.append(z[i] == sum(rho[i, r] * (p.Cp[r] @ x[i] + p.Dp[r] @ u[i])
                                        for r in range(nr)))
            cons.append(x[i + 1] == sum(rho[i, r] * (p.A[r] @ x[i] + p.B[r] @ u[i])
                                        for r in range(nr)) + d[i])
            if p.nz:
                cons.append(cp.abs(p.Cz @ x[i + 1]) <= 1.0 + sigma[0])
        tail = cp.sum_squares(self._L.T @ x[N])
        cons.append(tail <= 1.0 + sigma[1])
        problem = cp.Problem(cp.Minimize(cost + self.terminal.gamma * tail
                                         + p.slack_weight * cp.sum(sigma)), cons)
        self._compiled = CompiledProblem(problem, [x0, rho, d])
        at = self._compiled.columns
        self._u, self._x, self._sigma = (Entry(at[v.id], v.shape) for v in (u, x, sigma))

    def schedule(self, x: np.ndarray) -> np.ndarray:
        """``rho_i`` along the prediction (module docstring): ``rho_0`` the estimate's, ``rho_i``
        that of the previous sample's predicted ``x_{i+1}``, the prediction of this sample's
        ``x_i`` (all the estimate's at the first sample).

        Parameters
        ----------
        x : ndarray, shape (nx,)
            The estimate (normalized).
        """
        rest = [x] * (self.horizon - 1) if self._plan is None else list(self._plan[1:])
        return np.array([self.weights(s) for s in [x] + rest])

    def solve(self, x, road) -> MPCSolution:
        """``u_0`` of the program at the estimate ``x`` and the previewed road.

        The solution's ``gamma`` is the program's optimal value (the plan's cost with its
        certified tail), ``F`` the terminal gain, ``certified`` whether Clarabel reported the
        optimum (the terminal ingredients were certified at design), ``slack`` the stroke's
        relaxation over the horizon [output units]. Where the solver returns no solution
        (``"stall"``) the terminal feedback ``F_T x``, clipped to the bound, is applied.

        Parameters
        ----------
        x : array_like, shape (nx,)
            The state estimate (normalized).
        road : array_like, shape (horizon, nw) or (horizon,)
            The road inputs ``w_0 .. w_{N-1}`` (normalized).
        """
        start = time.perf_counter()
        x = np.asarray(x, float).reshape(self.nx)
        road = np.asarray(road, float).reshape(self.horizon, self.nw)
        R = self.schedule(x)
        d = np.array([sum(r * (D @ w) for r, D in zip(Ri, self.D)) for Ri, w in zip(R, road)])
        # the parameters in the order compiled, each flattened row by row
        sol = self._compiled.solve(np.concatenate([x, R.ravel(), d.ravel()]))
        status = STATUSES.get(clarabel_outcome(sol.status), "stall")
        if status == "stall":
            u0, self._plan, slack = self.F @ x, None, 0.0
        else:
            u0 = self._u.read(sol.x)[0]
            self._plan = self._x.read(sol.x)[1:].copy()
            self.gamma = self._compiled.objective(sol.x)
            relaxed = float(self._sigma.read(sol.x)[0]) if self.p.nz else 0.0
            slack = relaxed * float(np.max(self.p.zmax)) if relaxed > TOLERANCE else 0.0
        clipped = bool(np.any(np.abs(u0) > 1.0 + TOLERANCE))
        return MPCSolution(u=np.clip(u0, -1.0, 1.0), F=self.F.copy(), gamma=self.gamma,
                           status=status, solve_time=time.perf_counter() - start,
                           solver_time=sol.solver_time, iterations=sol.iterations,
                           certified=status == "optimal", slack=slack,
                           path="clarabel" if status != "stall" else "", clipped=clipped)


def terminal_solution(vertices: Sequence, Q, R, umax, x, performance=None) -> LMISolution:
    """The terminal ingredients of :class:`PreviewMPC`: the robust MPC's certified solution
    with a common Lyapunov matrix at the design state ``x`` (method.md 5.2), with the input
    bound and no output constraint (the horizon keeps those).

    Parameters
    ----------
    vertices, Q, R, umax, performance
        As :class:`~orftpc_cosim.control.online.RobustMPC`.
    x : array_like, shape (nx,)
        The design state (normalized): the terminal ellipsoid contains it.

    Raises
    ------
    InfeasibleLMIError
        When the LMIs have no certified solution at ``x``.
    """
    from orftpc_cosim.control.online import RobustMPC

    return RobustMPC(vertices, Q, R, umax, lyapunov="common",
                     performance=performance).design(x)
