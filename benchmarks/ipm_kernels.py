"""Per-call time of the interior-point method's compiled kernels
(``orftpc_cosim.control.ipm``) against the alternatives, on the MPC's block sizes
(5 and 13), side by side in one run: LAPACK (or BLAS) called from compiled code (numba's
``np.linalg``, ``@``) and numpy called from Python (what the uncompiled method paid per
block).

Prints microseconds per call (the best of three runs of many calls) and the ratios.

Run: ``python benchmarks/ipm_kernels.py``.
"""

import time

import numba
import numpy as np

from orftpc_cosim.control import ipm as k

REPS = 2000


@numba.njit(cache=True)
def _loop_min_eig(A, t, reps):
    acc = 0.0
    for _ in range(reps):
        acc += k.min_eigenvalue_below(A.copy(), t, 1e-7)
    return acc


@numba.njit(cache=True)
def _loop_lapack_eig(A, reps):
    acc = 0.0
    for _ in range(reps):
        acc += np.linalg.eigvalsh(A)[0]
    return acc


@numba.njit(cache=True)
def _loop_nt(S, Z, reps):
    n = S.shape[0]
    R, Ri, lam = np.empty((n, n)), np.empty((n, n)), np.empty(n)
    for _ in range(reps):
        k.nt_scaling(S, Z, R, Ri, lam)
    return lam[0]


@numba.njit(cache=True)
def _loop_lapack_nt(S, Z, reps):
    """The same scaling with LAPACK's Cholesky and SVD (the uncompiled method's recipe)."""
    acc = 0.0
    for _ in range(reps):
        Ls, Lz = np.linalg.cholesky(S), np.linalg.cholesky(Z)
        U, lam, Vt = np.linalg.svd(Lz.T @ Ls)
        acc += lam[0] + U[0, 0] + Vt[0, 0]
    return acc


@numba.njit(cache=True)
def _loop_chol(A, reps):
    L = np.empty_like(A)
    for _ in range(reps):
        k.cholesky(A, L)
    return L[0, 0]


@numba.njit(cache=True)
def _loop_lapack_chol(A, reps):
    acc = 0.0
    for _ in range(reps):
        acc += np.linalg.cholesky(A)[0, 0]
    return acc


@numba.njit(cache=True)
def _loop_mm(A, reps):
    acc = 0.0
    for _ in range(reps):
        acc += k.mm_loops(A, A)[0, 0]
    return acc


@numba.njit(cache=True)
def _loop_blas_mm(A, reps):
    acc = 0.0
    for _ in range(reps):
        acc += (A @ A)[0, 0]
    return acc


def numpy_nt(S, Z):
    Ls, Lz = np.linalg.cholesky(S), np.linalg.cholesky(Z)
    return np.linalg.svd(Lz.T @ Ls)


def per_call(f, *args) -> float:
    """Microseconds per call: compiled loops take the count, Python callables are looped."""
    best = np.inf
    for _ in range(3):
        t = time.perf_counter()
        if isinstance(f, numba.core.registry.CPUDispatcher):
            f(*args, REPS)
        else:
            for _ in range(REPS):
                f(*args)
        best = min(best, (time.perf_counter() - t) / REPS)
    return best * 1e6


def main() -> None:
    rng = np.random.default_rng(0)
    print(f"{'kernel':<34}{'n':>3}{'compiled':>10}{'LAPACK':>9}{'numpy':>9}"
          f"{'LAPACK/compiled':>17}{'numpy/compiled':>16}")
    for n in (5, 13):
        B = rng.normal(size=(n, n))
        S = B @ B.T + n * np.eye(n)
        C = rng.normal(size=(n, n))
        Z = C @ C.T + n * np.eye(n)
        M = B + B.T
        low = float(np.linalg.eigvalsh(M)[0])
        for f in (_loop_min_eig, _loop_lapack_eig, _loop_nt, _loop_lapack_nt, _loop_chol,
                  _loop_lapack_chol, _loop_mm, _loop_blas_mm):  # compile outside the timing
            f(*((M, low + 1.0) if f is _loop_min_eig else (S, Z) if "nt" in f.__name__
                else (S,) if "chol" in f.__name__ else (M,)), 1)
        rows = [
            ("smallest eigenvalue (step length)", per_call(_loop_min_eig, M, low + 1.0),
             per_call(_loop_lapack_eig, M), per_call(np.linalg.eigvalsh, M)),
            ("Nesterov-Todd scaling", per_call(_loop_nt, S, Z), per_call(_loop_lapack_nt, S, Z),
             per_call(numpy_nt, S, Z)),
            ("Cholesky factor", per_call(_loop_chol, S), per_call(_loop_lapack_chol, S),
             per_call(np.linalg.cholesky, S)),
            ("product A @ A (loops; BLAS)", per_call(_loop_mm, M), per_call(_loop_blas_mm, M),
             per_call(np.dot, M, M)),
        ]
        for name, comp, lapack, npy in rows:
            print(f"{name:<34}{n:>3}{comp:10.2f}{lapack:9.2f}{npy:9.2f}{lapack / comp:17.2f}"
                  f"{npy / comp:16.2f}")
    print("microseconds per call; the uncompiled method called numpy once per block size per "
          "step, batched over the blocks of that size; products run in loops below "
          f"{k.BLAS_FROM} rows, in BLAS from there")


if __name__ == "__main__":
    main()
