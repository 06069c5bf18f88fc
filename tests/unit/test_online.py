"""RobustMPC (method.md 5.2) against independent computations, and its bad-input errors."""

import cvxpy as cp
import numpy as np
import pytest
from scipy.linalg import solve_discrete_are

from orftpc_cosim.control.online import RobustMPC
from orftpc_cosim.errors import DimensionError, SettingError


def test_single_vertex_without_active_constraint_gives_the_lqr_gain():
    """One vertex, common Lyapunov, umax large: the LMI optimum is the LQR, F = -K and
    gamma = x' P x with P from the discrete Riccati equation (derived independently)."""
    A = np.array([[1.0, 0.1], [0.0, 1.0]])
    B = np.array([[0.005], [0.1]])
    Q, R = np.eye(2), np.array([[0.1]])
    P = solve_discrete_are(A, B, Q, R)
    K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    x = np.array([0.3, -0.2])
    for lyap in ("common", "parameter-dependent"):
        sol = RobustMPC([(A, B)], Q, R, umax=1e4, lyapunov=lyap, strict=1e-6).solve(x)
        assert sol.status == "optimal" and sol.certified
        assert sol.gamma == pytest.approx(x @ P @ x, rel=1e-4)
        np.testing.assert_allclose(sol.F, -K, rtol=1e-3, atol=1e-5)


@pytest.mark.parametrize("solver", ["clarabel", "ipm"])
def test_a_performance_output_adds_its_square_to_the_cost_cross_term_included(solver):
    """With a performance output ``z_p = C_p x + D_p u`` (a body acceleration couples state and
    input), one vertex and umax large: the LMI optimum is the LQR of the stage cost ``x'Qx +
    u'Ru + |C_p x + D_p u|^2``, whose Riccati equation has the cross term ``N = C_p' D_p``
    (scipy's ``solve_discrete_are(..., s=N)``, derived independently); F = -K, gamma = x'Px."""
    A = np.array([[1.0, 0.1], [-0.2, 0.95]])
    B = np.array([[0.0], [0.1]])
    Q, R = 0.5 * np.eye(2), np.array([[0.2]])
    Cp, Dp = np.array([[0.3, -1.0]]), np.array([[0.8]])
    P = solve_discrete_are(A, B, Q + Cp.T @ Cp, R + Dp.T @ Dp, s=Cp.T @ Dp)
    K = np.linalg.solve(R + Dp.T @ Dp + B.T @ P @ B, B.T @ P @ A + Dp.T @ Cp)
    x = np.array([0.3, -0.2])
    for lyap in ("common", "parameter-dependent"):
        sol = RobustMPC([(A, B)], Q, R, umax=1e4, lyapunov=lyap, strict=1e-6, solver=solver,
                        performance=[(Cp, Dp)]).solve(x)
        assert sol.status == "optimal" and sol.certified
        assert sol.gamma == pytest.approx(x @ P @ x, rel=1e-4)
        np.testing.assert_allclose(sol.F, -K, rtol=1e-3, atol=1e-5)
    # without the cross term the gain is another one: the row is not a mere Q + C_p'C_p
    P0 = solve_discrete_are(A, B, Q + Cp.T @ Cp, R + Dp.T @ Dp)
    K0 = np.linalg.solve(R + Dp.T @ Dp + B.T @ P0 @ B, B.T @ P0 @ A)
    assert np.max(np.abs(K0 - K)) > 0.1


@pytest.mark.parametrize("size", [1e-3, 1.0, 30.0])
def test_solution_is_exact_at_every_state_size(size):
    """The unit-state rescaling of RobustMPC.design is exact: with the input bound inactive the
    optimum is the LQR cost x' P x (Riccati, independent) at tiny and large states alike."""
    A = np.array([[1.0, 0.1], [0.0, 1.0]])
    B = np.array([[0.005], [0.1]])
    Q, R = np.eye(2), np.array([[0.1]])
    P = solve_discrete_are(A, B, Q, R)
    K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    x = size * np.array([0.3, -0.2])
    mpc = RobustMPC([(A, B)], Q, R, umax=1e4, lyapunov="common", min_norm=1e-6, strict=1e-6)
    sol = mpc.solve(x)
    assert sol.certified
    assert sol.gamma == pytest.approx(x @ P @ x, rel=1e-4)
    np.testing.assert_allclose(sol.F, -K, rtol=1e-3, atol=1e-5)
    assert mpc.design(x).gamma == pytest.approx(x @ P @ x, rel=1e-4)
    # the default tightening (strict = 1e-4) is conservative, and costs little
    tight = RobustMPC([(A, B)], Q, R, umax=1e4, lyapunov="common", min_norm=1e-6).solve(x)
    assert x @ P @ x * (1 - 1e-6) <= tight.gamma <= x @ P @ x * 1.005


