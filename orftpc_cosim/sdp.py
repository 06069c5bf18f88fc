r"""Well-posed LMI designs: one point of the near-optimal set that rounding cannot move (the
dynamic-fault observer gains of :mod:`~orftpc_cosim.estimation.design` are designed this
way).

An LMI design ``min f(v) s.t. F_k(v) >= 0`` (``f`` affine, ``F_k`` affine and symmetric, of
sizes ``n_k``) often has a flat optimum: ``f*`` is unique but the minimizers form a face,
and a solver returns a point of it that depends on its arithmetic (on another CPU another
point: the observer's gains moved by 15% per entry). :func:`solve_well_posed` returns
instead the point of the central path whose gap bound is ``delta`` of its objective:

.. math::

    v_\tau = \arg\min_v \; \frac{f(v)}{\tau} - \sum_k \log\det F_k(v), \qquad
    \nu \tau = \delta\, f(v_\tau), \quad \nu = \sum_k n_k .

The barrier is strictly convex on the row space of the map ``v -> (F_k(v))_k``; directions
in its null space change no LMI (the descriptor observer has one: a skew part of ``G`` on
the fault coordinates, which still changes ``L = G^-1 H``) and are fixed at zero, so
``v_tau`` is unique; it is an analytic function of the data, so
rounding or a perturbation of the data moves it by about as much as it moves the data (no
amplification by a flat face); and it is interior: every LMI holds with a margin. On the
central path ``f(v_tau) - f* <= nu tau``, so ``f(v_tau) <= f* / (1 - delta)``.

``tau`` is the fixed point of ``tau -> delta f(v_tau) / nu``. On the central path
``0 <= df/dtau <= nu``, so the map is a contraction with factor ``delta``: near it each
barrier solve gains a factor ``delta``, and the fixed point is a property of the problem
alone.

How it is computed: Clarabel finds a strictly feasible point (the largest ``t <= 1`` with
``F_k(v) >= t I``, the objective bounded by twice the value of Clarabel's last iterate of
``min f``, whatever its status; none: the LMIs are infeasible, the error says so), then the barrier
method runs in the conic form of the compiled data
(:class:`~orftpc_cosim.compiled.CompiledProblem`): from ``tau = f / nu`` at that
point, ``tau`` divided by 10 per solve down to the fixed point, each solve damped Newton
steps warm-started from the last. The self-concordant barrier makes Newton's method converge
from any interior point, quadratically near the minimizer, where it takes full steps without
a line search (the barrier's own rounding would hide their decrease); it stops at a decrement
of ``NEWTON_TOL`` relative to the barrier's value, or where no step lowers it any more below
``STALL_TOL`` (the accuracy the Newton system reaches on an ill-conditioned design: about
1e-6 relative in the dynamic-fault observer's gains). No solver's optimum enters the result
(Clarabel's own ``min f`` ends "inaccurate" or fails on these LMIs, and its exponential-cone
form of ``log det`` stalls). Failures are refused with
:class:`~orftpc_cosim.errors.InfeasibleLMIError` naming the design, the stage and the status.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import clarabel
import cvxpy as cp
import numpy as np
import scipy.linalg as sla
from scipy import sparse

from orftpc_cosim.compiled import CompiledProblem
from orftpc_cosim.errors import InfeasibleLMIError, SettingError

#: Clarabel's settings for the design's conic solves: the exact path (no chordal
#: decomposition, which ends "almost solved" on these LMIs).
DESIGN_SETTINGS = {"chordal_decomposition_enable": False, "max_threads": 1}
#: Barrier solves at most, and the relative change of ``tau`` at which the fixed point is
#: taken as reached; Newton steps per barrier solve at most, and the squared Newton
#: decrement at which a barrier solve has converged.
MAX_BARRIER, FIXED_POINT_TOL = 40, 1e-10
MAX_NEWTON, NEWTON_TOL = 500, 1e-15
#: The decrement (relative) of the intermediate solves of the barrier method, which only
#: need to stay near the path.
CENTERING_TOL = 1e-8
#: A Newton decrement (relative to ``|phi|``) below which a step that cannot decrease ``phi``
#: any more counts as converged (the rounding of ``phi`` itself).
STALL_TOL = 1e-10
#: Singular values of the constraints' map below this fraction of the largest: directions
#: no LMI sees.
NULL_TOL = 1e-10
_R2 = np.sqrt(2.0)


class SymmetricVariable:
    """A symmetric matrix variable built from a plain vector, ``M = reshape(T m)``: cvxpy
    replaces variables that carry attributes (``symmetric=True``), and the compiled data is
    read by variable.

    Parameters
    ----------
    n : int
        Size.
    """

    def __init__(self, n: int):
        iu = np.triu_indices(n)
        T = np.zeros((n * n, len(iu[0])))
        for k, (i, j) in enumerate(zip(*iu)):
            T[i * n + j, k] = T[j * n + i, k] = 1.0
        self.n, self.T = n, T
        self.var = cp.Variable(len(iu[0]))
        self.expr = cp.reshape(T @ self.var, (n, n), order="C")

    def value_of(self, vec: np.ndarray) -> np.ndarray:
        """The matrix of an entry vector.

        Parameters
        ----------
        vec : ndarray
            The variable's entries.
        """
        return (self.T @ vec).reshape(self.n, self.n)

    @property
    def value(self) -> np.ndarray:
        """The matrix at the variable's value."""
        return self.value_of(self.var.value)


