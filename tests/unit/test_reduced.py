"""The hybrid MPC's reduced problem (orftpc_cosim.control.reduced) against Clarabel on the same
problem, a dense Newton step, and rounding."""

import cvxpy as cp
import numpy as np
import pytest

from orftpc_cosim.control.hybrid import MAX_STEPS, HybridMPC
from orftpc_cosim.control.offline import geometric_states
from orftpc_cosim.control.online import RobustMPC
from orftpc_cosim.control.reduced import (
    _bound_rows,
    _containment,
    _newton,
    _packed,
    _start,
    combination,
    reduced_solve,
)
from orftpc_cosim.model.lpv import QUARTER_CAR_SX, quarter_car_lpv
from orftpc_cosim.model.quarter_car import QuarterCarParameters

X1 = np.array([-0.025, 0.94, -0.052, 0.2]) / QUARTER_CAR_SX  # the offline outermost state
STROKE = 0.04
#: States inside the library's reach, in normalized coordinates.
STATES = [np.array(v) for v in ([-0.3, 2.0, -1.5, 0.8], [0.5, -4.0, 2.0, -1.0],
                                [-1.0, 6.0, -3.0, 1.5], [0.05, -0.4, 0.3, 0.1])]


def library(soft: bool):
    """A hybrid MPC's library over the offline states and four more full solves."""
    m = quarter_car_lpv(QuarterCarParameters(), 0.01).normalized(QUARTER_CAR_SX, [1500.0],
                                                                 [1.0], [1.0, 1.0])
    out = [(np.array([0.0, 0.0, QUARTER_CAR_SX[2], 0.0]), STROKE)] if soft else None
    full = RobustMPC(list(zip(m.A, m.B)), 115.0 * np.eye(4), 15.0 * np.eye(1), 1.0,
                     solver="ipm", output_constraints=out)
    h = HybridMPC(full, geometric_states(X1, 8, 0.7), size=16)
    for x in STATES:
        h._full(x, h.sample)
    lib, k = h.library, h.library.count
    return h, (lib.gamma[:k], lib.M[:k], lib.U[:k], lib.W[:k])


@pytest.fixture(scope="module", params=[False, True], ids=["hard", "soft"])
def lib(request):
    return library(request.param)


def clarabel_reduced(x, c, M, U, W, rho, soft):
    """The reduced problem (module docstring of orftpc_cosim.control.reduced) in cvxpy."""
    lam = cp.Variable(len(c), nonneg=True)
    sig = cp.Variable(W.shape[1], nonneg=True) if soft else None
    cons = [U.T @ lam <= 1, W.T @ lam <= 1 + (sig if soft else 0)]
    for r in range(M.shape[1]):
        Mr = sum(lam[i] * M[i, r] for i in range(len(c)))
        cons.append(cp.bmat([[np.ones((1, 1)), x[None]], [x[:, None], Mr]]) >> 0)
    cost = c @ lam + (rho * cp.sum(sig) if soft else 0)
    prob = cp.Problem(cp.Minimize(cost), cons)
    prob.solve(solver=cp.CLARABEL, tol_gap_rel=1e-8, tol_gap_abs=1e-12, tol_feas=1e-8)
    return prob


@pytest.mark.parametrize("x", STATES + [0.5 * X1, -0.2 * X1], ids=range(6))
def test_reduced_cost_is_within_its_gap_of_clarabels_optimum(lib, x):
    """The reduced solve's point is strictly feasible (the per-sample checks pass) and its
    cost lies above Clarabel's optimum of the same problem by less than the gap bound
    ``tol`` of the cost, cold and warm-started from a neighbouring state's answer."""
    h, (c, M, U, W) = lib
    ref = clarabel_reduced(x, c, M, U, W, h.rho, h.soft)
    assert ref.status == "optimal"
    for warm in (np.zeros(0), reduced_solve(1.02 * x, c, M, U, W, h.rho, h.soft, np.zeros(0),
                                            h.tol, MAX_STEPS)[0]):
        lam, sig, found, steps, _ = reduced_solve(x, c, M, U, W, h.rho, h.soft, warm, h.tol,
                                                  MAX_STEPS)
        assert found and steps < MAX_STEPS
        ok, F, gamma, out = combination(lam, c, M, h.library.X[:len(c)],
                                        h.library.Y[:len(c)], U, W, x, h.soft)
        assert ok
        cost = gamma + h.rho * np.maximum(out - 1.0, 0.0).sum()
        assert ref.value * (1 - 1e-7) <= cost <= ref.value * (1 + h.tol)


