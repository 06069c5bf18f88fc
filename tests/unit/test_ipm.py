"""The interior-point method of orftpc_cosim.control.ipm: against Clarabel on random SDPs,
against itself run to a 1e-11 gap on the MPC, closed-form cases, and its statuses; its
compiled small-matrix kernels against numpy and LAPACK, and the closed-form identities of the
Nesterov-Todd scaling."""

import clarabel
import numpy as np
import pytest
from scipy import sparse

from orftpc_cosim.control import ipm as k
from orftpc_cosim.control.ipm import InteriorPoint
from orftpc_cosim.control.online import RobustMPC
from orftpc_cosim.errors import SettingError
from orftpc_cosim.model.lpv import QUARTER_CAR_SX, quarter_car_lpv
from orftpc_cosim.model.quarter_car import QuarterCarParameters


def svec(M: np.ndarray) -> np.ndarray:
    """Clarabel's scaled upper triangle, column by column."""
    n = M.shape[0]
    return np.array([M[i, j] * (1.0 if i == j else np.sqrt(2.0))
                     for j in range(n) for i in range(j + 1)])


def random_sdp(seed: int, nv: int = 6, sizes=(3, 4), nonneg: int = 2):
    """``min c^T x`` s.t. ``C_k - sum_v x_v A_kv >= 0`` and ``l <= x``-type rows, strictly
    feasible at ``x = 0`` and bounded (the objective is a positive combination of the rows)."""
    rng = np.random.default_rng(seed)
    rows, h = [], []
    G_nonneg = rng.normal(size=(nonneg, nv))
    rows.append(G_nonneg)
    h.append(np.ones(nonneg))
    z_parts = [rng.uniform(0.5, 1.5, nonneg)]
    for n in sizes:
        As = [rng.normal(size=(n, n)) for _ in range(nv)]
        As = [0.5 * (a + a.T) for a in As]
        rows.append(np.column_stack([svec(a) for a in As]))
        h.append(svec(np.eye(n)))
        B = rng.normal(size=(n, n))
        z_parts.append(svec(B @ B.T + np.eye(n)))
    G, hv = np.vstack(rows), np.concatenate(h)
    # c = -G^T z with z in the cone's interior: the dual is strictly feasible, so the primal
    # is bounded
    c = -G.T @ np.concatenate(z_parts)
    return c, G, hv, nonneg, list(sizes)


def clarabel_solve(c, G, h, nonneg, sizes):
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = 1e-10
    cones = [clarabel.NonnegativeConeT(nonneg)] + [clarabel.PSDTriangleConeT(n) for n in sizes]
    sol = clarabel.DefaultSolver(sparse.csc_matrix((len(c), len(c))), c, sparse.csc_matrix(G),
                                 h, cones, settings).solve()
    assert str(sol.status) == "Solved"
    return np.asarray(sol.x)


@pytest.mark.parametrize("center", [0.0, 1e-6])
@pytest.mark.parametrize("seed", range(5))
def test_random_sdps_match_clarabel(seed, center):
    c, G, h, nl, sizes = random_sdp(seed)
    ref = clarabel_solve(c, G, h, nl, sizes)
    r = InteriorPoint(c, nl, sizes, center=center).solve(G, h, warm=False)
    assert r.status == "solved"
    assert c @ r.x == pytest.approx(c @ ref, rel=1e-6, abs=1e-8)
    # primal feasibility of the solution itself: every block's smallest eigenvalue
    s = h - G @ r.x
    assert s[:nl].min() >= -1e-7
    k = nl
    for n in sizes:
        m = n * (n + 1) // 2
        S = np.zeros((n, n))
        iu = [(i, j) for j in range(n) for i in range(j + 1)]
        for v, (i, j) in zip(s[k:k + m], iu):
            S[i, j] = S[j, i] = v if i == j else v / np.sqrt(2.0)
        assert np.linalg.eigvalsh(S)[0] >= -1e-7
        k += m
    # the dual point of the same iterate: G^T z + c = 0, z >= 0 on the orthant, s^T z ~ gap
    scale = 1.0 + np.abs(c).max()
    np.testing.assert_allclose(G.T @ r.z + c, 0.0, atol=1e-6 * scale)
    assert r.z[:nl].min() >= 0.0
    assert s @ r.z == pytest.approx(r.gap, rel=0.1, abs=1e-8)  # s: h - G x, not its slack