@dataclass(frozen=True)
class WellPosed:
    """The result of :func:`solve_well_posed`.

    Attributes
    ----------
    value : float
        ``f(v_tau)``, the objective at the selected point.
    lower_bound : float
        ``f(v_tau) - nu tau <= f*``: the selected point is within ``delta`` of optimal.
    delta : float
        The relative gap of the selection.
    solves : int
        Barrier solves the fixed point took.
    newton_steps : int
        Newton steps in all.
    """

    value: float
    lower_bound: float
    delta: float
    solves: int
    newton_steps: int


class _Cone:
    """The cone of the compiled data: nonnegative entries, then PSD blocks (svec)."""

    def __init__(self, dims):
        self.nonneg = int(dims.nonneg)
        self.psd = [int(n) for n in dims.psd]
        self.offsets = np.cumsum([self.nonneg] + [n * (n + 1) // 2 for n in self.psd])
        self.nu = self.nonneg + sum(self.psd)
        self._tri = {n: np.tril_indices(n) for n in self.psd}  # (j, i) of column-major triu

    def mat(self, v: np.ndarray, k: int) -> np.ndarray:
        """Block ``k`` of ``v`` as a symmetric matrix (or a stack, for ``v`` 2-D)."""
        n = self.psd[k]
        j, i = self._tri[n]
        seg = v[self.offsets[k]:self.offsets[k + 1]]
        M = np.zeros(seg.shape[1:] + (n, n))
        w = np.where(i == j, 1.0, 1.0 / _R2)
        vals = np.moveaxis(seg, 0, -1) * w
        M[..., i, j] = vals
        M[..., j, i] = vals
        return M

    def identity(self) -> np.ndarray:
        """``e``: ones on the nonnegative entries, ``svec(I)`` on each block."""
        e = np.zeros(self.offsets[-1])
        e[:self.nonneg] = 1.0
        for k, n in enumerate(self.psd):
            j, i = self._tri[n]
            e[self.offsets[k]:self.offsets[k + 1]] = (i == j).astype(float)
        return e

    def factors(self, s: np.ndarray) -> list | None:
        """Cholesky factors of the blocks of ``s`` (``None`` outside the interior)."""
        if self.nonneg and np.min(s[:self.nonneg]) <= 0:
            return None
        out = []
        for k in range(len(self.psd)):
            try:
                out.append(np.linalg.cholesky(self.mat(s, k)))
            except np.linalg.LinAlgError:
                return None
        return out

    def barrier(self, s: np.ndarray, L: list) -> float:
        """``-sum log s_i - sum log det S_k``."""
        return -(np.sum(np.log(s[:self.nonneg]))
                 + sum(2.0 * np.sum(np.log(np.diag(f))) for f in L))


class _Barrier(NamedTuple):
    """A barrier problem's data: ``c``, the map ``A`` and ``b`` of ``s = b - A x``, the cone
    and each PSD block's slices of ``A`` (``(nvar, n, n)``)."""

    c: np.ndarray
    A: np.ndarray
    b: np.ndarray
    cone: _Cone
    blocks: list


def _newton(problem: _Barrier, x: np.ndarray, inv_tau: float,
            tol: float) -> tuple[np.ndarray, int]:
    r"""Minimize ``phi(x) = c^T x / tau - log det(b - A x)`` (the cone's barrier) by damped
    Newton steps from the interior point ``x``.

    With ``s = b - A x`` and ``S_k = L_k L_k^T``: ``grad = c / tau + J^T e`` and
    ``hess = J^T J``, where ``J``'s column ``v`` stacks ``L_k^-1 A_{k,v} L_k^-T`` (and
    ``A_v / s`` on the nonnegative entries), ``e`` the identities; the step solves
    ``R^T R dx = -grad`` with ``J D^-1 = Q R`` (QR of the column-scaled ``J``: the square
    root of the Hessian's condition; Cholesky of ``J^T J`` for the intermediate solves where
    it succeeds). While ``lambda > 1/4`` (``lambda^2 = -grad^T dx``, the Newton decrement)
    it is damped by ``1 / (1 + lambda)`` and backtracked to stay interior and decrease
    ``phi`` strictly (a step that leaves it unchanged in rounding is none). From
    ``lambda <= 1/4`` on it is the full step, with no line search: for a self-concordant
    ``phi`` the full step stays interior when ``lambda < 1`` and
    ``lambda_+ <= (lambda / (1 - lambda))^2`` (Nesterov and Nemirovski 1994; Boyd and
    Vandenberghe 2004, 9.6.4), whereas the rounding of ``phi`` itself (about 1e-9 of
    ``|phi|`` on an ill-conditioned design, where ``b - A x`` cancels) can hide a decrease of
    ``lambda^2 / 2`` and stall a line search short of the minimizer. It stops when
    ``lambda^2 <= tol`` (relative to ``|phi|``), or, below :data:`STALL_TOL`, when a full
    step no longer lowers ``lambda^2`` or no damped step decreases ``phi`` (the accuracy the
    Newton system reaches); a full step that does not lower ``lambda^2`` above it falls back
    to the line search.
    """
    c, A, b, cone, blocks = problem
    m0 = cone.nonneg
    dec = last = np.inf
    for step in range(1, MAX_NEWTON + 1):
        s = b - A @ x
        L = cone.factors(s)
        rows, ident = [], []
        if m0:
            rows.append(A[:m0] / s[:m0, None])
            ident.append(np.ones(m0))
        for f, Ak in zip(L, blocks):
            Li = sla.solve_triangular(f, np.eye(f.shape[0]), lower=True)
            W = Li @ Ak @ Li.T  # (nvar, n, n)
            rows.append(W.reshape(W.shape[0], -1).T)
            ident.append(np.eye(f.shape[0]).ravel())
        J = np.vstack(rows)
        grad = inv_tau * c + J.T @ np.concatenate(ident)
        d = np.linalg.norm(J, axis=0)
        d[d == 0] = 1.0
        dx = None
        if tol >= CENTERING_TOL:  # centring: Cholesky of the scaled J^T J, ten times cheaper
            try:
                Js = J / d
                dx = -sla.cho_solve(sla.cho_factor(Js.T @ Js), grad / d) / d
            except np.linalg.LinAlgError:
                pass
        if dx is None:  # the final solves, or J^T J singular in rounding: QR
            R = np.linalg.qr(J / d, mode="r")
            dx = -sla.solve_triangular(R, sla.solve_triangular(R, grad / d, trans="T")) / d
        dec = float(-grad @ dx)
        phi = inv_tau * (c @ x) + cone.barrier(s, L)
        if dec <= tol * max(1.0, abs(phi)):
            return x, step
        if dec <= 0.0625:  # lambda <= 1/4: the full step while it lowers lambda (docstring)
            if dec < last and cone.factors(b - A @ (x + dx)) is not None:
                x, last = x + dx, dec
                continue
            if dec <= STALL_TOL * max(1.0, abs(phi)):
                return x, step  # no lower: the accuracy of the Newton system
        t = 1.0 / (1.0 + np.sqrt(max(dec, 0.0))) if dec > 0.0625 else 1.0
        while t > 1e-10:
            xn = x + t * dx
            sn = b - A @ xn
            Ln = cone.factors(sn)
            if Ln is not None and inv_tau * (c @ xn) + cone.barrier(sn, Ln) < phi:
                break
            t *= 0.5
        else:  # no decrease left to find: converged to the rounding of phi, or stuck
            if dec <= STALL_TOL * max(1.0, abs(phi)):
                return x, step
            break
        x = xn
    raise InfeasibleLMIError(f"the barrier's Newton steps did not converge in {step} steps "
                             f"(decrement {dec:.3g})")


def _conic(objective, constraints: list) -> tuple[CompiledProblem, cp.Problem]:
    problem = cp.Problem(cp.Minimize(objective), constraints)
    fixed = {p: p.value for p in problem.parameters()}
    return CompiledProblem(problem, [], fixed, DESIGN_SETTINGS), problem


def solve_well_posed(objective: cp.Expression, constraints: list, name: str,
                     delta: float = 1e-3) -> WellPosed:
    r"""Leave the variables of ``min objective s.t. constraints`` at the central-path point
    of the module docstring (their ``.value``).

    Parameters
    ----------
    objective : cvxpy Expression
        Affine scalar ``f`` to minimize, positive at the optimum.
    constraints : list of cvxpy constraints
        PSD constraints and inequalities, with the margins of the strict inequalities
        already in them, over plain variables (no attributes: see
        :class:`SymmetricVariable`); parameters at their values.
    name : str
        The design, for error messages.
    delta : float
        Relative gap of the selected point, in ``(0, 1)``.

    Returns
    -------
    WellPosed

    Raises
    ------
    InfeasibleLMIError
        When the problem is infeasible, has no strictly feasible point, or a stage fails
        (names the stage and the status).
    SettingError
        For ``delta`` outside ``(0, 1)``, equality constraints, or an optimum that is not
        positive (``delta`` of it is no gap).
    """
    if not 0 < delta < 1:
        raise SettingError(f"{name}: delta = {delta} must be in (0, 1)")
    data, problem = _conic(objective, constraints)
    if data.dims.zero or data.dims.soc or data.dims.exp:
        raise SettingError(f"{name}: a well-posed design takes PSD and inequality constraints "
                           f"over plain variables; this one has {data.dims}")
    cone = _Cone(data.dims)
    A, b = data.A0.toarray(), data.b0.copy()  # Clarabel's form: s = b - A x in the cone
    c = np.asarray(data.c, float)
    # Clarabel's last iterate of min f, whatever its status but infeasible, bounds the
    # interior point's objective (a start near the path); it does not enter the result
    first = data.solve(np.zeros(0))
    if "Infeasible" in first.status:
        raise InfeasibleLMIError(f"{name}: solver status {first.status!r}")
    rough = float(c @ first.x) if np.all(np.isfinite(first.x)) else np.nan
    x = _interior(A, b, c, cone, 2.0 * rough if rough > 0 else None, name)
    # the variables' directions that no LMI sees (the map's null space) are fixed at zero:
    # the barrier method runs in y, x = V y, with V an orthonormal basis of A's row space
    _, sv, vt = np.linalg.svd(A, full_matrices=False)
    V = vt[sv > NULL_TOL * sv[0]].T
    if np.linalg.norm(c - V @ (V.T @ c)) > NULL_TOL * np.linalg.norm(c):
        raise SettingError(f"{name}: the objective changes along a direction no constraint "
                           "sees; the problem is unbounded")
    A, c, y = A @ V, V.T @ c, V.T @ x
    blocks = [cone.mat(A, k) for k in range(len(cone.psd))]  # (nvar, n, n) per block
    # the barrier method: from the interior point's own level, tau / 10 per solve, each
    # warm-started, down to the fixed point nu tau = delta f(v_tau)
    tau, steps = abs(float(c @ y)) / cone.nu, 0
    for solves in range(1, MAX_BARRIER + 1):
        try:
            final = tau <= 1.01 * delta * float(c @ y) / cone.nu  # at the fixed point
            y, k = _newton(_Barrier(c, A, b, cone, blocks), y, 1.0 / tau,
                           NEWTON_TOL if final else CENTERING_TOL)
        except InfeasibleLMIError as exc:
            raise InfeasibleLMIError(f"{name} (central-path selection): {exc}") from None
        steps += k
        value = float(c @ y)
        if not value > 0:
            raise SettingError(f"{name}: the objective reaches {value:.3g}; a well-posed "
                               "selection needs a positive optimum")
        target = delta * value / cone.nu
        if final and abs(target - tau) <= FIXED_POINT_TOL * tau:
            x = V @ y
            for var in problem.variables():
                var.value = data.value(var, x)
            return WellPosed(value=value, lower_bound=value - cone.nu * tau, delta=delta,
                             solves=solves, newton_steps=steps)
        tau = max(target, tau / 10.0)
    raise InfeasibleLMIError(f"{name} (central-path selection): the gap did not settle in "
                             f"{MAX_BARRIER} barrier solves")


def _interior(A, b, c, cone: _Cone, bound: float | None, name: str) -> np.ndarray:
    """A strictly feasible point: Clarabel's ``max t`` s.t. ``b - A x - t e`` in the cone,
    ``t <= 1`` and ``c^T x <= bound`` (without the bound where it leaves no interior)."""
    e = cone.identity()
    n = A.shape[1]
    for limit in (bound, None) if bound is not None else (None,):
        rows = [np.r_[c, 0.0][None, :]] if limit is not None else []
        rhs = [limit] if limit is not None else []
        G = sparse.csc_matrix(np.vstack(rows + [np.r_[np.zeros(n), 1.0][None, :],
                                                np.hstack([A, e[:, None]])]))
        h = np.r_[rhs, 1.0, b]
        cones = [clarabel.NonnegativeConeT(cone.nonneg + 1 + len(rhs))]
        cones += [clarabel.PSDTriangleConeT(k) for k in cone.psd]
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        for key, v in DESIGN_SETTINGS.items():
            setattr(settings, key, v)
        sol = clarabel.DefaultSolver(sparse.csc_matrix((n + 1, n + 1)),
                                     np.r_[np.zeros(n), -1.0], G, h, cones, settings).solve()
        z = np.asarray(sol.x, float)
        if z.size == n + 1 and np.all(np.isfinite(z)) and z[n] > 0 \
                and cone.factors(b - A @ z[:n]) is not None:
            return z[:n]
    margin = f", largest margin {z[n]:.3g}" if z.size == n + 1 else ""
    raise InfeasibleLMIError(f"{name}: the LMIs have no strictly feasible point (solver status "
                             f"{sol.status}{margin})")
