"""examples/stroke_bound.py, the bounds the docs quote for every controller: its lifted
signals against the model simulated step by step, and its least peak against a second solver
(scipy's HiGHS on the same linear program) and against an input that attains it."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linprog

from orftpc_cosim.model.lpv import quarter_car_lpv
from orftpc_cosim.model.quarter_car import QuarterCarParameters, continuous_matrices

ROOT = Path(__file__).resolve().parents[2]
spec = importlib.util.spec_from_file_location("stroke_bound", ROOT / "examples" / "stroke_bound.py")
sb = importlib.util.module_from_spec(spec)
spec.loader.exec_module(sb)

TS, UMAX = 0.01, 1500.0


@pytest.fixture(scope="module")
def case():
    """Vertex 1 of the quarter car and a 0.1 m, 5 m bump at 12.5 m/s from rest, 0.8 s."""
    params = QuarterCarParameters(Ns=2e5)
    model = quarter_car_lpv(params, TS, 0.2)
    t = np.arange(80) * TS
    z0 = lambda tk: 0.05 * (1 - np.cos(2 * np.pi * 12.5 * tk / 5.0)) if tk < 0.4 else 0.0  # noqa: E731
    w = np.array([(z0(tk + TS) - z0(tk)) / TS for tk in t])
    Ac, Bc, _ = continuous_matrices(params, 0.0)
    return model.A[0], model.B[0], model.D[0], Ac, Bc, w


def simulate(A, B, D, c, d, w, u):
    """``s_k = c x_k + d u_k`` for k = 0..n, the model stepped one sample at a time."""
    x, out = np.zeros(4), []
    for k in range(len(w) + 1):
        uk = u[k] if k < len(w) else 0.0
        out.append(c @ x + d * uk)
        if k < len(w):
            x = A @ x + B[:, 0] * uk + D[:, 0] * w[k]
    return np.array(out)


def test_the_lifted_signal_is_the_model_stepped(case):
    A, B, D, Ac, Bc, w = case
    u = UMAX * np.sin(np.arange(len(w)) * 0.7)
    for c, d in ((Ac[3], Bc[3, 0]), (np.eye(4)[2], 0.0), (np.eye(4)[0], 0.0)):
        H, s0 = sb.lifted(A, B, D, c, d, w)
        np.testing.assert_allclose(H @ u + s0, simulate(A, B, D, c, d, w, u),
                                   rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("state", [2, 0])
def test_the_least_peak_is_attained_and_agrees_with_a_second_solver(case, state):
    """The least ``max |x_i|`` (stroke, tire deflection): the input returned attains it
    (simulated), and HiGHS on ``min t s.t. -t <= H u + s_0 <= t, |u| <= umax`` finds the same
    value; both are below the passive peak."""
    A, B, D, Ac, Bc, w = case
    c = np.eye(4)[state]
    H, s0 = sb.lifted(A, B, D, c, 0.0, w)
    value, u = sb.least(H, s0, UMAX, "max")
    assert np.max(np.abs(u)) <= UMAX
    assert np.max(np.abs(simulate(A, B, D, c, 0.0, w, u))) == pytest.approx(value, rel=1e-9)
    n = H.shape[1]
    scale = np.max(np.abs(s0))
    Hs = H * UMAX / scale
    A_ub = np.block([[Hs, -np.ones((len(s0), 1))], [-Hs, -np.ones((len(s0), 1))]])
    b_ub = np.r_[-s0 / scale, s0 / scale]
    lp = linprog(np.r_[np.zeros(n), 1.0], A_ub=A_ub, b_ub=b_ub,
                 bounds=[(-1, 1)] * n + [(0, None)], method="highs")
    assert lp.status == 0
    assert value == pytest.approx(lp.fun * scale, rel=1e-5)
    assert value < 0.9 * scale


def test_the_least_rms_is_attained_and_optimal(case):
    """The least RMS body acceleration: attained by its input (simulated) and optimal by the
    box-constrained QP's KKT conditions (the gradient ``H^T (H u + s_0)`` vanishes where the
    force is inside its bounds and points outward where it is at one), independently of the
    solver; random feasible perturbations do no better."""
    A, B, D, Ac, Bc, w = case
    c, d = Ac[3], Bc[3, 0]
    H, s0 = sb.lifted(A, B, D, c, d, w)
    value, u = sb.least(H, s0, UMAX, "rms")
    rms = lambda v: float(np.sqrt(np.mean(simulate(A, B, D, c, d, w, v) ** 2)))  # noqa: E731
    assert rms(u) == pytest.approx(value, rel=1e-9)
    g = H.T @ (H @ u + s0) / np.linalg.norm(H.T @ s0)
    inside = np.abs(u) < 0.99 * UMAX  # the solver's interior point leaves a bound's entries
    assert np.max(np.abs(g[inside]), initial=0.0) < 1e-4  # just inside it
    assert np.all(g[~inside] * np.sign(u[~inside]) <= 1e-3)
    rng = np.random.default_rng(0)
    for _ in range(20):
        other = np.clip(u + rng.normal(0, 50, u.size), -UMAX, UMAX)
        assert rms(other) >= value * (1 - 1e-7)
    assert value < 0.6 * float(np.sqrt(np.mean(s0 ** 2)))