def test_a_warm_start_from_a_nearby_problem_takes_fewer_iterations():
    c, G, h, nl, sizes = random_sdp(7)
    ipm = InteriorPoint(c, nl, sizes)
    cold = ipm.solve(G, h, warm=False)
    warm = ipm.solve(G, h * (1 + 1e-3), warm=True)
    assert cold.status == warm.status == "solved"
    assert warm.iterations < cold.iterations
    again = InteriorPoint(c, nl, sizes).solve(G, h * (1 + 1e-3), warm=False)
    assert c @ warm.x == pytest.approx(c @ again.x, rel=1e-6)


def test_warm_gap_starts_from_an_iterate_before_the_end_and_lands_on_the_same_point():
    """With ``warm_gap``, the point kept for the next warm start is an iterate of the solve
    whose gap is at least ``warm_gap`` times the central point's, not the solution; a warm
    solve from it (the data moved) stops at the same central point as a cold solve, to the
    centrality asked."""
    c, G, h, nl, sizes = random_sdp(11)
    ipm = InteriorPoint(c, nl, sizes, center=1e-9, warm_gap=1e4, shift=1e-3)
    first = ipm.solve(G, h, warm=False)
    assert first.status == "solved"
    x, s, z = ipm.warm
    assert not np.array_equal(x, first.x)
    lam = k._scalings(s, z, nl, np.array(sizes), *k.blocks(nl, np.array(sizes)))[2]
    gap = s[:nl] @ z[:nl] + lam @ lam  # the central point's gap is gap_rel |c^T x|
    assert gap >= 1e4 * 1e-6 * abs(c @ x) * (1 - 1e-9)
    moved = h * (1 + 1e-2)
    warm = ipm.solve(G, moved, warm=True)
    cold = InteriorPoint(c, nl, sizes, center=1e-9).solve(G, moved, warm=False)
    assert warm.status == cold.status == "solved"
    np.testing.assert_allclose(warm.x, cold.x, rtol=0, atol=1e-7 * np.abs(cold.x).max())


def test_an_lp_has_its_closed_form_optimum():
    """min x1 + 2 x2 s.t. x1 + x2 >= 1, x >= 0 (as G x + s = h): the optimum is x = (1, 0)."""
    c = np.array([1.0, 2.0])
    G = np.array([[-1.0, -1.0], [-1.0, 0.0], [0.0, -1.0]])
    h = np.array([-1.0, 0.0, 0.0])
    r = InteriorPoint(c, 3, []).solve(G, h)
    assert r.status == "solved"
    np.testing.assert_allclose(r.x, [1.0, 0.0], atol=1e-6)