KOTHARE = [(np.array([[1, 0.1], [0, 1 - 0.1 * k]]), np.array([[0.0], [0.0787]]))
           for k in (0.1, 10.0)]


def test_kothare_polytopic_example_respects_bound_and_decreases_cost():
    """Kothare et al. (1996) example 1: A = [[1, 0.1], [0, 1 - 0.1 K]], K in [0.1, 10],
    B = [0, 0.0787]', umax = 1. Closed loop under the worst vertex: |u| <= 1 always and the
    certified cost bound gamma never increases (the Lyapunov argument)."""
    verts = [(np.array([[1, 0.1], [0, 1 - 0.1 * k]]), np.array([[0.0], [0.0787]]))
             for k in (0.1, 10.0)]
    for lyap in ("common", "parameter-dependent"):
        mpc = RobustMPC(verts, np.eye(2), np.array([[2e-5]]), umax=1.0, lyapunov=lyap)
        x = np.array([0.05, 0.0])
        gammas = []
        rng = np.random.default_rng(1)
        for _ in range(40):
            sol = mpc.solve(x)
            assert abs(sol.u[0]) <= 1.0 + 1e-9
            assert sol.certified == (sol.status in ("optimal", "inaccurate"))
            if sol.status == "optimal":
                gammas.append(sol.gamma)
            lam = rng.uniform()
            A = lam * verts[0][0] + (1 - lam) * verts[1][0]
            x = A @ x + verts[0][1] @ sol.u
        assert len(gammas) > 10
        assert all(g2 <= g1 * (1 + 1e-4) for g1, g2 in zip(gammas, gammas[1:]))
        assert np.linalg.norm(x) < 0.05


@pytest.mark.parametrize("lyap", ["common", "parameter-dependent"])
def test_disturbance_row_certifies_the_dissipation_inequality(lyap):
    """With the mu_d row, V = gamma x' M(theta)^-1 x satisfies, for every vertex pair, x and w:
    V+(x+) - V(x) <= -(x' Q x + u' R u) + gamma mu_d |w|^2 with x+ = (A + B F) x + D w
    (Schur complement of the LMI); checked on random samples, and gamma is no smaller than
    without the row. The state is small (s = 0.05), so the D / s rescaling is exercised."""
    mu = 0.5
    verts = [(A, B, np.array([[0.0], [0.1]])) for A, B in KOTHARE]
    Q, R = np.eye(2), np.array([[2e-5]])
    x = np.array([0.05, 0.0])
    sol = RobustMPC(verts, Q, R, 1.0, lyapunov=lyap, disturbance_weight=mu,
                    strict=1e-6).design(x)
    plain = RobustMPC(verts, Q, R, 1.0, lyapunov=lyap, strict=1e-6).design(x)
    assert sol.gamma >= plain.gamma * (1 - 1e-6)
    if lyap == "common":  # the same LMI built plainly at x itself (no rescaling) agrees
        g, X, Y = cp.Variable(), cp.Variable((2, 2), symmetric=True), cp.Variable((1, 2))
        cons = [cp.bmat([[np.ones((1, 1)), x[None, :]], [x[:, None], X]]) >> 0,
                cp.bmat([[np.ones((1, 1)), Y], [Y.T, X]]) >> 0]
        for A, B, D in verts:
            z = np.zeros
            blk = cp.bmat([[X, z((2, 1)), (A @ X + B @ Y).T, X, (np.sqrt(R) @ Y).T],
                           [z((1, 2)), mu * np.eye(1), D.T, z((1, 2)), z((1, 1))],
                           [A @ X + B @ Y, D, X, z((2, 2)), z((2, 1))],
                           [X, z((2, 1)), z((2, 2)), g * np.eye(2), z((2, 1))],
                           [np.sqrt(R) @ Y, z((1, 1)), z((1, 2)), z((1, 2)), g * np.eye(1)]])
            cons.append(0.5 * (blk + blk.T) >> 0)
        cp.Problem(cp.Minimize(g), cons).solve(solver=cp.CLARABEL)
        assert sol.gamma == pytest.approx(g.value, rel=1e-3)
    M = sol.M * 2 if lyap == "common" else sol.M
    P = [sol.gamma * np.linalg.inv(m) for m in M]
    rng = np.random.default_rng(3)
    xs, ws = rng.standard_normal((2, 500)), rng.standard_normal((1, 500))
    for r, (A, B, D) in enumerate(verts):
        xp = (A + B @ sol.F) @ xs + D @ ws
        stage = np.sum(xs * ((Q + sol.F.T @ R @ sol.F) @ xs), axis=0)
        for j in range(2):
            dV = np.sum(xp * (P[j] @ xp), axis=0) - np.sum(xs * (P[r] @ xs), axis=0)
            slack = -stage + sol.gamma * mu * np.sum(ws ** 2, axis=0) - dV
            assert np.min(slack) >= -1e-6 * sol.gamma


