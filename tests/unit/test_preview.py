"""PreviewMPC (method.md 5.5) against independent computations: scipy's bounded least squares
and linear programming on the lifted prediction, the road block's preview, and the design."""

import copy
import pickle

import numpy as np
import pytest
from scipy.optimize import linprog, lsq_linear

from orftpc_cosim.blocks.roads import Bump, RoadBlock
from orftpc_cosim.control.orftpc import design_controller
from orftpc_cosim.control.preview import PreviewMPC, terminal_solution
from orftpc_cosim.control.problem import mpc_problem
from orftpc_cosim.control.settings import ORFTPCSettings
from orftpc_cosim.errors import SettingError
from orftpc_cosim.model.lpv import quarter_car_lpv
from orftpc_cosim.model.quarter_car import QuarterCarParameters

SX = np.array([0.0018, 0.1, 0.01, 0.07])
N = 30
ROAD = Bump(0.1, 5.0, 12.5, 0.0)


def one_vertex(x: np.ndarray) -> np.ndarray:
    """The scheduling of a one-vertex model (a module function: the MPC pickles)."""
    return np.ones(1)


def linear_vertex():
    """The quarter car's linear vertex, normalized (states by SX, the input by 1500 N)."""
    m = quarter_car_lpv(QuarterCarParameters(Ns=0.0), 0.01, 0.2, np.eye(4)[[2, 3]])
    n = m.normalized(SX, [1500.0], [1.0], [1.0, 1.0])
    return n.A[0], n.B[0], n.D[0]


def lifted(A, B, D, x0, w):
    """``x_i = G_i u + h_i`` for ``i = 0..N`` from ``x_{i+1} = A x_i + B u_i + D w_i``."""
    nx, G, h = A.shape[0], [np.zeros((A.shape[0], N))], [x0]
    for i in range(N):
        G.append(A @ G[-1] + np.outer(B[:, 0], np.eye(N)[i]))
        h.append(A @ h[-1] + D[:, 0] * w[i])
    return np.array(G).reshape(N + 1, nx, N), np.array(h)


def preview_mpc(outputs=None):
    A, B, D = linear_vertex()
    Q, R = 115.0 * np.eye(4), 15.0 * np.eye(1)
    p = mpc_problem([(A, B)], Q, R, 1.0, output_constraints=outputs)
    xT = np.linalg.solve(np.diag(SX), [-0.025, 0.94, -0.052, 0.2])
    terminal = terminal_solution([(A, B)], Q, R, 1.0, xT)
    return PreviewMPC(p, [D], terminal, one_vertex, N), (A, B, D), p, terminal


def bump_preview(t0: float, road=ROAD) -> np.ndarray:
    return np.array([(road.z0(t0 + 0.01 * (i + 1)) - road.z0(t0 + 0.01 * i)) / 0.01
                     for i in range(N)])


@pytest.mark.parametrize("t0", [0.0, 0.15])
def test_the_plan_is_the_bounded_least_squares_solution_of_the_lifted_prediction(t0):
    """One vertex, no output limit: the program is ``min |Q^1/2 x_i|^2 + |R^1/2 u_i|^2 +
    gamma_T |L^T x_N|^2`` over ``|u_i| <= 1`` with ``x`` affine in ``u``, a bounded linear
    least-squares problem that scipy's lsq_linear solves on its own; where the terminal set
    constraint is inactive the two agree (the input bound binds on the bump)."""
    mpc, (A, B, D), p, terminal = preview_mpc()
    x0 = np.array([0.5, -1.0, 0.3, 0.2])
    w = bump_preview(t0)
    sol = mpc.solve(x0, w)
    G, h = lifted(A, B, D, x0, w)
    L = np.linalg.cholesky(np.linalg.inv(terminal.M[0]))
    rows = [p.Qh @ G[i] for i in range(N)] + [p.Rh[0, 0] * np.eye(N)] \
        + [np.sqrt(terminal.gamma) * L.T @ G[N]]
    rhs = [-p.Qh @ h[i] for i in range(N)] + [np.zeros(N)] \
        + [-np.sqrt(terminal.gamma) * L.T @ h[N]]
    ref = lsq_linear(np.vstack(rows), np.concatenate(rhs), bounds=(-1.0, 1.0), tol=1e-12,
                     lsmr_tol="auto", max_iter=10000)
    xN = G[N] @ ref.x + h[N]
    assert xN @ np.linalg.solve(terminal.M[0], xN) < 1  # the terminal set is inactive
    assert np.sum(np.abs(ref.x) > 1 - 1e-9) >= 1  # ... and the input bound active
    assert sol.status == "optimal" and sol.certified and sol.path == "clarabel"
    assert sol.u[0] == pytest.approx(ref.x[0], abs=1e-6)
    np.testing.assert_allclose(mpc._plan[-1], xN, atol=1e-5)
    assert sol.gamma == pytest.approx(2 * ref.cost, rel=1e-6)