def test_a_state_beyond_every_combination_is_reported_infeasible(lib):
    """Far outside the library's reach (no lambda keeps the input bound and contains the
    state) the solve reports no point, as Clarabel reports the problem infeasible."""
    h, (c, M, U, W) = lib
    x = 1e3 * X1
    assert clarabel_reduced(x, c, M, U, W, h.rho, h.soft).status == "infeasible"
    assert not reduced_solve(x, c, M, U, W, h.rho, h.soft, np.zeros(0), h.tol, MAX_STEPS)[2]


def dense_newton(lam, sig, c, M, U, W, x, rho, t, soft):
    """Gradient and Hessian of the barrier ``t f + phi`` written out densely (each log
    term's, the log-determinants' ``tr(S^-1 M_i S^-1 M_k)``), and the cost's gradient."""
    K = len(c)
    ns = W.shape[1] if soft else 0
    g = np.r_[t * c - 1 / lam, t * rho - 1 / sig] if soft else t * c - 1 / lam
    H = np.diag(np.r_[1 / lam**2, 1 / sig**2] if soft else 1 / lam**2)
    rows = [np.r_[u, np.zeros(ns)] for u in U.T]
    rows += [np.r_[w, -np.eye(ns)[j]] if soft else w for j, w in enumerate(W.T)]
    slack = [1 - U.T @ lam, 1 - W.T @ lam + (sig if soft else 0)]
    for a, s in zip(rows, np.concatenate(slack)):
        g += a / s
        H += np.outer(a, a) / s**2
    for r in range(M.shape[1]):
        Si = np.linalg.inv(np.tensordot(lam, M[:, r], 1) - np.outer(x, x))
        P = np.array([Si @ M[i, r] for i in range(K)])
        g[:K] -= np.einsum("kii->k", P)
        H[:K, :K] += np.einsum("iab,kba->ik", P, P)
    return g, H, (np.r_[c, rho * np.ones(ns)] if soft else c)


def check_newton(lam, sig, c, M, U, W, x, rho, t, soft):
    """``_newton``'s step ``-H^-1 g``, decrement ``g^T H^-1 g`` and slope ``-e^T H^-1 e``
    against the dense system's."""
    Ut, Wt = np.ascontiguousarray(U.T), np.ascontiguousarray(W.T)
    g, H, e = dense_newton(lam, sig, c, M, U, W, x, rho, t, soft)
    step, dec, slope = _newton(lam, sig, c, _packed(M), Ut, Wt, np.outer(x, x), rho, t, soft)
    np.testing.assert_allclose(step, -np.linalg.solve(H, g), rtol=1e-8, atol=1e-12 * np.abs(
        step).max())
    assert dec == pytest.approx(g @ np.linalg.solve(H, g), rel=1e-8)
    assert slope == pytest.approx(-e @ np.linalg.solve(H, e), rel=1e-8)


def test_newton_step_solves_the_dense_newton_system(lib):
    """The Woodbury step, decrement and central-path slope equal the dense system's."""
    h, (c, M, U, W) = lib
    x = STATES[0]
    Ut, Wt = np.ascontiguousarray(U.T), np.ascontiguousarray(W.T)
    lam, sig, found, _ = _start(x, c, M, Ut, Wt, h.rho, h.soft, np.zeros(0), 0.0)
    assert found
    check_newton(lam, sig, c, M, U, W, x, h.rho, 3.0 / c.mean(), h.soft)


