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
iteration is compiled (numba) and exploits the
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
is nearly feasible and nearly optimal); with ``warm_gap``, instead of the solution the last
iterate before it whose gap was ``warm_gap`` times the central point's (the MPC's: a point
with room for the next state's data, :data:`WARM_GAP`). Cold start: section 5.3's
least-squares point.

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

Layout of this module: the small-matrix kernels the iteration runs on the 5x5 and 13x13
blocks of the MPC's LMIs (a Cholesky factor and its modified form, a triangular inverse,
small products, the Nesterov-Todd scaling of one block, the step length's smallest
eigenvalue), where LAPACK's per-call cost exceeds the arithmetic (``benchmarks/ipm_kernels.py``
measures them side by side); the compiled iteration; :class:`InteriorPoint`, its driver; and
:class:`InteriorPointSolver`, the MPC's online solver over its compiled program. Everything
compiled lives in this one file on purpose: numba's on-disk cache is invalidated by the
defining file only, and a caller's cache holds its callees' code. Kernels report failure by
their return value (compiled code raises no exception worth catching in a control loop).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import cache
from typing import TYPE_CHECKING

import numba
import numpy as np

from orftpc_cosim.errors import DimensionError, SettingError

if TYPE_CHECKING:
    from orftpc_cosim.compiled import CompiledProblem
    from orftpc_cosim.control.lmi import Layout
    from orftpc_cosim.control.solution import Candidate

_R2 = np.sqrt(2.0)
#: Compiled once per machine and cached beside the sources (or in numba's user cache).
jit = numba.njit(cache=True, error_model="numpy", nogil=True, fastmath={"reassoc", "contract"})


#: Below this size a product runs in loops, above it in BLAS (whose small-matrix kernels
#: win from about 8, ``benchmarks/ipm_kernels.py``).
BLAS_FROM = 8