def test_centring_selects_the_central_point_of_a_flat_optimum_from_any_start():
    """min x1 s.t. x1 >= 1, -2 <= x2 <= 1: every x2 of [-2, 1] is optimal. The central point
    of gap g = nu mu: s1 z1 = mu with z1 = 1, so x1 = 1 + mu; z2 = z3 and s2 = s3, so
    x2 = -1/2; g = gap_rel x1 gives mu = gap_rel / (3 - gap_rel). Cold, and warm from the
    solution of a problem whose face is elsewhere (x2 <= 7), the method stops there, to the
    centrality asked; stopped by the gap alone it lands anywhere below that gap, a different
    ``x1`` from each start."""
    c = np.array([1.0, 0.0])
    G = np.array([[-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
    h = np.array([-1.0, 1.0, 2.0])
    mu = 1e-6 / (3 - 1e-6)
    ipm = InteriorPoint(c, 3, [], center=1e-9)
    cold = ipm.solve(G, h, warm=False)
    ipm.solve(G, np.array([-1.0, 7.0, 2.0]), warm=False)
    warm = ipm.solve(G, h, warm=True)
    for r in (cold, warm):
        assert r.status == "solved"
        np.testing.assert_allclose(r.x, [1.0 + mu, -0.5], rtol=0, atol=1e-12)
    gap_only = InteriorPoint(c, 3, [])
    cold = gap_only.solve(G, h, warm=False)
    gap_only.solve(G, np.array([-1.0, 7.0, 2.0]), warm=False)
    warm = gap_only.solve(G, h, warm=True)
    assert cold.status == warm.status == "solved"
    assert abs(cold.x[0] - warm.x[0]) > 1e-8


def test_an_infeasible_problem_is_infeasible():
    """x >= 1 and x <= 0."""
    r = InteriorPoint(np.array([1.0]), 2, []).solve(np.array([[-1.0], [1.0]]),
                                                     np.array([-1.0, 0.0]))
    assert r.status == "infeasible"


@pytest.mark.parametrize("seed", range(3))
def test_the_qr_factor_of_the_normal_equations_gives_the_same_optimum(seed):
    """max_cond = 0 sends every Newton system through the QR factorization of the scaled
    operator (the path taken where Cholesky's pivots report ill-conditioning)."""
    c, G, h, nl, sizes = random_sdp(20 + seed, nv=7, sizes=(2, 5, 3))
    chol = InteriorPoint(c, nl, sizes).solve(G, h, warm=False)
    qr = InteriorPoint(c, nl, sizes, max_cond=0.0).solve(G, h, warm=False)
    assert chol.status == qr.status == "solved"
    assert c @ qr.x == pytest.approx(c @ clarabel_solve(c, G, h, nl, sizes), rel=1e-6,
                                     abs=1e-8)
    assert c @ qr.x == pytest.approx(c @ chol.x, rel=1e-6, abs=1e-8)


def test_a_new_sparsity_pattern_is_noticed_between_solves():
    """The solver keeps G's structure while its nonzero pattern stays; a problem with
    another pattern (a variable dropped from a block, an entry that becomes zero) must be
    solved as itself, and the first again after it."""
    c, G, h, nl, sizes = random_sdp(30)
    G2 = G.copy()
    G2[nl:nl + 3, 1] = 0.0  # the first block loses variable 1
    G2[nl + 6, 0] = 0.0
    ipm = InteriorPoint(c, nl, sizes)
    for A in (G, G2, G, 1.01 * G):
        r = ipm.solve(A, h, warm=False)
        assert r.status == "solved"
        assert c @ r.x == pytest.approx(c @ clarabel_solve(c, A, h, nl, sizes), rel=1e-6,
                                        abs=1e-8)


def test_an_iteration_limit_is_a_stall():
    c, G, h, nl, sizes = random_sdp(3)
    r = InteriorPoint(c, nl, sizes, max_iter=2).solve(G, h)
    assert r.status == "stall" and r.iterations == 2


# ----- the MPC ------------------------------------------------------------------------------
def quarter_car_vertices():
    m = quarter_car_lpv(QuarterCarParameters(), 0.01).normalized(QUARTER_CAR_SX, [1500.0],
                                                                  [1.0], [1.0, 1.0])
    return list(zip(m.A, m.B))


def trajectory(verts, n: int = 40) -> np.ndarray:
    """States of the open-loop nonlinear-ish switch between the vertices (deterministic)."""
    x = np.array([-2.0, 8.0, -4.0, 2.0])
    out = []
    for i in range(n):
        A = verts[i % 2][0]
        x = A @ x + np.array([0.0, 0.3 * np.sin(0.3 * i), 0.0, 0.1])
        out.append(x.copy())
    return np.array(out)


@pytest.mark.parametrize("lyapunov", ["parameter-dependent", "common"])
def test_the_mpc_with_the_ipm_matches_it_run_to_a_tiny_gap(lyapunov):
    """Every sample certified; gamma within 1e-6 of the same scaled problem solved cold to a
    1e-10 relative gap (the issue's accurate reference: Clarabel at tight tolerances ends
    "almost solved" on these LMIs, below the optimum; the reference factors its normal
    equations by QR where Cholesky's pivots report a condition number above 1e10, which that
    gap needs); most gains from warm starts."""
    verts = quarter_car_vertices()
    Q, R = 115.0 * np.eye(4), np.array([[15.0]])
    mpc = RobustMPC(verts, Q, R, 1.0, lyapunov=lyapunov, solver="ipm")
    c = mpc.program.compiled
    tight = InteriorPoint(c.c, c.dims.nonneg, c.dims.psd, gap_rel=1e-10, dual_tol=1e-5,
                          max_iter=150, max_cond=1e10)
    for x in trajectory(verts):
        sol = mpc.solve(x)
        s = np.linalg.norm(x)
        A, b = c.data(np.r_[x / s, s, 1.0 / s])
        ref = tight.solve(A.toarray(), b, warm=False)
        assert sol.certified and sol.status == "optimal", sol
        assert ref.status == "solved" and ref.gap <= 1e-10 * abs(c.c @ ref.x)
        assert sol.gamma == pytest.approx(s**2 * float(c.c @ ref.x), rel=1e-6)
    assert mpc.paths["ipm"] >= 35 and mpc.counts["optimal"] == 40


def test_the_mpc_gain_is_a_function_of_the_state_not_of_the_solves_before():
    """The online selection is the central point of gap ``gap_rel`` gamma (well-posed: the
    optimum's face can leave ``F`` free): a trajectory solved forwards and one solved
    backwards, on states perturbed by 1e-12 relative, warm-started from different points,
    give every gain to 1e-6."""
    verts = quarter_car_vertices()
    Q, R = 115.0 * np.eye(4), np.array([[15.0]])
    xs = trajectory(verts, 12)
    forwards, backwards = (RobustMPC(verts, Q, R, 1.0, solver="ipm") for _ in range(2))
    F = [forwards.solve(x) for x in xs]
    rng = np.random.default_rng(0)
    G = [backwards.solve(x * (1 + 1e-12 * rng.standard_normal(4))) for x in xs[::-1]][::-1]
    for a, b in zip(F, G):
        assert a.certified and b.certified
        np.testing.assert_allclose(b.F, a.F, rtol=0, atol=1e-6 * np.abs(a.F).max())
        assert b.gamma == pytest.approx(a.gamma, rel=1e-6)
    assert forwards.paths["ipm"] >= 10 and backwards.paths["ipm"] >= 10


@pytest.mark.parametrize("lyapunov, gamma", [("common", 9.7163e-3),
                                             ("parameter-dependent", 9.6342e-3)])
def test_kothare_1996_example_1_with_the_ipm(lyapunov, gamma):
    verts = [(np.array([[1, 0.1], [0, 1 - 0.1 * a]]), np.array([[0.0], [0.0787]]))
             for a in (0.1, 10.0)]
    mpc = RobustMPC(verts, np.diag([1.0, 0.0]), np.array([[2e-5]]), 2.0, lyapunov=lyapunov,
                    strict=1e-7, solver="ipm")
    sol = mpc.solve(np.array([0.05, 0.0]))
    assert sol.certified and sol.path in ("ipm", "ipm-cold")
    assert sol.gamma == pytest.approx(gamma, rel=1e-5)


def test_a_failing_ipm_falls_back_to_clarabel_and_says_so():
    verts = quarter_car_vertices()
    mpc = RobustMPC(verts, 115.0 * np.eye(4), np.array([[15.0]]), 1.0, solver="ipm",
                    ipm_options=dict(max_iter=1))
    sol = mpc.solve(trajectory(verts)[0])
    assert sol.path == "clarabel" and mpc.paths == {"ipm": 0, "ipm-cold": 0, "clarabel": 1}


def test_infeasible_stall_and_uncertified_are_distinct_statuses():
    A, B = np.array([[1.0, 0.1], [0.0, 1.0]]), np.array([[0.005], [0.1]])
    x = np.array([0.3, -0.2])
    # the stroke-like output |x1| <= 1e-3 cannot hold from x1 = 0.3: infeasible
    hard = RobustMPC([(A, B)], np.eye(2), [[0.1]], 1.0, solver="ipm",
                     output_constraints=[([1.0, 0.0], 1e-3)], soft=False)
    assert hard.solve(x).status == "infeasible"
    # no iterations at all for either solver: a stall
    stuck = RobustMPC([(A, B)], np.eye(2), [[0.1]], 1.0, solver="ipm",
                      ipm_options=dict(max_iter=0), solver_options=dict(max_iter=1))
    assert stuck.solve(x).status == "stall"
    # no tightening: Clarabel's solution sits on the boundary, within its tolerance outside
    loose = RobustMPC([(A, B)], np.eye(2), [[0.1]], umax=1e4, strict=1e-8, lyapunov="common")
    first = loose.solve(x)
    assert first.status == "uncertified" and not first.certified
    assert loose.counts["uncertified"] == 1


def test_clipping_is_counted_whenever_it_changes_u():
    """A new certified gain keeps |u| <= umax at its own state; a kept gain at another state
    has no such guarantee (with a disturbance row the ellipsoid is not even invariant), and
    there the final clipping acts: every sample it changes is counted, checked against the
    gain applied. Offline, beyond the outermost level, it does."""
    from orftpc_cosim.control.offline import OfflineRobustMPC, geometric_states

    verts = [(a, b, np.array([[0.0], [0.05], [0.0], [0.01]]))
             for a, b in quarter_car_vertices()]
    x1 = trajectory([v[:2] for v in verts])[0]
    off = OfflineRobustMPC(verts, 115.0 * np.eye(4), np.array([[15.0]]), 1.0,
                           geometric_states(x1, 3, 0.8), disturbance_weight=1.0)
    expected = 0
    for x in (0.5 * x1, x1, 5.0 * x1, 20.0 * x1, -30.0 * x1):
        sol = off.solve(x)
        expected += bool(np.any(np.abs(sol.F @ x) > 1.0))
        assert np.all(np.abs(sol.u) <= 1.0) and sol.clipped == bool(np.any(sol.u != sol.F @ x))
    assert expected >= 1 and off.clipped == expected
    online = RobustMPC(verts, 115.0 * np.eye(4), np.array([[15.0]]), 1.0,
                       disturbance_weight=1.0, solver="ipm")
    for x in (x1, 0.5 * x1):
        sol = online.solve(x)  # certified at its own state: never clipped
        assert sol.certified and not sol.clipped
    assert online.clipped == 0


@pytest.mark.parametrize("kwargs, match", [
    (dict(solver="gurobi"), "solver 'gurobi' is unknown; expected one of"),
    (dict(solver="ipm", fast=False), "needs fast=True"),
])
def test_bad_solver_settings_are_named(kwargs, match):
    A, B = np.array([[1.0, 0.1], [0.0, 1.0]]), np.array([[0.005], [0.1]])
    with pytest.raises(SettingError, match=match):
        RobustMPC([(A, B)], np.eye(2), [[0.1]], 1.0, **kwargs)


@pytest.mark.parametrize("args, error, match", [
    ((np.zeros((2, 2)), 1, []), "DimensionError", "c must be a nonempty vector"),
    ((np.ones(2), -1, []), "SettingError", "nonneg must be an integer >= 0; got -1"),
    ((np.ones(2), 1, [0]), "SettingError", r"psd block sizes must be integers >= 1; got \[0\]"),
])
def test_bad_problem_shapes_are_named(args, error, match):
    import orftpc_cosim.errors as errors
    with pytest.raises(getattr(errors, error), match=match):
        InteriorPoint(*args)


def test_data_of_the_wrong_shape_is_named():
    from orftpc_cosim.errors import DimensionError
    ipm = InteriorPoint(np.ones(2), 1, [2])
    with pytest.raises(DimensionError, match=r"G must have shape \(4, 2\) and h \(4,\)"):
        ipm.solve(np.zeros((3, 2)), np.zeros(3))


def test_building_the_mpc_compiles_the_solver_before_any_sample():
    """In a fresh process: once RobustMPC(solver="ipm") is built, the compiled iteration
    and its warm and cold starts hold their signature, so no sample pays for compiling."""
    import subprocess
    import sys

    code = (
        "import numpy as np\n"
        "from orftpc_cosim.control import ipm as k\n"
        "from orftpc_cosim.control.online import RobustMPC\n"
        "assert not k.iterate.signatures\n"
        "A, B = np.array([[1.0, 0.1], [0.0, 1.0]]), np.array([[0.005], [0.1]])\n"
        "RobustMPC([(A, B)], np.eye(2), [[0.1]], 1.0, solver='ipm')\n"
        "print(len(k.iterate.signatures), len(k.cold_start.signatures),"
        " len(k.shifted.signatures))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=600)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["1", "1", "1"]


# ----- the compiled kernels ---------------------------------------------------------------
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


@pytest.mark.parametrize("warm", [False, True])
def test_a_solve_in_parts_is_the_solve(warm):
    """``begin`` and ``advance`` by two steps at a time end at the point ``solve`` reaches in
    one go (stopped on the central path: how the steps are divided does not matter), with
    the same number of steps in all, cold and warm-started."""
    verts = quarter_car_vertices()
    xs = trajectory(verts)
    one = RobustMPC(verts, 115.0 * np.eye(4), np.array([[15.0]]), 1.0, solver="ipm")
    parts = RobustMPC(verts, 115.0 * np.eye(4), np.array([[15.0]]), 1.0, solver="ipm")
    for mpc in (one, parts):
        mpc.solve(xs[0])  # the warm start's point
    values = one.parameters(xs[5])
    ref = one.solvers["ipm"].solve(values, warm=warm)
    job, advances = parts.solvers["ipm"].begin(values, warm=warm), 0
    while True:
        c, job = parts.solvers["ipm"].advance(job, 2)
        advances += 1
        if c is not None:
            break
    assert c.outcome == ref.outcome == "solved" and c.path == ref.path
    assert c.iterations == ref.iterations and advances == -(-ref.iterations // 2)
    assert c.gamma == pytest.approx(ref.gamma, rel=1e-7)
    np.testing.assert_allclose(c.X, ref.X, rtol=1e-6, atol=1e-9 * np.abs(ref.X).max())
