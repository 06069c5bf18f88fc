"""OfflineRobustMPC (method.md 5.3, Wan & Kothare 2003) against independent computations."""

import numpy as np
import pytest
from scipy.linalg import solve_discrete_are, sqrtm

from orftpc_cosim.control.offline import OfflineRobustMPC, geometric_states
from orftpc_cosim.control.online import RobustMPC
from orftpc_cosim.control.settings import ORFTPCSettings
from orftpc_cosim.errors import DimensionError, InfeasibleLMIError, SettingError

#: Kothare et al. (1996) example 1: A = [[1, 0.1], [0, 1 - 0.1 K]], K in [0.1, 10].
VERTS = [(np.array([[1, 0.1], [0, 1 - 0.1 * k]]), np.array([[0.0], [0.0787]]))
         for k in (0.1, 10.0)]
Q, R = np.eye(2), np.array([[2e-5]])
X1 = np.array([0.05, 0.0])


@pytest.fixture(scope="module")
def kothare():
    return OfflineRobustMPC(VERTS, Q, R, 1.0, geometric_states(X1, 12, 0.7))


def test_one_level_without_active_constraint_is_the_lqr_gain():
    """One vertex, umax large: the level's gain is the LQR gain -K of the discrete Riccati
    equation and its cost bound x' P x (derived independently)."""
    A = np.array([[1.0, 0.1], [0.0, 1.0]])
    B = np.array([[0.005], [0.1]])
    Rl = np.array([[0.1]])
    P = solve_discrete_are(A, B, np.eye(2), Rl)
    K = np.linalg.solve(Rl + B.T @ P @ B, B.T @ P @ A)
    x = np.array([0.3, -0.2])
    off = OfflineRobustMPC([(A, B)], np.eye(2), Rl, 1e4, [x], strict=1e-6)
    sol = off.solve(x)
    assert sol.status == "optimal" and sol.certified
    np.testing.assert_allclose(sol.F, -K, rtol=1e-3, atol=1e-5)
    assert sol.gamma == pytest.approx(x @ P @ x, rel=1e-3)


def test_first_level_is_the_online_solution(kothare):
    online = RobustMPC(VERTS, Q, R, 1.0, lyapunov="common", strict=kothare.strict).solve(X1)
    assert kothare.levels[0].gamma == pytest.approx(online.gamma, rel=1e-3)


def test_levels_are_nested_and_contain_their_states(kothare):
    states = geometric_states(X1, 12, 0.7)
    assert len(kothare.levels) == 12 and kothare.truncated is None
    for i, lev in enumerate(kothare.levels):
        (M,) = lev.M
        # x_i lies on the boundary of E_i, to the solver's accuracy
        assert states[i] @ np.linalg.solve(M, states[i]) <= 1 + 1e-5
        assert kothare.level_of(states[i] * (1 - 1e-5)) >= i
        if i:
            (Mout,) = kothare.levels[i - 1].M
            assert np.min(np.linalg.eigvalsh(Mout - M)) >= -1e-9


def test_every_level_is_invariant_and_respects_the_bound(kothare):
    """On the boundary of each ellipsoid, sampled: |F_i x| <= umax and every vertex maps x
    back inside (x+' P_i x+ <= 1)."""
    rng = np.random.default_rng(0)
    v = rng.standard_normal((2, 400))
    v /= np.linalg.norm(v, axis=0)
    for lev in kothare.levels:
        (M,) = lev.M
        xs = np.real(sqrtm(M)) @ v
        assert np.max(np.abs(lev.F @ xs)) <= 1 + 1e-6
        P = np.linalg.inv(M)
        for A, B in VERTS:
            xp = (A + B @ lev.F) @ xs
            assert np.max(np.einsum("ik,ij,jk->k", xp, P, xp)) <= 1 + 1e-6