@jit
def mm(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``A @ B`` for small matrices: BLAS from :data:`BLAS_FROM` rows, else loops.

    Parameters
    ----------
    A, B : ndarray
        The factors (2-D, contiguous).
    """
    return A @ B if A.shape[0] >= BLAS_FROM else mm_loops(A, B)


@jit
def mm_loops(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``A @ B`` in loops (no BLAS call's fixed cost).

    Parameters
    ----------
    A, B : ndarray
        The factors (2-D).
    """
    n, p = A.shape
    out = np.zeros((n, B.shape[1]))
    for i in range(n):
        for k in range(p):
            a = A[i, k]
            for j in range(B.shape[1]):
                out[i, j] += a * B[k, j]
    return out


@jit
def mtm(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``A^T @ B`` for small matrices.

    Parameters
    ----------
    A, B : ndarray
        The factors (2-D, contiguous).
    """
    if A.shape[1] >= BLAS_FROM:
        return A.T @ B
    return mm_loops(A.T.copy(), B)


@jit
def mmt(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``A @ B^T`` for small matrices.

    Parameters
    ----------
    A, B : ndarray
        The factors (2-D, contiguous).
    """
    if A.shape[0] >= BLAS_FROM:
        return A @ B.T
    return mm_loops(A, B.T.copy())


@jit
def cholesky(A: np.ndarray, L: np.ndarray) -> bool:
    """``L`` lower triangular with ``L L^T = A``; ``False`` when ``A`` is not positive
    definite (a pivot ``<= 0`` or not finite).

    Parameters
    ----------
    A : ndarray, shape (n, n)
        Symmetric; its lower triangle is read.
    L : ndarray, shape (n, n)
        Output.
    """
    n = A.shape[0]
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0 or not np.isfinite(s):
            return False
        dj = np.sqrt(s)
        L[j, j] = dj
        for i in range(j + 1, n):
            t = A[i, j]
            for k in range(j):
                t -= L[i, k] * L[j, k]
            L[i, j] = t / dj
        for i in range(j):
            L[i, j] = 0.0
    return True


@jit
def modified_cholesky(A: np.ndarray, L: np.ndarray, floor: float) -> tuple:
    """``L L^T = A`` with every pivot ``<= floor`` replaced by ``1e64`` (Wright 1999: the
    solve then leaves that direction out; for the normal equations of an interior-point
    method near the optimum, whose rounding makes them indefinite there). Returns the
    smallest and largest kept pivot (``(inf, 0)`` when none is kept).

    Parameters
    ----------
    A : ndarray, shape (n, n)
        Symmetric; its lower triangle is read.
    L : ndarray, shape (n, n)
        Output.
    floor : float
        Pivots (squared diagonal entries of ``L``) at or below it are replaced.
    """
    n = A.shape[0]
    lo, hi = np.inf, 0.0
    for j in range(n):
        t = A[j, j]
        for k in range(j):
            t -= L[j, k] * L[j, k]
        if t > floor:
            L[j, j] = np.sqrt(t)
            lo, hi = min(lo, L[j, j]), max(hi, L[j, j])
        else:
            L[j, j] = 1e64
        for i in range(j + 1, n):
            t = A[i, j]
            for k in range(j):
                t -= L[i, k] * L[j, k]
            L[i, j] = t / L[j, j]
        for i in range(j):
            L[i, j] = 0.0
    return lo, hi


@jit
def lower_inverse(L: np.ndarray, Li: np.ndarray) -> None:
    """``Li = L^{-1}`` for a lower triangular ``L`` with a nonzero diagonal.

    Parameters
    ----------
    L : ndarray, shape (n, n)
        Lower triangular.
    Li : ndarray, shape (n, n)
        Output.
    """
    n = L.shape[0]
    Li[:, :] = 0.0
    for j in range(n):
        Li[j, j] = 1.0 / L[j, j]
        for i in range(j + 1, n):
            t = 0.0
            for k in range(j, i):
                t -= L[i, k] * Li[k, j]
            Li[i, j] = t / L[i, i]


@jit
def cho_solve(L: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """``out = (L L^T)^{-1} b``.

    Parameters
    ----------
    L : ndarray, shape (n, n)
        A lower triangular factor.
    b : ndarray, shape (n,)
        Right-hand side.
    out : ndarray, shape (n,)
        Output (may not be ``b``).
    """
    n = L.shape[0]
    for i in range(n):
        t = b[i]
        for k in range(i):
            t -= L[i, k] * out[k]
        out[i] = t / L[i, i]
    for i in range(n - 1, -1, -1):
        t = out[i]
        for k in range(i + 1, n):
            t -= L[k, i] * out[k]
        out[i] = t / L[i, i]


@jit
def nt_scaling(S: np.ndarray, Z: np.ndarray, R: np.ndarray, Ri: np.ndarray,
               lam: np.ndarray) -> bool:
    r"""The Nesterov-Todd scaling of one block: ``R`` with ``R^T Z R = R^{-1} S R^{-T} =
    diag(lam)``, ``Ri = R^{-1}``; ``False`` when ``S`` or ``Z`` is not positive definite.

    With ``L_s L_s^T = S``, ``L_z L_z^T = Z`` and the eigendecomposition
    ``L_s^T Z L_s = (L_z^T L_s)^T (L_z^T L_s) = V diag(lam)^2 V^T`` (``lam`` the singular
    values of ``L_z^T L_s``, Vandenberghe 2010, eq. (4.2)): ``R = L_s V diag(lam)^{-1/2}``,
    ``R^{-1} = diag(lam)^{1/2} V^T L_s^{-1}``. Squaring costs the small ``lam`` relative
    accuracy ``eps (lam_max / lam_min)^2``; the method scales points near the central path
    (``lam`` nearly uniform), where that is below 1e-10.

    Parameters
    ----------
    S, Z : ndarray, shape (n, n)
        The primal and dual block, symmetric positive definite.
    R, Ri : ndarray, shape (n, n)
        Outputs: the scaling and its inverse.
    lam : ndarray, shape (n,)
        Output: the scaled point.
    """
    n = S.shape[0]
    Ls, Lz = np.empty((n, n)), np.empty((n, n))
    if not cholesky(S, Ls) or not cholesky(Z, Lz):
        return False
    B = mtm(Lz, Ls)
    w, V = np.linalg.eigh(mtm(B, B))
    if not w[0] > 0.0:
        return False
    Lsi = np.empty((n, n))
    lower_inverse(Ls, Lsi)
    T = mm(Ls, V)
    Vt = mtm(V, Lsi)
    for j in range(n):
        lam[j] = np.sqrt(w[j])
        q = 1.0 / np.sqrt(lam[j])
        for i in range(n):
            R[i, j] = T[i, j] * q
        for i in range(n):
            Ri[j, i] = Vt[j, i] / q
    return True


@jit
def _tridiagonal(A: np.ndarray, d: np.ndarray, e: np.ndarray) -> None:
    """The diagonal ``d`` and off-diagonal ``e`` of a tridiagonal matrix similar to the
    symmetric ``A`` (Householder reflections; ``A`` is overwritten)."""
    n = A.shape[0]
    v, p = np.empty(n), np.empty(n)
    for k in range(n - 2):
        alpha = 0.0
        for i in range(k + 1, n):
            alpha += A[i, k] * A[i, k]
        alpha = np.sqrt(alpha)
        if A[k + 1, k] > 0.0:
            alpha = -alpha
        e[k] = alpha
        if alpha == 0.0:
            continue
        for i in range(k + 1, n):
            v[i] = A[i, k]
        v[k + 1] -= alpha
        vn = 0.0
        for i in range(k + 1, n):
            vn += v[i] * v[i]
        beta = 2.0 / vn
        pv = 0.0
        for i in range(k + 1, n):
            t = 0.0
            for j in range(k + 1, n):
                t += A[i, j] * v[j]
            p[i] = beta * t
            pv += p[i] * v[i]
        c = 0.5 * beta * pv
        for i in range(k + 1, n):
            p[i] -= c * v[i]
        for i in range(k + 1, n):
            for j in range(k + 1, n):
                A[i, j] -= v[i] * p[j] + p[i] * v[j]
    for i in range(n):
        d[i] = A[i, i]
    if n >= 2:
        e[n - 2] = A[n - 1, n - 2]


@jit
def _below(d: np.ndarray, e: np.ndarray, t: float) -> int:
    """How many eigenvalues of the tridiagonal ``(d, e)`` lie below ``t`` (Sturm)."""
    count, q = 0, 1.0
    for i in range(d.size):
        q = d[i] - t - (e[i - 1] * e[i - 1] / q if i > 0 else 0.0)
        if q == 0.0:
            q = -1e-300
        if q < 0.0:
            count += 1
    return count


@jit
def min_eigenvalue_below(A: np.ndarray, t: float, rtol: float) -> float:
    """The smallest eigenvalue of the symmetric ``A`` (overwritten) when it lies below ``t``,
    to ``rtol`` relative; ``t`` itself when none does (tridiagonalization and bisection:
    only the one eigenvalue the step length needs).

    Parameters
    ----------
    A : ndarray, shape (n, n)
        Symmetric; overwritten.
    t : float
        Threshold.
    rtol : float
        Relative width of the final bisection interval.
    """
    n = A.shape[0]
    d, e = np.empty(n), np.zeros(n)
    _tridiagonal(A, d, e)
    if _below(d, e, t) == 0:
        return t
    lo = np.inf
    for i in range(n):
        r = (abs(e[i - 1]) if i > 0 else 0.0) + (abs(e[i]) if i < n - 1 else 0.0)
        lo = min(lo, d[i] - r)
    hi = t
    while hi - lo > rtol * max(abs(lo), abs(hi)):
        mid = 0.5 * (lo + hi)
        if _below(d, e, mid) > 0:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


# ----- the cone's product space: svec <-> mat per block ------------------------------------
@jit
def _mat(v: np.ndarray, r0: int, n: int) -> np.ndarray:
    """``mat`` of the block's scaled upper triangle ``v[r0:]`` (column-major)."""
    M, k = np.empty((n, n)), r0
    for j in range(n):
        for i in range(j + 1):
            a = v[k] if i == j else v[k] / _R2
            M[i, j] = M[j, i] = a
            k += 1
    return M


@jit
def _svec(M: np.ndarray, out: np.ndarray, r0: int) -> None:
    """``out[r0:] = svec((M + M^T) / 2)``."""
    n, k = M.shape[0], r0
    for j in range(n):
        for i in range(j + 1):
            out[k] = M[i, i] if i == j else (M[i, j] + M[j, i]) / _R2
            k += 1


@jit
def blocks(nl, bn):
    """Each block's first row in the vectors (``br``), offset in the flat matrices (``bm``)
    and in ``lambda`` (``bl``), and the two totals.

    Parameters
    ----------
    nl : int
        Orthant rows.
    bn : ndarray of int64
        The PSD blocks' sizes.
    """
    nb = bn.size
    br, bm, bl = np.empty(nb, np.int64), np.empty(nb, np.int64), np.empty(nb, np.int64)
    r, q, t = nl, 0, 0
    for b in range(nb):
        br[b], bm[b], bl[b] = r, q, t
        r += bn[b] * (bn[b] + 1) // 2
        q += bn[b] * bn[b]
        t += bn[b]
    return br, bm, bl, q, t


@jit
def _add_identity(v, nl, bn, br, t):
    """``v + t e`` (``e`` the cone's identity: ones, and each block's identity)."""
    out = v.copy()
    out[:nl] += t
    for b in range(bn.size):
        k = br[b]
        for j in range(bn[b]):
            k += j
            out[k] += t
            k += 1
    return out


@jit
def _interior_shift(v, nl, bn, br):
    """The least ``t`` that puts ``v + t e`` inside the cone: ``1 - min eig`` when that is
    ``<= 0`` (Vandenberghe 2010, section 7.2), else 0."""
    low = np.inf
    for i in range(nl):
        low = min(low, v[i])
    for b in range(bn.size):
        low = min(low, np.linalg.eigvalsh(_mat(v, br[b], bn[b]))[0])
    return 1.0 - low if low <= 0.0 else 0.0


@jit
def _scalings(s, z, nl, bn, br, bm, bl, nmat, nlam):
    """``R``, ``R^-1``, ``lambda`` of every block at ``(s, z)``; ``ok``."""
    R, Ri, lam = np.zeros(nmat), np.zeros(nmat), np.zeros(nlam)
    for b in range(bn.size):
        n = bn[b]
        Rb = R[bm[b]:bm[b] + n * n].reshape((n, n))
        Rib = Ri[bm[b]:bm[b] + n * n].reshape((n, n))
        if not nt_scaling(_mat(s, br[b], n), _mat(z, br[b], n), Rb, Rib,
                          lam[bl[b]:bl[b] + n]):
            return R, Ri, lam, False
    return R, Ri, lam, True


@jit
def _congruence(Ri, v, out, r0, n, transpose):
    """``out[r0:] = svec(Ri mat(v) Ri^T)`` (``Ri^T mat(v) Ri`` with ``transpose``)."""
    M = _mat(v, r0, n)
    P = mm(mtm(Ri, M), Ri) if transpose else mmt(mm(Ri, M), Ri)
    _svec(P, out, r0)


# ----- the iteration ----------------------------------------------------------------------
@jit
def csr(G):
    """``G``'s nonzeros by row: ``(indptr, indices, data)`` (the MPC's ``G`` is 4% dense).

    Parameters
    ----------
    G : ndarray, shape (m, nv)
        Dense constraint matrix.
    """
    m, nv = G.shape
    ptr = np.zeros(m + 1, np.int64)
    for r in range(m):
        for v in range(nv):
            if G[r, v] != 0.0:
                ptr[r + 1] += 1
    for r in range(m):
        ptr[r + 1] += ptr[r]
    idx, val = np.empty(ptr[m], np.int64), np.empty(ptr[m])
    for r in range(m):
        q = ptr[r]
        for v in range(nv):
            if G[r, v] != 0.0:
                idx[q], val[q] = v, G[r, v]
                q += 1
    return ptr, idx, val


@jit
def _mv(Gs, x):
    """``G x`` for ``G`` by :func:`csr`."""
    ptr, idx, val = Gs
    m = ptr.size - 1
    out = np.empty(m)
    for r in range(m):
        t = 0.0
        for q in range(ptr[r], ptr[r + 1]):
            t += val[q] * x[idx[q]]
        out[r] = t
    return out


@jit
def _mtv(Gs, z, nv):
    """``G^T z`` for ``G`` by :func:`csr`."""
    ptr, idx, val = Gs
    out = np.zeros(nv)
    for r in range(ptr.size - 1):
        for q in range(ptr[r], ptr[r + 1]):
            out[idx[q]] += val[q] * z[r]
    return out


@jit
def structure(G, nl, bn, br):
    """``G``'s nonzeros in the PSD blocks, for :func:`_scaled_operator`: per block the
    variables that enter it (``bc``, from ``bcp[b]``), the distinct positions ``(i, j)``
    of nonzeros (``pi``, ``pj``, from ``pp[b]``), and each nonzero's position, local
    variable and value (``nzp``, ``nzc``, ``nzg``, from ``zp[b]``); ``ko[b]``: where the
    block's compact operator starts.

    Parameters
    ----------
    G : ndarray, shape (m, nv)
        Dense constraint matrix.
    nl, bn, br
        Orthant rows, block sizes and first rows (:func:`blocks`).
    """
    m, nv = G.shape
    nb = bn.size
    cnt = 0
    for r in range(nl, m):
        for v in range(nv):
            if G[r, v] != 0.0:
                cnt += 1
    bc, bcp = np.empty(max(1, nb * nv), np.int64), np.zeros(nb + 1, np.int64)
    pi, pj = np.empty(m, np.int64), np.empty(m, np.int64)
    pp, zp, ko = np.zeros(nb + 1, np.int64), np.zeros(nb + 1, np.int64), np.zeros(nb + 1,
                                                                                   np.int64)
    nzp, nzc, nzg = np.empty(cnt, np.int64), np.empty(cnt, np.int64), np.empty(cnt)
    loc = np.empty(nv, np.int64)
    q, npair, ncol = 0, 0, 0
    for b in range(nb):
        n = bn[b]
        nvec = n * (n + 1) // 2
        loc[:] = -1
        for r in range(br[b], br[b] + nvec):
            for v in range(nv):
                if G[r, v] != 0.0:
                    loc[v] = 0
        start = ncol
        for v in range(nv):
            if loc[v] >= 0:
                loc[v] = ncol - start
                bc[ncol] = v
                ncol += 1
        bcp[b + 1] = ncol
        ko[b + 1] = ko[b] + (ncol - start) * nvec
        r = br[b]
        for j in range(n):
            for i in range(j + 1):
                first = True
                for v in range(nv):
                    if G[r, v] != 0.0:
                        if first:
                            pi[npair], pj[npair] = i, j
                            npair += 1
                            first = False
                        nzp[q], nzc[q], nzg[q] = npair - 1, loc[v], G[r, v]
                        q += 1
                r += 1
        pp[b + 1], zp[b + 1] = npair, q
    return bc, bcp, pi, pj, pp, nzp, nzc, nzg, zp, ko


@jit
def _scaled_operator(G, d, Ri, nl, bn, bm, st, Kl, Kc):
    r"""The scaled operator ``Ghat``: its orthant rows ``Kl[v] = G_l[:, v] / d`` and, per
    block, the compact rows ``svec(R^{-1} G_v R^{-T})`` of the variables that enter it. A
    nonzero ``g`` of ``svec(G_v)`` at ``(i, j)`` adds ``g / sqrt 2 (r_i r_j^T + r_j r_i^T)``
    (``g r_i r_i^T`` on the diagonal; ``r_i`` the column ``i`` of ``R^{-1}``): each distinct
    position's ``svec`` is tabulated once per block."""
    bc, bcp, pi, pj, pp, nzp, nzc, nzg, zp, ko = st
    nv = Kl.shape[0]
    for v in range(nv):
        for i in range(nl):
            Kl[v, i] = G[i, v] / d[i]
    for b in range(bn.size):
        n = bn[b]
        nvec = n * (n + 1) // 2
        RiT = Ri[bm[b]:bm[b] + n * n].reshape((n, n)).T.copy()
        T = np.empty((pp[b + 1] - pp[b], nvec))
        for u in range(pp[b], pp[b + 1]):
            ri, rj, row = RiT[pi[u]], RiT[pj[u]], T[u - pp[b]]
            k = 0
            if pi[u] == pj[u]:
                for qq in range(n):
                    a = ri[qq] * _R2
                    for p in range(qq):
                        row[k] = a * ri[p]
                        k += 1
                    row[k] = ri[qq] * ri[qq]
                    k += 1
            else:
                for qq in range(n):
                    for p in range(qq):
                        row[k] = ri[p] * rj[qq] + rj[p] * ri[qq]
                        k += 1
                    row[k] = _R2 * ri[qq] * rj[qq]
                    k += 1
        Kb = Kc[ko[b]:ko[b + 1]].reshape((bcp[b + 1] - bcp[b], nvec))
        Kb[:, :] = 0.0
        for q in range(zp[b], zp[b + 1]):
            row, g, kr = T[nzp[q] - pp[b]], nzg[q], Kb[nzc[q]]
            for k in range(nvec):
                kr[k] += g * row[k]


@jit
def _gram(Kl, Kc, bn, st):
    """``H = Ghat^T Ghat`` from the orthant rows and each block's compact rows."""
    bc, bcp, _, _, _, _, _, _, _, ko = st
    nv, nl = Kl.shape
    H = np.zeros((nv, nv))
    for u in range(nv):
        for v in range(nv):
            t = 0.0
            for i in range(nl):
                t += Kl[u, i] * Kl[v, i]
            H[u, v] = t
    for b in range(bn.size):
        nvec = bn[b] * (bn[b] + 1) // 2
        nvb = bcp[b + 1] - bcp[b]
        Kb = Kc[ko[b]:ko[b + 1]].reshape((nvb, nvec))
        for u in range(nvb):
            cu, ku = bc[bcp[b] + u], Kb[u]
            for v in range(u + 1):
                kv, t = Kb[v], 0.0
                for k in range(nvec):
                    t += ku[k] * kv[k]
                cv = bc[bcp[b] + v]
                H[cu, cv] += t
                if v != u:
                    H[cv, cu] += t
    return H


@jit
def _apply_t(Kl, Kc, bn, br, st, y):
    """``Ghat^T y``: the variables' side (``y`` in the rows' layout)."""
    bc, bcp, _, _, _, _, _, _, _, ko = st
    nv, nl = Kl.shape
    out = np.zeros(nv)
    for v in range(nv):
        for i in range(nl):
            out[v] += Kl[v, i] * y[i]
    for b in range(bn.size):
        nvec = bn[b] * (bn[b] + 1) // 2
        nvb = bcp[b + 1] - bcp[b]
        Kb = Kc[ko[b]:ko[b + 1]].reshape((nvb, nvec))
        t = Kb @ y[br[b]:br[b] + nvec]
        for u in range(nvb):
            out[bc[bcp[b] + u]] += t[u]
    return out


@jit
def _apply(Kl, Kc, bn, br, st, dx, m):
    """``Ghat dx``: the rows' side."""
    bc, bcp, _, _, _, _, _, _, _, ko = st
    nv, nl = Kl.shape
    out = np.empty(m)
    for i in range(nl):
        t = 0.0
        for v in range(nv):
            t += Kl[v, i] * dx[v]
        out[i] = t
    for b in range(bn.size):
        nvec = bn[b] * (bn[b] + 1) // 2
        nvb = bcp[b + 1] - bcp[b]
        Kb = Kc[ko[b]:ko[b + 1]].reshape((nvb, nvec))
        xb = np.empty(nvb)
        for u in range(nvb):
            xb[u] = dx[bc[bcp[b] + u]]
        out[br[b]:br[b] + nvec] = Kb.T @ xb
    return out


@jit
def _normal_factor(H, Kl, Kc, bn, br, st, m, max_cond):
    """``L``, ``sc`` with ``L L^T = D K K^T D``, ``D = diag(sc)`` the Jacobi scaling: from
    Cholesky, a pivot below ``1e-20`` (of the unit diagonal) replaced by a huge one, which
    drops that direction from the step (Wright 1999, "Modified Cholesky factorizations in
    interior-point algorithms for linear programming"); where the other pivots estimate a
    condition number above ``max_cond``, from the QR factorization of ``K`` (``D = I``), whose
    error grows with the square root of that. ``ok`` false when neither has a full rank."""
    nv = H.shape[0]
    sc = np.empty(nv)
    for i in range(nv):
        sc[i] = 1.0 / np.sqrt(H[i, i]) if H[i, i] > 0.0 else 1.0
    Hs = H * np.outer(sc, sc)
    L = np.empty((nv, nv))
    lo, hi = modified_cholesky(Hs, L, 1e-20)
    if (hi / lo) ** 2 <= max_cond:
        return L, sc, True
    bc, bcp, _, _, _, _, _, _, _, ko = st
    K = np.zeros((m, nv))  # Ghat itself
    for v in range(nv):
        for i in range(Kl.shape[1]):
            K[i, v] = Kl[v, i]
    for b in range(bn.size):
        nvec = bn[b] * (bn[b] + 1) // 2
        nvb = bcp[b + 1] - bcp[b]
        Kb = Kc[ko[b]:ko[b + 1]].reshape((nvb, nvec))
        for u in range(nvb):
            K[br[b]:br[b] + nvec, bc[bcp[b] + u]] = Kb[u]
    _, Rq = np.linalg.qr(K)
    L = Rq.T.copy()
    sc[:] = 1.0
    for i in range(nv):
        if not abs(L[i, i]) > 0.0:
            return L, sc, False
    return L, sc, True


@jit
def _hsolve(L, sc, r):
    out = np.empty(r.size)
    cho_solve(L, sc * r, out)
    return sc * out


@jit
def _block_step(lam, Dv, r0, n, amax, rtol):
    """``amax`` lowered to the largest step keeping ``diag(lam) + a mat(Dv)`` positive
    definite: ``-1 / lambda_min(Lambda^{-1/2} mat(Dv) Lambda^{-1/2})``."""
    M = _mat(Dv, r0, n)
    for i in range(n):
        for j in range(n):
            M[i, j] /= np.sqrt(lam[i] * lam[j])
    low = min_eigenvalue_below(M, -1.0 / amax, rtol)
    return min(amax, -1.0 / low)


@jit
def _max_step(laml, ds, dz, lam, nl, bn, br, bl, amax, rtol):
    """The largest step ``<= amax`` that keeps ``lambda + a ds`` and ``lambda + a dz`` in
    the cone, to ``rtol`` relative."""
    a = amax
    for i in range(nl):
        if ds[i] < 0.0:
            a = min(a, -laml[i] / ds[i])
        if dz[i] < 0.0:
            a = min(a, -laml[i] / dz[i])
    for b in range(bn.size):
        n = bn[b]
        lb = lam[bl[b]:bl[b] + n]
        a = _block_step(lb, ds, br[b], n, a, rtol)
        a = _block_step(lb, dz, br[b], n, a, rtol)
    return a


@jit
def _direction(Kl, Kc, st, L, sc, Gs, rx, bz, q, d, Ri, nl, bn, br, bm):
    """``G^T dz = -r_x``, ``G dx + ds = -r_z``, ``ds + dz = q`` in scaled variables:
    ``dx`` from the normal equations ``Ghat^T Ghat dx = -r_x + Ghat^T (bz - q)``, refined once
    against the unscaled dual equation; returns ``dx``, the scaled ``ds`` and ``dz``."""
    v = bz - q
    m = v.size
    dx = _hsolve(L, sc, -rx + _apply_t(Kl, Kc, bn, br, st, v))
    dz = _apply(Kl, Kc, bn, br, st, dx, m) - v
    # refinement: the dual equation's residual G^T (W^-1 dz) + r_x, unscaled
    un = np.empty(m)
    un[:nl] = dz[:nl] / d
    for b in range(bn.size):
        n = bn[b]
        _congruence(Ri[bm[b]:bm[b] + n * n].reshape((n, n)), dz, un, br[b], n, True)
    dx = dx - _hsolve(L, sc, _mtv(Gs, un, rx.size) + rx)
    dz = _apply(Kl, Kc, bn, br, st, dx, m) - v
    return dx, q - dz, dz


@jit
def iterate(c, G, h, nl, bn, st, Gs, x, s, z, feas_tol, dual_tol, gap_rel, gap_abs, max_iter,
             min_step, max_cond, center, warm_gap, mx, ms, mz):
    """The predictor-corrector iteration of the module docstring from ``(x, s, z)``, ``s``
    and ``z`` inside the cone: ``(code, iterations, x, s, z, gap, residual)``, the code an
    index of :data:`~orftpc_cosim.control.ipm.IPM_STATUSES`; the point the last iterate after
    ``max_iter`` steps (``"paused"``), the best one where a step failed (``"stall"``).

    Parameters
    ----------
    c, G, h
        The problem (``G`` dense, ``h`` in Clarabel's layout).
    nl, bn
        Orthant rows and block sizes.
    st, Gs
        ``G``'s structure (:func:`structure`) and rows (:func:`csr`).
    x, s, z
        The starting point.
    feas_tol, dual_tol, gap_rel, gap_abs, max_iter, min_step, max_cond, center, warm_gap
        As :class:`~orftpc_cosim.control.ipm.InteriorPoint`.
    mx, ms, mz
        Overwritten with each iterate whose gap is at least ``warm_gap`` times the central
        point's (``warm_gap > 0``): the next solve's warm start.
    """
    m, nv = G.shape
    br, bm, bl, nmat, nlam = blocks(nl, bn)
    nu = nl + nlam
    nh = max(1.0, np.sqrt(h @ h))
    nc = max(1.0, np.sqrt(c @ c))
    R, Ri, lam, ok = _scalings(s, z, nl, bn, br, bm, bl, nmat, nlam)
    code, k, gap, res = 2, 0, np.inf, np.inf
    best_merit = np.inf
    bx, bs, bz_, bgap, bres = x.copy(), s.copy(), z.copy(), np.inf, np.inf
    Kl, Kc = np.empty((nv, nl)), np.empty(st[-1][-1])
    if not ok:
        return code, 0, bx, bs, bz_, gap, res
    for k in range(max_iter + 1):
        Gx = _mv(Gs, x)
        rz = s + Gx - h
        Gz = _mtv(Gs, z, nv)
        rx = Gz + c
        gap = s[:nl] @ z[:nl] + lam @ lam
        pres = np.sqrt(rz @ rz) / nh
        dres = np.sqrt(rx @ rx) / nc
        res = max(pres, dres)
        # the central point's gap nu mu_t = max(gap_abs, gap_rel |c^T x|)
        mu_t = max(gap_abs, gap_rel * abs(c @ x)) / nu
        if warm_gap > 0.0 and gap >= warm_gap * nu * mu_t:
            mx[:], ms[:], mz[:] = x, s, z
        if center > 0.0:
            cen = 0.0
            for i in range(nl):
                cen = max(cen, abs(s[i] * z[i] / mu_t - 1.0))
            for i in range(nlam):
                cen = max(cen, abs(lam[i] * lam[i] / mu_t - 1.0))
            merit = max(pres / feas_tol, dres / dual_tol, cen / center)
        else:
            merit = max(pres / feas_tol, dres / dual_tol, gap / (nu * mu_t))
        if merit <= 1.0:
            return 0, k, x, s, z, gap, res
        if merit < best_merit:
            best_merit = merit
            bx[:], bs[:], bz_[:], bgap, bres = x, s, z, gap, res
        hz = h @ z
        if hz < 0.0 and np.sqrt(Gz @ Gz) <= feas_tol * -hz:
            return 1, k, x, s, z, gap, res
        if k == max_iter:  # paused: the last point, to go on from (InteriorPoint.advance)
            return 3, k, x, s, z, gap, res
        # ----- one predictor-corrector step
        d = np.sqrt(s[:nl] / z[:nl])
        laml = np.sqrt(s[:nl] * z[:nl])
        mu = gap / nu
        _scaled_operator(G, d, Ri, nl, bn, bm, st, Kl, Kc)
        L, sc, ok = _normal_factor(_gram(Kl, Kc, bn, st), Kl, Kc, bn, br, st, m, max_cond)
        if not ok:
            break
        bz = np.empty(m)  # W^-T (-r_z)
        bz[:nl] = -rz[:nl] / d
        for b in range(bn.size):
            n = bn[b]
            _congruence(Ri[bm[b]:bm[b] + n * n].reshape((n, n)), -rz, bz, br[b], n, False)
        # predictor: lambda o (ds + dz) = -lambda o lambda  =>  ds + dz = -lambda
        q = np.zeros(m)
        q[:nl] = -laml
        for b in range(bn.size):
            kk = br[b]
            for j in range(bn[b]):
                kk += j
                q[kk] = -lam[bl[b] + j]
                kk += 1
        _, dsa, dza = _direction(Kl, Kc, st, L, sc, Gs, rx, bz, q, d, Ri, nl, bn, br, bm)
        alpha = _max_step(laml, dsa, dza, lam, nl, bn, br, bl, 1.0, 1e-3)  # for sigma only
        # Mehrotra's centring: sigma = (mu_aff / mu)^3, mu_aff the gap after the affine step
        # (with ds_a + dz_a = -lambda: (1 - a) lambda.lambda + a^2 ds_a.dz_a)
        ll = laml @ laml + lam @ lam
        sigma = min(1.0, max(0.0, 1.0 - alpha + alpha * alpha * (dsa @ dza) / ll)) ** 3
        # corrector: r_s = -lambda o lambda - ds_a o dz_a + sigma mu e, ds + dz = lambda \ r_s;
        # centring (center > 0) never aims below the central point's mu_t, and at it takes
        # the pure Newton step to it, r_s = mu_t e - lambda o lambda
        so = 1.0
        if center > 0.0 and sigma * mu <= mu_t:
            sigma, so = mu_t / mu, 0.0
        q[:nl] = (-laml * laml - so * dsa[:nl] * dza[:nl] + sigma * mu) / laml
        for b in range(bn.size):
            n, r0 = bn[b], br[b]
            la = lam[bl[b]:bl[b] + n]
            A, B = _mat(dsa, r0, n), _mat(dza, r0, n)
            P = mm(A, B)
            Q = np.empty((n, n))
            for i in range(n):
                for j in range(n):
                    rs = -0.5 * so * (P[i, j] + P[j, i])
                    if i == j:
                        rs += sigma * mu - la[i] * la[i]
                    Q[i, j] = 2.0 * rs / (la[i] + la[j])
            _svec(Q, q, r0)
        dx, ds, dz = _direction(Kl, Kc, st, L, sc, Gs, rx, bz, q, d, Ri, nl, bn, br, bm)
        alpha = min(1.0, 0.99 * _max_step(laml, ds, dz, lam, nl, bn, br, bl, 1.0 / 0.99,
                                          1e-7))
        if alpha < min_step:
            break
        # the slacks' step from the primal equation itself, Delta s = -r_z - G dx (it equals
        # W^T ds up to rounding, which grows with cond(R) near the optimum), so that the
        # primal residual shrinks by exactly 1 - alpha
        Gd = _mv(Gs, dx)
        x = x + alpha * dx
        s = s - alpha * (rz + Gd)
        z = z.copy()
        z[:nl] += alpha * dz[:nl] / d
        dzu = np.empty(m)
        for b in range(bn.size):
            n, r0 = bn[b], br[b]
            Rib = Ri[bm[b]:bm[b] + n * n].reshape((n, n))
            _congruence(Rib, dz, dzu, r0, n, True)
            for kk in range(r0, r0 + n * (n + 1) // 2):
                z[kk] += alpha * dzu[kk]
            # the scaling from the scaled points lambda + alpha ds, lambda + alpha dz
            Sh, Zh = _mat(ds, r0, n) * alpha, _mat(dz, r0, n) * alpha
            for i in range(n):
                Sh[i, i] += lam[bl[b] + i]
                Zh[i, i] += lam[bl[b] + i]
            Rt, Rit = np.empty((n, n)), np.empty((n, n))
            if not nt_scaling(Sh, Zh, Rt, Rit, lam[bl[b]:bl[b] + n]):
                return 2, k + 1, bx, bs, bz_, bgap, bres
            Rb = R[bm[b]:bm[b] + n * n].reshape((n, n))
            Rb[:, :] = mm(Rb, Rt)
            Rib[:, :] = mm(Rit, Rib)
    return 2, k, bx, bs, bz_, bgap, bres


@jit
def cold_start(c, G, h, nl, bn):
    """Section 7.2's starting point: ``x`` minimizes ``|G x - h|``, ``s = h - G x``, ``z`` the
    least-norm solution of ``G^T z + c = 0``, each shifted into the cone.

    Parameters
    ----------
    c, G, h
        The problem.
    nl, bn
        Orthant rows and block sizes.
    """
    br = blocks(nl, bn)[0]
    Q, Rq = np.linalg.qr(G)
    Qt = np.ascontiguousarray(Q.T)
    x = np.linalg.solve(Rq, Qt @ h)
    s = h - G @ x
    z = -Q @ np.linalg.solve(Rq.T, c)
    s = _add_identity(s, nl, bn, br, _interior_shift(s, nl, bn, br))
    z = _add_identity(z, nl, bn, br, _interior_shift(z, nl, bn, br))
    return x, s, z


@jit
def shifted(v, nl, bn, t):
    """``v + t e``: a warm start's interior shift.

    Parameters
    ----------
    v : ndarray
        A point in Clarabel's layout.
    nl, bn
        Orthant rows and block sizes.
    t : float
        The shift.
    """
    return _add_identity(v, nl, bn, blocks(nl, bn)[0], t)

#: Statuses of :meth:`InteriorPoint.solve`, by the compiled iteration's code.
IPM_STATUSES = ("solved", "infeasible", "stall", "paused")


@dataclass
class IPMResult:
    """Outcome of :meth:`InteriorPoint.solve`.

    Attributes
    ----------
    x : ndarray
        Primal solution (not solved: the last iterate at the step limit, the best where a
        step failed).
    z : ndarray
        Dual solution, the same point's: one multiplier per row of ``G`` (the orthant's,
        then each PSD block's scaled vector), of ``G x + s = h``.
    status : str
        ``"solved"``, ``"infeasible"`` or ``"stall"`` (:data:`IPM_STATUSES`).
    iterations : int
        Newton steps taken.
    gap : float
        Duality gap ``s^T z`` at the end.
    residual : float
        Largest relative primal or dual residual at the end.
    """

    x: np.ndarray
    z: np.ndarray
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
    warm_gap : float
        Where ``> 0``, a warm start is not the last solution but the last iterate of its
        solve whose gap was at least this many times the central point's at the stopping
        gap (``max(gap_abs, gap_rel |c^T x|)``; the solve's own start where none was),
        further inside the cone: it has room for the next problem's data. ``0``: the
        solution.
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
                 max_cond: float = np.inf, center: float = 0.0, warm_gap: float = 0.0,
                 _compile: bool = True):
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
        self.max_cond, self.center, self.warm_gap = max_cond, center, warm_gap
        #: The next warm start ``(x, s, z)`` when the last solve ended solved (its solution,
        #: or with ``warm_gap`` an iterate before it).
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
        run = self.begin(G, h, warm)
        return run if isinstance(run, IPMResult) else self.advance(run, self.max_iter)

    def begin(self, G: np.ndarray, h: np.ndarray, warm: bool = True) -> IPMRun | IPMResult:
        """A solve of :meth:`solve`'s arguments to carry out in parts (:meth:`advance`), or
        its result where it cannot start (``"stall"``: a rank-deficient ``G``).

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
                return IPMResult(np.zeros_like(self.c), np.zeros(self.m), "stall", 0, np.inf,
                                 np.inf)
        return IPMRun(G, h, *self._sparsity(G), x.copy(), s, z, x.copy(), s.copy(), z.copy())

    def advance(self, run: IPMRun, iterations: int) -> IPMResult | None:
        """At most ``iterations`` more steps of ``run`` (:meth:`begin`): its result where it
        ended (solved, infeasible, or ``"stall"`` at :attr:`max_iter` steps in all, with the
        last point, or at a failed step, with the best), else ``None``, the run's point
        advanced. Stopped on the central path
        (``center > 0``), the solution does not depend on how the steps were divided.

        Parameters
        ----------
        run : IPMRun
            The solve in progress.
        iterations : int
            The most steps now.
        """
        n = max(0, min(int(iterations), self.max_iter - run.iterations))
        code, k, x, s, z, gap, res = iterate(
            self.c, run.G, run.h, self.nl, self.sizes, run.st, run.Gs, run.x, run.s, run.z,
            self.feas_tol, self.dual_tol, self.gap_rel, self.gap_abs, n, self.min_step,
            self.max_cond, self.center, self.warm_gap, run.mx, run.ms, run.mz)
        run.iterations += int(k)
        if code == 3 and run.iterations < self.max_iter:
            run.x, run.s, run.z = x, s, z
            return None
        status = "stall" if code == 3 else IPM_STATUSES[code]
        start = (run.mx, run.ms, run.mz) if self.warm_gap > 0.0 else (x, s, z)
        self.warm = start if status == "solved" else None
        return IPMResult(x, z, status, run.iterations, float(gap), float(res))


@dataclass
class IPMRun:
    """A solve in progress (:meth:`InteriorPoint.begin`).

    Attributes
    ----------
    G, h : ndarray
        Its data.
    st, Gs : tuple
        ``G``'s structure (:func:`structure`, :func:`csr`).
    x, s, z : ndarray
        Its point.
    mx, ms, mz : ndarray
        The next solve's warm start (:class:`InteriorPoint`'s ``warm_gap``).
    iterations : int
        The steps taken.
    """

    G: np.ndarray
    h: np.ndarray
    st: tuple
    Gs: tuple
    x: np.ndarray
    s: np.ndarray
    z: np.ndarray
    mx: np.ndarray
    ms: np.ndarray
    mz: np.ndarray
    iterations: int = 0


#: Centrality at which the online ipm stops: the point on the central path whose gap is
#: ``gap_rel`` of gamma, to this relative accuracy (a unique point, where the optimum's face
#: leaves the gain free; :class:`InteriorPoint`'s ``center``).
CENTRALITY = 1e-6
#: The online ipm's warm start: the last iterate of the previous solve with at least this
#: many times the final gap, shifted by :data:`WARM_SHIFT` (:class:`InteriorPoint`'s
#: ``warm_gap`` and ``shift``). From the previous solution shifted by 1e-2 instead, the first
#: three or four steps of a solve are blocked (step lengths of 0.00-0.03: the solution's
#: small eigenvalues leave no room for the next state's data); on the paper scenario's
#: trajectory the iterations go from a mean 16.5 to 13.0 (parameter-dependent) and 13.6 to
#: 12.3 (common), the gains the same to 2e-9. (1e3 gave 12.6 there, but one of the hybrid's
#: warm full solves, from several samples back, stalled at its first step on one CPU and not
#: on another.)
WARM_GAP = 1e4
WARM_SHIFT = 1e-3


class InteriorPointSolver:
    r"""The MPC's online solver (``solve(values, warm) -> Candidate``, as
    :class:`~orftpc_cosim.compiled.ClarabelSolver`): :class:`InteriorPoint` on the program's
    compiled data, stopped on the central path at ``CENTRALITY``; numba compiles it when it
    is built.

    The data at parameter values ``p`` are ``G = A_0 + sum_k p_k Delta A_k`` and
    ``h = b_0 + B_p p`` (:mod:`~orftpc_cosim.compiled`): ``A_0`` dense once, then per sample a
    copy with the few entries of each ``Delta A_k`` added.

    Parameters
    ----------
    compiled : CompiledProblem
        The program's conic data: nonnegative and PSD cones only.
    layout : Layout
        Where its variables lie (:class:`~orftpc_cosim.control.lmi.Layout`).
    options : dict, optional
        Keyword arguments of :class:`InteriorPoint`.

    Raises
    ------
    SettingError
        For a program with other cones.
    """

    def __init__(self, compiled: CompiledProblem, layout: Layout, options: dict | None = None):
        d = compiled.dims
        if d.zero or d.soc or d.exp or d.p3d:
            raise SettingError("solver 'ipm' handles nonnegative and PSD cones only; "
                               f"this problem has {d}")
        self.compiled, self.layout = compiled, layout
        self.ipm = InteriorPoint(compiled.c, d.nonneg, d.psd,
                                 **{"center": CENTRALITY, "warm_gap": WARM_GAP,
                                    "shift": WARM_SHIFT, **(options or {})})
        self._dense: tuple | None = None  # A_0 dense and each Delta A_k's (k, entries, values)
        self._data: tuple | None = None  # the last values and their (G, h)

    def __getstate__(self) -> dict:
        """Pickled without the dense data (rebuilt at the next solve)."""
        return {**self.__dict__, "_dense": None, "_data": None}

    @property
    def can_warm(self) -> bool:
        """Whether the last solve left a point to start from."""
        return self.ipm.warm is not None

    def data(self, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``G`` (dense, C-ordered) and ``h`` at the parameter values (class docstring).

        Parameters
        ----------
        values : ndarray
            The program's parameter values, concatenated.
        """
        cp = self.compiled
        if self._dense is None:
            ncols = cp.A0.shape[1]
            deltas = [(k, coo.row * ncols + coo.col, coo.data)
                      for k, coo in ((k, dA.tocoo()) for k, dA in cp.dA)]
            self._dense = (np.ascontiguousarray(cp.A0.toarray()), deltas)
        A0, deltas = self._dense
        G = A0.copy()
        flat = G.reshape(-1)
        for k, idx, v in deltas:
            flat[idx] += values[k] * v
        return G, cp.b0 + cp.Bp @ values

    def solve(self, values: np.ndarray, warm: bool | None = True) -> Candidate:
        """Solve at the parameter values, from the last solution when ``warm`` and there is
        one.

        Parameters
        ----------
        values : ndarray
            The program's parameter values, concatenated.
        warm : bool
            Start from the last solution.
        """
        t0 = time.perf_counter()
        r = self.ipm.solve(*self._at(values), warm=bool(warm))
        return self.layout.candidate(r.x, r.status, time.perf_counter() - t0, r.iterations,
                                     "ipm" if warm else "ipm-cold")

    def _at(self, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``G`` and ``h`` at the parameter values, kept for the next call with the same."""
        if self._data is None or not np.array_equal(self._data[0], values):
            self._data = (np.array(values), *self.data(values))
        return self._data[1], self._data[2]

    def begin(self, values: np.ndarray, warm: bool = True) -> tuple:
        """:meth:`solve` to carry out in parts (:meth:`advance`): the run.

        Parameters
        ----------
        values : ndarray
            The program's parameter values, concatenated.
        warm : bool
            Start from the last solution.
        """
        t0 = time.perf_counter()
        run = self.ipm.begin(*self._at(values), warm=bool(warm))
        return run, bool(warm), time.perf_counter() - t0

    def advance(self, job: tuple, iterations: int) -> tuple[Candidate | None, tuple]:
        """At most ``iterations`` more steps of ``job`` (:meth:`begin`): the candidate where
        the solve ended, else ``None``; and the job.

        Parameters
        ----------
        job : tuple
            From :meth:`begin` or the last :meth:`advance`.
        iterations : int
            The most steps now.
        """
        t0 = time.perf_counter()
        run, warm, spent = job
        r = run if isinstance(run, IPMResult) else self.ipm.advance(run, iterations)
        spent += time.perf_counter() - t0
        if r is None:
            return None, (run, warm, spent)
        return self.layout.candidate(r.x, r.status, spent, r.iterations,
                                     "ipm" if warm else "ipm-cold"), (r, warm, spent)
