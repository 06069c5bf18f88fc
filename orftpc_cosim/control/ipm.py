r"""A primal-dual interior-point method for small semidefinite programs, warm-started: the
robust MPC's online solver (method.md 5.2).

The problem class is the MPC's in Clarabel's conic form (:mod:`~orftpc_cosim.compiled`)

.. math::

    \min_x c^T x \quad\text{s.t.}\quad G x + s = h, \quad
    s \in \mathcal K = \mathbb R^l_+ \times \mathbb S^{n_1}_+ \times \dots
    \times \mathbb S^{n_k}_+ ,

with its dual ``max -h^T z`` s.t. ``G^T z + c = 0``, ``z`` in the same cone: a few dozen
variables, any number of small blocks (the state, input, cost and output LMIs of every
vertex). Vectors are kept in Clarabel's layout (the orthant's entries, then each block's
``svec``: the scaled upper triangle, column-major); each block's scaling as matrices. The
iteration is compiled (numba, :mod:`~orftpc_cosim.control.ipm_kernels`) and exploits the
structure: ``G`` is 4% dense, so ``G x`` and ``G^T z`` run over its nonzeros; a variable
enters a block through a few entries ``(i, j)``, so the block's scaled operator is a sum of
tabulated outer products; and each block's operator is kept only for the variables that
enter it.

The method is the infeasible-start primal-dual path-following method with Nesterov-Todd
scaling and Mehrotra's predictor-corrector (Vandenberghe, "The CVXOPT linear and quadratic
cone program solvers", 2010, sections 3-5; Todd, Toh, Tutuncu 1998):

* scaling: per PSD block ``L_s L_s^T = S``, ``L_z L_z^T = Z``, ``L_z^T L_s = U Lambda V^T``,
  ``R = L_s V Lambda^{-1/2}``, so ``R^T Z R = R^{-1} S R^{-T} = Lambda`` (``W z = R^T z R``);
  ``d = sqrt(s / z)`` on the orthant. After a step, ``R`` is updated from the factorizations
  of the scaled points ``Lambda + alpha ds`` and ``Lambda + alpha dz``, which stay well
  conditioned near the central path where ``S`` and ``Z`` do not (section 4.1); ``s`` and
  ``z`` themselves are updated by the steps (``Delta s`` from the primal equation), so that
  the residuals shrink with them;
* Newton step, for residuals ``r_x = G^T z + c`` and ``r_z = s + G x - h``:
  ``G^T dz = -r_x``, ``G dx + ds = -r_z``, ``lambda o (ds + dz) = r_s`` (scaled, ``o`` the
  symmetrized product) reduce to the normal equations ``Ghat^T Ghat dx = -r_x + Ghat^T v``
  with ``Ghat_v = R^{-1} G_v R^{-T}`` (eq. (3.9)). ``Ghat^T Ghat = sum_blocks K_b^T K_b`` is
  factored by Cholesky after a Jacobi scaling, a pivot that vanishes in rounding replaced by
  a huge one (Wright's modified Cholesky: that direction leaves the step); where the pivots
  estimate a condition number above ``max_cond`` (Cholesky loses twice the digits of
  ``cond(Ghat)``, which stalls a solve to a very small gap), the factor comes from a QR
  factorization of ``Ghat`` instead. It serves the predictor and the corrector, and each
  solve is refined once against the unscaled dual equation;
* predictor ``r_s = -lambda o lambda``, ``sigma = (mu_aff / mu)^3`` (Mehrotra 1992,
  ``mu_aff`` the gap the affine step would leave); corrector
  ``r_s = -lambda o lambda - ds_a o dz_a + sigma mu e``;
* step 0.99 of the way to the boundary, from the smallest eigenvalue of
  ``Lambda^{-1/2} D Lambda^{-1/2}`` per block (only that eigenvalue, and only when it lies
  below ``-1 / alpha`` of the blocks before).

Warm start: the previous solve's solution, ``s`` and ``z`` shifted into the interior by
``shift * e`` (the MPC's data change only through the state between samples, so the point
is nearly feasible and nearly optimal). Cold start: section 5.3's least-squares point.

Stopping: the primal residual below ``feas_tol`` (relative to ``max(1, |h|)``), the dual one
below ``dual_tol`` (relative to ``max(1, |c|)``) and the duality gap ``s^T z`` below
``g = max(gap_abs, gap_rel |c^T x|)``; or, with ``center > 0``, the point *on* the central
path at that gap: ``lambda_i^2 = mu_t`` for every eigenvalue of the scaled point, ``nu mu_t =
g`` (``nu`` the cone's degree), to ``|lambda_i^2 / mu_t - 1| <= center``. Stopped by the gap
alone, the iterate lies anywhere below it, where the path went: on an optimum's face (the
MPC's gain can be free there) that point depends on the start and on rounding. The central
point is unique (the barrier is strictly convex), the fixed point ``g(x(mu))`` a contraction
of factor ``gap_rel``; the iteration aims at ``mu_t`` (``sigma mu >= mu_t``) and there takes
the pure Newton step ``r_s = mu_t e - lambda o lambda``, which converges quadratically.
Statuses: ``"solved"``; ``"infeasible"`` (a dual ray:
``h^T z < 0``, ``|G^T z| <= feas_tol (-h^T z)``); ``"stall"`` (a step below ``min_step``, a
factorization that fails, or the iteration limit). A solved status says that the iterate
meets these tolerances; whether it satisfies the LMIs is the caller's certificate.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np

from orftpc_cosim.control.ipm_kernels import blocks, cold_start, csr, iterate, shifted, structure
from orftpc_cosim.errors import DimensionError, SettingError

#: Statuses of :meth:`InteriorPoint.solve`, by the compiled iteration's code.
IPM_STATUSES = ("solved", "infeasible", "stall")


@dataclass
class IPMResult:
    """Outcome of :meth:`InteriorPoint.solve`.

    Attributes
    ----------
    x : ndarray
        Primal solution (the best iterate when not solved).
    status : str
        One of :data:`IPM_STATUSES`.
    iterations : int
        Newton steps taken.
    gap : float
        Duality gap ``s^T z`` at the end.
    residual : float
        Largest relative primal or dual residual at the end.
    """

    x: np.ndarray
    status: str
    iterations: int
    gap: float
    residual: float


@cache
def compile_kernels() -> None:
    """Compile the iteration once per process, from numba's on-disk cache when it holds it
    (the first time on a machine takes about half a minute): a cold and a warm solve of
    ``min x_1 + x_2`` s.t. ``x >= 0``, ``[[x_1, 1], [1, x_2]] >= 0``. Every problem has the
    same argument types, so no control sample pays for compilation."""
    ipm = InteriorPoint(np.ones(2), 2, [2], _compile=False)
    G = np.array([[-1.0, 0.0], [0.0, -1.0], [-1.0, 0.0], [0.0, 0.0], [0.0, -1.0]])
    h = np.array([0.0, 0.0, 0.0, np.sqrt(2.0), 0.0])
    for warm in (False, True):
        ipm.solve(G, h, warm=warm)


class InteriorPoint:
    """The method of the module docstring for a fixed objective and cone, the constraint data
    given per solve.

    Parameters
    ----------
    c : ndarray, shape (nv,)
        Objective.
    nonneg : int
        Number of leading nonnegative rows.
    psd : sequence of int
        The PSD blocks' sizes, in the order of their rows after the nonnegative ones.
    feas_tol : float
        Relative primal residual at which to stop (the LMIs' accuracy: the certificate
        needs it).
    dual_tol : float
        Relative dual residual at which to stop: with ``gap_rel`` it bounds how far ``c^T x``
        may lie above the optimum, relatively; the normal equations lose accuracy near the
        optimum, and no more is needed.
    gap_rel, gap_abs : float
        Duality gap at which to stop: ``max(gap_abs, gap_rel |c^T x|)``; it bounds how far
        ``c^T x`` lies above the optimum (the MPC's ``gamma`` needs 1e-6 relative;
        ``benchmarks/mpc_timing.py`` measures it).
    max_iter : int
        Iteration limit (then ``"stall"``).
    shift : float
        Interior shift of a warm start.
    min_step : float
        A shorter step ends the solve as ``"stall"``.
    max_cond : float
        Condition number of the Jacobi-scaled normal equations, estimated from the Cholesky
        pivots, above which they are factored by QR of the scaled operator instead (about
        ten times slower): never by default, where the MPC's solves (gap 1e-6) converge
        with the modified Cholesky factor; a 1e-10 gap needs about 1e10.
    center : float
        With ``center > 0``, stop on the central path at the gap (module docstring), to this
        relative centrality: a solution that neither the start nor rounding can move (the
        MPC's online selection). ``0``: stop anywhere below the gap.

    Raises
    ------
    DimensionError
        For an empty or non-vector ``c``.
    SettingError
        For a negative ``nonneg`` or a PSD size below 1.
    """

    def __init__(self, c: np.ndarray, nonneg: int, psd, feas_tol: float = 1e-8,
                 dual_tol: float = 1e-6, gap_rel: float = 1e-6, gap_abs: float = 1e-12,
                 max_iter: int = 80, shift: float = 1e-2, min_step: float = 1e-8,
                 max_cond: float = np.inf, center: float = 0.0, _compile: bool = True):
        self.c = np.asarray(c, float)
        if self.c.ndim != 1 or not self.c.size:
            raise DimensionError(f"c must be a nonempty vector; got shape {self.c.shape}")
        if isinstance(nonneg, bool) or not isinstance(nonneg, int | np.integer) or nonneg < 0:
            raise SettingError(f"nonneg must be an integer >= 0; got {nonneg!r}")
        bad = [n for n in psd if isinstance(n, bool) or not isinstance(n, int | np.integer)
               or n < 1]
        if bad:
            raise SettingError(f"psd block sizes must be integers >= 1; got {bad}")
        self.nl = int(nonneg)
        self.sizes = np.array([int(n) for n in psd], dtype=np.int64)
        self.m = self.nl + int(np.sum(self.sizes * (self.sizes + 1) // 2))
        self.feas_tol, self.dual_tol = feas_tol, dual_tol
        self.gap_rel, self.gap_abs = gap_rel, gap_abs
        self.max_iter, self.shift, self.min_step = max_iter, shift, min_step
        self.max_cond, self.center = max_cond, center
        #: The last solution ``(x, s, z)`` when that solve ended solved, for a warm start.
        self.warm: tuple | None = None
        self._pattern: tuple | None = None
        if _compile:
            compile_kernels()

    def __getstate__(self) -> dict:
        """Pickled without the structure of the last ``G`` (rebuilt at the next solve)."""
        return {**self.__dict__, "_pattern": None}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        compile_kernels()

    def _sparsity(self, G: np.ndarray) -> tuple:
        """``G``'s structure for the compiled iteration (:func:`structure`, :func:`csr`),
        rebuilt only when its nonzero pattern changes (the MPC's changes only in values):
        both list the nonzeros in row-major order, so the values are one gather."""
        mask = G != 0.0
        if self._pattern is None or not np.array_equal(mask, self._pattern[0]):
            br = blocks(self.nl, self.sizes)[0]
            self._pattern = (mask, np.flatnonzero(mask), structure(G, self.nl, self.sizes, br),
                             csr(G))
        _, flat, st, Gs = self._pattern
        vals = G.reshape(-1)[flat]
        # st[7]: the values of the nonzeros in the PSD blocks, the rows after the orthant's
        return st[:7] + (vals[Gs[0][self.nl]:],) + st[8:], (Gs[0], Gs[1], vals)

    def solve(self, G: np.ndarray, h: np.ndarray, warm: bool = True) -> IPMResult:
        """Solve for dense ``G`` (m, nv) and ``h`` (m,) in Clarabel's layout (the orthant's
        rows, then each PSD block's scaled upper-triangular vector, column-major), from the
        previous solve's solution when ``warm`` and there is one.

        Parameters
        ----------
        G, h : ndarray
            Constraint data.
        warm : bool
            Start from the previous solution.
        """
        G = np.ascontiguousarray(G, dtype=float)
        h = np.ascontiguousarray(h, dtype=float)
        if G.shape != (self.m, self.c.size) or h.shape != (self.m,):
            raise DimensionError(f"G must have shape {(self.m, self.c.size)} and h "
                                 f"{(self.m,)} for this cone; got {G.shape} and {h.shape}")
        nl, bn = self.nl, self.sizes
        if warm and self.warm is not None:
            x, s, z = self.warm
            s, z = shifted(s, nl, bn, self.shift), shifted(z, nl, bn, self.shift)
        else:
            try:
                x, s, z = cold_start(self.c, G, h, nl, bn)
            except np.linalg.LinAlgError:  # a rank-deficient G
                return IPMResult(np.zeros_like(self.c), "stall", 0, np.inf, np.inf)
        st, Gs = self._sparsity(G)
        code, k, x, s, z, gap, res = iterate(
            self.c, G, h, nl, bn, st, Gs, x.copy(), s, z, self.feas_tol, self.dual_tol,
            self.gap_rel, self.gap_abs, self.max_iter, self.min_step, self.max_cond,
            self.center)
        status = IPM_STATUSES[code]
        self.warm = (x, s, z) if status == "solved" else None
        return IPMResult(x, status, int(k), float(gap), float(res))