def test_newton_step_where_woodbury_cancels(lib):
    """Where one weight is large and the state LMI nearly active (the low-rank term
    outweighs the diagonal by many orders), the Woodbury solve loses the step's digits; the
    step, decrement and slope are still the dense system's (the Hessian itself factored)."""
    h, (c, M, U, W) = lib
    x = STATES[1]
    d = np.full(len(c), 1e-6)
    d[0] = 1.0
    Ut, Wt = np.ascontiguousarray(U.T), np.ascontiguousarray(W.T)
    q = _containment(d, M, x).max()
    lam = (1 + 1e-7) * q * d
    assert _bound_rows(lam, Ut, Wt, h.soft).max(initial=0.0) < 1.0
    sig = np.ones(W.shape[1]) + np.maximum(Wt @ lam - 1.0, 0.0)
    t = 1e3 / c.mean()
    Qt_scale = 1.0 / (lam[0] * np.linalg.eigvalsh(np.tensordot(lam, M[:, 0], 1)
                                                  - np.outer(x, x)).min())
    assert Qt_scale > 1e6  # the state LMI's curvature outweighs lambda_0's own
    check_newton(lam, sig, c, M, U, W, x, h.rho, t, h.soft)


def test_rounding_does_not_move_the_answer(lib):
    """The answer is the centre at its ``t`` to rounding, not wherever the steps stopped: the
    state perturbed by 1e-12 relative moves ``lambda`` by less than 1e-8 relative."""
    h, (c, M, U, W) = lib
    for x in STATES:
        warm = reduced_solve(1.02 * x, c, M, U, W, h.rho, h.soft, np.zeros(0), h.tol,
                             MAX_STEPS)[0]
        a = reduced_solve(x, c, M, U, W, h.rho, h.soft, warm, h.tol, MAX_STEPS)[0]
        b = reduced_solve(x * (1 + 1e-12), c, M, U, W, h.rho, h.soft, warm, h.tol, MAX_STEPS)[0]
        assert np.abs(a - b).max() <= 1e-8 * np.abs(a).max()


def test_the_answer_is_the_fixed_point_whatever_the_start(lib):
    """The answer is the central point at the fixed point ``t = 2 m / (tol f(t))``, a
    function of the data alone: cold, warm-started from a neighbouring state's answer and
    warm with a ``t`` far from the fixed point (ten times and a tenth of it) give the same
    ``lambda`` to 1e-7 relative, and its ``t`` meets the fixed-point equation to 1e-9. (The
    earlier stopping rule, the first centred point with ``m / t <= tol f``, depended on how
    many centrings the start needed: its answers moved by up to ``tol`` of the cost.)"""
    h, (c, M, U, W) = lib
    ns = W.shape[1] if h.soft else 0
    m = len(c) + ns + U.shape[1] + W.shape[1] + M.shape[1] * len(X1)
    for x in STATES:
        cold = reduced_solve(x, c, M, U, W, h.rho, h.soft, np.zeros(0), h.tol, MAX_STEPS)
        assert cold[2]
        lam, sig, t = cold[0], cold[1], cold[4]
        f = c @ lam + (h.rho * sig.sum() if h.soft else 0.0)
        assert t == pytest.approx(2 * m / (h.tol * f), rel=1e-9)
        near = reduced_solve(1.02 * x, c, M, U, W, h.rho, h.soft, np.zeros(0), h.tol,
                             MAX_STEPS)
        for warm_t in (0.0, 10 * near[4], 0.1 * near[4]):
            other = reduced_solve(x, c, M, U, W, h.rho, h.soft, near[0], h.tol, MAX_STEPS,
                                  warm_t)
            assert other[2]
            assert np.abs(other[0] - lam).max() <= 1e-7 * np.abs(lam).max()