def test_parameter_dependent_is_no_worse_than_common():
    verts = [(np.array([[1, 0.1], [0, 1 - 0.1 * k]]), np.array([[0.0], [0.0787]]))
             for k in (0.1, 10.0)]
    x = np.array([0.05, 0.01])
    g = {ly: RobustMPC(verts, np.eye(2), np.array([[2e-5]]), 1.0, lyapunov=ly).solve(x).gamma
         for ly in ("common", "parameter-dependent")}
    assert g["parameter-dependent"] <= g["common"] * (1 + 1e-5)


def test_fast_and_naive_paths_agree():
    verts = [(np.array([[1, 0.1], [0, 1 - 0.1 * k]]), np.array([[0.0], [0.0787]]))
             for k in (0.1, 10.0)]
    x = np.array([0.05, 0.01])
    a = RobustMPC(verts, np.eye(2), np.array([[2e-5]]), 1.0, fast=True).solve(x)
    b = RobustMPC(verts, np.eye(2), np.array([[2e-5]]), 1.0, fast=False).solve(x)
    assert a.gamma == pytest.approx(b.gamma, rel=1e-5)
    np.testing.assert_allclose(a.F, b.F, rtol=1e-3)


def test_zero_state_is_skipped_and_keeps_the_last_gain():
    A, B = np.array([[1.0, 0.1], [0.0, 1.0]]), np.array([[0.0], [0.1]])
    mpc = RobustMPC([(A, B)], np.eye(2), np.eye(1), 10.0)
    first = mpc.solve(np.array([1.0, 0.0]))
    second = mpc.solve(np.zeros(2))
    assert second.status == "skipped"
    np.testing.assert_array_equal(second.F, first.F)
    assert mpc.counts == {"optimal": 1, "skipped": 1, "inaccurate": 0, "infeasible": 0,
                          "outside": 0, "stall": 0, "uncertified": 0}


@pytest.mark.parametrize("args, match, error", [
    (dict(vertices=[]), "vertices is empty", DimensionError),
    (dict(vertices=[(np.ones((2, 3)), np.ones((2, 1)))]), "not square", DimensionError),
    (dict(vertices=[(np.eye(2), np.ones((3, 1)))]), "wrong number of rows", DimensionError),
    (dict(umax=0.0), "umax must be > 0", SettingError),
    (dict(Q=-np.eye(2)), "Q is not symmetric positive semidefinite", SettingError),
    (dict(R=np.zeros((1, 1))), "R is not symmetric positive definite", SettingError),
    (dict(lyapunov="magic"), "lyapunov 'magic' is unknown", SettingError),
    (dict(strict=1.5), "strict", SettingError),
])
def test_bad_input_names_the_argument(args, match, error):
    """Wrong shapes are DimensionErrors, wrong values SettingErrors (both ValueErrors)."""
    kw = dict(vertices=[(np.eye(2), np.ones((2, 1)))], Q=np.eye(2), R=np.eye(1), umax=1.0)
    kw.update(args)
    with pytest.raises(error, match=match):
        RobustMPC(**kw)


@pytest.mark.parametrize("lyapunov, gamma", [("common", 9.7163e-3),
                                             ("parameter-dependent", 9.6342e-3)])
def test_kothare_1996_example_1_exactly(lyapunov, gamma):
    """Kothare, Balakrishnan, Morari (1996), Example 1: the angular positioning system,
    alpha in [0.1, 10], Q = diag(1, 0), R = 2e-5, umax = 2, x0 = [0.05, 0], no tightening:
    gamma = 9.7163e-3 with a common Lyapunov matrix (the paper's value), 9.6342e-3 with
    Mao's parameter-dependent one."""
    verts = [(np.array([[1, 0.1], [0, 1 - 0.1 * a]]), np.array([[0.0], [0.0787]]))
             for a in (0.1, 10.0)]
    # no tightening beyond 1e-7, the least with which the solution passes the (absolute)
    # certificate at Clarabel's default tolerances
    mpc = RobustMPC(verts, np.diag([1.0, 0.0]), np.array([[2e-5]]), 2.0, lyapunov=lyapunov,
                    strict=1e-7)
    assert mpc.design(np.array([0.05, 0.0])).gamma == pytest.approx(gamma, rel=1e-5)