@pytest.mark.parametrize("limit", [0.0002, 0.001])
def test_the_soft_stroke_limit_relaxes_by_the_least_possible_amount(limit):
    """A stroke limit no input sequence can keep over a short bump (10 cm over 1 m): the slack
    of the exact penalty is the least relaxation, computed independently by a linear program
    over the same lifted prediction (min sigma s.t. |c x_i| <= limit (1 + sigma),
    |u_i| <= 1), whose plan ends inside the terminal ellipsoid (so that the program's
    terminal constraint does not bind either)."""
    row = np.array([0.0, 0.0, 1.0, 0.0]) * SX
    mpc, (A, B, D), p, terminal = preview_mpc(outputs=[(row, limit)])
    x0, w = np.zeros(4), bump_preview(0.0, Bump(0.1, 1.0, 12.5, 0.02))
    sol = mpc.solve(x0, w)
    G, h = lifted(A, B, D, x0, w)
    c = row / limit
    # variables [u (N), sigma]: +-(c G_i u + c h_i) - sigma <= 1
    Aub, bub = [], []
    for i in range(1, N + 1):
        for sgn in (1.0, -1.0):
            Aub.append(np.r_[sgn * c @ G[i], -1.0])
            bub.append(1.0 - sgn * c @ h[i])
    lp = linprog(np.r_[np.zeros(N), 1.0], A_ub=np.array(Aub), b_ub=np.array(bub),
                 bounds=[(-1, 1)] * N + [(0, None)], method="highs")
    xN = G[N] @ lp.x[:N] + h[N]
    assert lp.status == 0 and lp.x[-1] > 10  # the limit cannot be kept, by far
    assert xN @ np.linalg.solve(terminal.M[0], xN) < 1
    assert sol.status == "optimal"
    assert sol.slack == pytest.approx(lp.x[-1] * limit, rel=1e-7)


def test_a_stroke_limit_that_can_be_kept_is_kept_over_the_whole_plan():
    """The plant's own 0.045 m on the 10 cm, 5 m bump: nothing relaxed, every predicted
    stroke within the limit."""
    row = np.array([0.0, 0.0, 1.0, 0.0]) * SX
    mpc, *_ = preview_mpc(outputs=[(row, 0.045)])
    sol = mpc.solve(np.zeros(4), bump_preview(0.1))
    assert sol.status == "optimal" and sol.slack < 1e-9
    assert np.max(np.abs(mpc._plan @ row)) <= 0.045 * (1 + 1e-6)


def test_the_schedule_follows_the_last_plan_and_the_controller_pickles():
    """``rho_0`` from the estimate, ``rho_i`` from the previous plan shifted by one sample;
    a pickled controller (a campaign's worker, an exported FMU) carries its compiled program
    and gives the same input to the bit."""
    mpc, *_ = preview_mpc()
    mpc.weights = lambda x: np.array([x[2] ** 2])
    x0 = np.array([0.5, -1.0, 0.3, 0.2])
    np.testing.assert_allclose(mpc.schedule(x0)[:, 0], 0.09)
    mpc.solve(x0, bump_preview(0.0))
    plan = mpc._plan.copy()
    R = mpc.schedule(x0)[:, 0]
    np.testing.assert_allclose(R, np.r_[0.09, plan[1:, 2] ** 2])
    mpc, *_ = preview_mpc()
    copy = pickle.loads(pickle.dumps(mpc))
    a, b = mpc.solve(x0, bump_preview(0.1)), copy.solve(x0, bump_preview(0.1))
    assert a.u[0] == b.u[0] and a.status == b.status == "optimal"


def test_bad_arguments_name_what_is_wrong():
    mpc, (A, B, D), p, terminal = preview_mpc()
    with pytest.raises(SettingError, match="preview horizon 0 must be an integer >= 1"):
        PreviewMPC(p, [D], terminal, one_vertex, 0)
    pd = terminal.__class__(terminal.gamma, terminal.F, terminal.M * 2, terminal.margin)
    with pytest.raises(SettingError, match="needs a common Lyapunov matrix; got 2"):
        PreviewMPC(p, [D], pd, one_vertex, N)


def test_the_road_block_outputs_the_velocities_of_the_steps_ahead():
    """``w_ahead[i]`` at ``t`` is the step-average velocity the block outputs as ``w`` at
    ``t + i h``: the preview is the road the plant will see."""
    h = 0.01
    ahead, now = RoadBlock("road", ROAD, h, ahead=5), RoadBlock("road", ROAD, h)
    ahead.setup(0.0)
    ahead.do_step(0.0, 0.1)
    out = ahead.get_outputs()
    for i in range(1, 6):
        now.setup(0.1 + i * h)
        assert out[f"w_ahead[{i}]"] == now.get_outputs()["w"]
    assert list(RoadBlock("road", ROAD, h).get_outputs()) == ["w", "z0"]


def test_the_designed_controller_reads_the_preview_and_applies_the_plans_first_input():
    """design_controller with mpc = "preview": the controller's step takes the road over the
    horizon in physical units and applies ``Su u_0`` of the plan of its MPC at ``Sx^-1 x``
    (compared with a copy of that MPC taken before the step: the same program and
    schedule)."""
    s = ORFTPCSettings(observer="true-state", preview=True, mpc="preview", preview_horizon=N,
                       offline_state=[-0.025, 0.94, -0.052, 0.2], state_scale=list(SX),
                       stroke_limit=0.045)
    model = quarter_car_lpv(QuarterCarParameters(Ns=2e5), 0.01, 0.2, np.eye(4)[[2, 3]])
    ctrl = design_controller(model, s)
    x = np.array([0.001, -0.1, 0.003, 0.01])
    before = copy.deepcopy(ctrl.mpc)  # the step's solve moves the schedule to its plan
    u, d = ctrl.step(x, bump_preview(0.1))
    sol = before.solve(x / SX, bump_preview(0.1))
    assert d.status == "optimal"
    assert u[0] == pytest.approx(1500.0 * sol.u[0], abs=1e-5)
