r"""Compiled small-matrix kernels of the interior-point method (:mod:`.ipm`): a Cholesky
factor, a triangular inverse, the Nesterov-Todd scaling of one block and the step-length
eigenvalue, written for the 5x5 and 13x13 blocks of the MPC's LMIs, where LAPACK's per-call
cost exceeds the arithmetic (``benchmarks/ipm_kernels.py`` measures them side by side).

Every kernel works in place on preallocated arrays and reports failure by its return value
(compiled code raises no exception worth catching in a control loop).
"""

from __future__ import annotations

import numba
import numpy as np

#: Compiled once per machine and cached beside the sources (or in numba's user cache).
jit = numba.njit(cache=True, error_model="numpy", nogil=True, fastmath={"reassoc", "contract"})


#: Below this size a product runs in loops, above it in BLAS (whose small-matrix kernels
#: win from about 8, ``benchmarks/ipm_kernels.py``).
BLAS_FROM = 8


@jit
def mm(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``A @ B`` for small matrices."""
    n, p = A.shape
    if n >= BLAS_FROM:
        return A @ B
    out = np.zeros((n, B.shape[1]))
    for i in range(n):
        for k in range(p):
            a = A[i, k]
            for j in range(B.shape[1]):
                out[i, j] += a * B[k, j]
    return out


@jit
def mtm(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``A^T @ B`` for small matrices."""
    p, n = A.shape
    if n >= BLAS_FROM:
        return A.T @ B
    out = np.zeros((n, B.shape[1]))
    for k in range(p):
        for i in range(n):
            a = A[k, i]
            for j in range(B.shape[1]):
                out[i, j] += a * B[k, j]
    return out


@jit
def mmt(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``A @ B^T`` for small matrices."""
    if A.shape[0] >= BLAS_FROM:
        return A @ B.T
    return mm(A, B.T.copy())


@jit
def cholesky(A: np.ndarray, L: np.ndarray) -> bool:
    """``L`` lower triangular with ``L L^T = A``; ``False`` when ``A`` is not positive
    definite (a pivot ``<= 0`` or not finite)."""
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
    smallest and largest kept pivot (``(inf, 0)`` when none is kept)."""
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
    """``Li = L^{-1}`` for a lower triangular ``L`` with a nonzero diagonal."""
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
    """``out = (L L^T)^{-1} b``."""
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
    only the one eigenvalue the step length needs)."""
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