def test_interpolated_gain_is_the_level_gain_on_its_boundary(kothare):
    assert kothare.interpolable.any()
    i = int(np.flatnonzero(kothare.interpolable)[0])
    (M,) = kothare.levels[i].M
    x = np.real(sqrtm(M)) @ np.array([0.6, 0.8]) * (1 - 1e-9)
    F, level = kothare.gain(x)
    assert level == i
    np.testing.assert_allclose(F, kothare.levels[i].F, rtol=1e-6, atol=1e-9)


def test_closed_loop_stays_in_bounds_without_clipping_and_converges(kothare):
    """Random vertex mixing from x_1: the unclipped input stays within umax, the state never
    leaves the level it has entered, and it converges."""
    rng = np.random.default_rng(1)
    x, deepest = X1.copy(), 0
    for _ in range(80):
        F, level = kothare.gain(x)
        assert level >= deepest
        deepest = level
        u = F @ x
        assert abs(u[0]) <= 1 + 1e-6
        lam = rng.uniform()
        x = (lam * VERTS[0][0] + (1 - lam) * VERTS[1][0]) @ x + VERTS[0][1] @ u
    assert deepest == len(kothare.levels) - 1
    assert np.linalg.norm(x) < 0.01 * np.linalg.norm(X1)


def test_outside_the_outermost_level_is_reported(kothare):
    sol = kothare.solve(10 * X1)
    assert sol.status == "outside" and not sol.certified
    assert abs(sol.u[0]) <= 1.0
    assert kothare.counts["outside"] >= 1


def test_a_level_that_cannot_nest_truncates_with_a_warning():
    with pytest.warns(UserWarning, match="level 2"):
        off = OfflineRobustMPC(VERTS, Q, R, 1.0, [X1, 3 * X1])
    assert len(off.levels) == 1 and "level 2" in off.truncated


def test_infeasible_first_level_names_it():
    with pytest.raises(InfeasibleLMIError, match="level 1"):
        OfflineRobustMPC([(np.array([[2.0]]), np.array([[1.0]]))], np.eye(1), np.eye(1), 0.1,
                         [[100.0]])


@pytest.mark.parametrize("args, match", [
    (dict(states=np.zeros((2, 3))), "states"),
    (dict(states=[]), "states"),
])
def test_bad_states_name_the_argument(args, match):
    with pytest.raises(DimensionError, match=match):
        OfflineRobustMPC(VERTS, Q, R, 1.0, **args)


@pytest.mark.parametrize("args, match", [
    ((X1, 0, 0.5), "levels"), ((X1, 3, 1.0), "ratio"), ((np.zeros(2), 3, 0.5), "x1"),
])
def test_geometric_states_bad_input(args, match):
    with pytest.raises(SettingError, match=match):
        geometric_states(*args)


def test_offline_settings_problems_are_listed():
    problems = ORFTPCSettings(mpc="offline", offline_ratio=1.5).problems()
    assert any("offline_state" in p for p in problems)
    assert any("offline_ratio" in p for p in problems)
    assert any("'bogus'" in p for p in ORFTPCSettings(mpc="bogus").problems())


def test_the_levels_do_not_move_with_the_rounding_of_their_data():
    """Kothare's example designed twice on vertices perturbed by 1e-12 (relative, two draws):
    every level's gain and bound agree to 1e-6 (a solver's point of the flat optimum moved by
    1.6e-3 with the CPU in the paper scenario; the central-path selection does not)."""
    def perturbed(seed):
        rng = np.random.default_rng(seed)
        return [tuple(M * (1 + 1e-12 * rng.standard_normal(M.shape)) for M in v) for v in VERTS]

    a, b = (OfflineRobustMPC(perturbed(s), Q, R, 1.0, geometric_states(X1, 12, 0.7))
            for s in (1, 2))
    assert len(a.levels) == len(b.levels) == 12
    for la, lb in zip(a.levels, b.levels):
        np.testing.assert_allclose(la.F, lb.F, rtol=1e-6)
        assert la.gamma == pytest.approx(lb.gamma, rel=1e-6)
        assert la.margin > 0
