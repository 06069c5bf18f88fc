"""The compiled small-matrix kernels of orftpc_cosim.control.ipm_kernels against numpy and
LAPACK, and the closed-form identities of the Nesterov-Todd scaling."""

import numpy as np
import pytest

from orftpc_cosim.control import ipm_kernels as k


def spd(rng, n, cond=1e3):
    Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    return Q @ np.diag(np.geomspace(1.0, 1.0 / cond, n)) @ Q.T


@pytest.mark.parametrize("n", [1, 2, 5, 13])
def test_cholesky_inverse_and_solve_match_numpy(n):
    rng = np.random.default_rng(n)
    A = spd(rng, n)
    L = np.empty((n, n))
    assert k.cholesky(A, L)
    np.testing.assert_allclose(L, np.linalg.cholesky(A), rtol=1e-10, atol=1e-13)
    Li = np.empty((n, n))
    k.lower_inverse(L, Li)
    np.testing.assert_allclose(Li @ L, np.eye(n), atol=1e-10)
    b, out = rng.normal(size=n), np.empty(n)
    k.cho_solve(L, b, out)
    np.testing.assert_allclose(out, np.linalg.solve(A, b), rtol=1e-8)


@pytest.mark.parametrize("A", [np.diag([1.0, -1e-3]), np.array([[1.0, 2.0], [2.0, 1.0]]),
                               np.full((2, 2), np.nan), np.zeros((3, 3))])
def test_cholesky_refuses_what_is_not_positive_definite(A):
    assert not k.cholesky(A, np.empty_like(A))


@pytest.mark.parametrize("n", [1, 3, 13])
def test_small_products_match_numpy(n):
    rng = np.random.default_rng(10 + n)
    A, B = rng.normal(size=(n, n)), rng.normal(size=(n, n))
    np.testing.assert_allclose(k.mm(A, B), A @ B, atol=1e-12)
    np.testing.assert_allclose(k.mtm(A, B), A.T @ B, atol=1e-12)
    np.testing.assert_allclose(k.mmt(A, B), A @ B.T, atol=1e-12)


@pytest.mark.parametrize("n", [1, 5, 13])
def test_nt_scaling_satisfies_its_defining_identities(n):
    """R^T Z R = R^-1 S R^-T = diag(lambda), R R^-1 = I, and lambda^2 are the eigenvalues of
    S Z (Vandenberghe 2010, eq. (4.2): lambda are the singular values of L_z^T L_s)."""
    rng = np.random.default_rng(20 + n)
    S, Z = spd(rng, n), spd(rng, n, cond=1e2)
    R, Ri, lam = np.empty((n, n)), np.empty((n, n)), np.empty(n)
    assert k.nt_scaling(S, Z, R, Ri, lam)
    np.testing.assert_allclose(R @ Ri, np.eye(n), atol=1e-9)
    np.testing.assert_allclose(R.T @ Z @ R, np.diag(lam), atol=1e-9 * lam.max())
    np.testing.assert_allclose(Ri @ S @ Ri.T, np.diag(lam), atol=1e-9 * lam.max())
    np.testing.assert_allclose(np.sort(lam ** 2), np.sort(np.linalg.eigvals(S @ Z).real),
                               rtol=1e-8)


def test_nt_scaling_refuses_a_point_outside_the_cone():
    S = np.diag([1.0, -1.0])
    assert not k.nt_scaling(S, np.eye(2), np.empty((2, 2)), np.empty((2, 2)), np.empty(2))
    assert not k.nt_scaling(np.eye(2), S, np.empty((2, 2)), np.empty((2, 2)), np.empty(2))


@pytest.mark.parametrize("n", [1, 2, 5, 13])
@pytest.mark.parametrize("seed", range(3))
def test_the_smallest_eigenvalue_below_a_threshold_matches_lapack(n, seed):
    rng = np.random.default_rng(100 * n + seed)
    B = rng.normal(size=(n, n))
    A = B + B.T
    low = np.linalg.eigvalsh(A)[0]
    got = k.min_eigenvalue_below(A.copy(), low + 0.5, 1e-12)
    assert got == pytest.approx(low, rel=1e-10, abs=1e-12)
    # none below the threshold: the threshold itself
    assert k.min_eigenvalue_below(A.copy(), low - 0.5, 1e-12) == low - 0.5


def test_the_smallest_eigenvalue_of_matrices_householder_leaves_alone():
    """A diagonal matrix (every reflection is the identity) and a tridiagonal one."""
    D = np.diag([3.0, -2.0, 5.0, -7.0])
    assert k.min_eigenvalue_below(D.copy(), 0.0, 1e-12) == pytest.approx(-7.0, rel=1e-11)
    T = np.diag([2.0] * 6) + np.diag([-1.0] * 5, 1) + np.diag([-1.0] * 5, -1)
    exact = 2.0 - 2.0 * np.cos(np.pi / 7)  # the discrete Laplacian's smallest eigenvalue
    assert k.min_eigenvalue_below(T.copy(), 1.0, 1e-13) == pytest.approx(exact, rel=1e-11)


def test_the_modified_cholesky_factor_drops_only_vanishing_pivots():
    """On a positive definite matrix it is Cholesky's factor; on a singular one (a column
    that is a combination of the others, as rounding makes the normal equations near the
    optimum) the vanishing pivot is replaced, and the solve still satisfies the equations
    that are consistent: A x = b for b in A's range."""
    rng = np.random.default_rng(5)
    A = spd(rng, 6)
    L = np.empty((6, 6))
    lo, hi = k.modified_cholesky(A, L, 1e-20)
    np.testing.assert_allclose(L, np.linalg.cholesky(A), rtol=1e-10, atol=1e-13)
    assert lo == pytest.approx(np.min(np.diag(L))) and hi == pytest.approx(np.max(np.diag(L)))
    V = rng.normal(size=(6, 4))
    V = np.column_stack([V[:, :2], V[:, 0] + V[:, 1], V[:, 2:]])  # column 2 dependent
    S = V.T @ V  # 5 x 5, rank 4
    L = np.empty((5, 5))
    k.modified_cholesky(S, L, 1e-12)
    assert L[2, 2] == 1e64 and np.all(np.diag(L)[[0, 1, 3, 4]] < 1e3)
    b, x = S @ rng.normal(size=5), np.empty(5)
    k.cho_solve(L, b, x)
    np.testing.assert_allclose(S @ x, b, atol=1e-8 * np.abs(b).max())
