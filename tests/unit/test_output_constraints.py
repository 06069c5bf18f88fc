"""Output (stroke) constraints in the robust MPC (Kothare et al. 1996, section 4.2.2) against
independent checks: the closed-form one-step bound over the certified ellipsoid, simulated
trajectories, the exact-penalty property of the soft form."""

import numpy as np
import pytest

from orftpc_cosim.control.offline import OfflineRobustMPC, geometric_states
from orftpc_cosim.control.online import RobustMPC
from orftpc_cosim.errors import InfeasibleLMIError, SettingError
from orftpc_cosim.model.lpv import QUARTER_CAR_SX, quarter_car_lpv
from orftpc_cosim.model.quarter_car import QuarterCarParameters

SX = np.array(QUARTER_CAR_SX)
MODEL = quarter_car_lpv(QuarterCarParameters(), 0.01).normalized(SX, [1500.0], [1.0], [1.0, 1.0])
VERTS = list(zip(MODEL.A, MODEL.B))
STROKE = np.array([0.0, 0.0, 1.0, 0.0]) * SX  # z = x3 [m] from the normalized state
Q, R = 115.0 * np.eye(4), np.array([[15.0]])


def mpc(limit, lyapunov="common", soft=False, **kw):
    return RobustMPC(VERTS, Q, R, 1.0, lyapunov=lyapunov, soft=soft,
                     output_constraints=[(STROKE, limit)], **kw)


@pytest.mark.parametrize("lyapunov", ["common", "parameter-dependent"])
def test_the_certified_one_step_stroke_bound_holds_on_every_vertex(lyapunov):
    """z_max^2 >= C_z A_cl M_r A_cl^T C_z^T for each vertex (closed form of the largest
    one-step stroke over the certified ellipsoid), and the bound is active: without the
    constraint the same state's gain exceeds it."""
    x = np.array([-0.01, 0.4, -0.015, 0.15]) / SX
    limit = 0.025
    sol = mpc(limit, lyapunov).design(x)
    M = sol.M * 2 if lyapunov == "common" else sol.M
    worst = 0.0
    for r, (A, B) in enumerate(VERTS):
        Acl = A + B @ sol.F
        worst = max(worst, float(STROKE @ Acl @ M[r] @ Acl.T @ STROKE))
    assert worst <= limit**2 * (1 + 1e-6)
    free = RobustMPC(VERTS, Q, R, 1.0, lyapunov=lyapunov).design(x)
    Mf = free.M * 2 if lyapunov == "common" else free.M
    unconstrained = max(float(STROKE @ (A + B @ free.F) @ Mf[r] @ (A + B @ free.F).T @ STROKE)
                        for r, (A, B) in enumerate(VERTS))
    assert unconstrained > limit**2


def test_simulated_trajectories_from_the_ellipsoid_keep_the_stroke_limit():
    """States on the certified ellipsoid's boundary, the gain held, the vertex drawn at random
    at every step: the stroke never exceeds the limit, the state never leaves the set."""
    x = np.array([-0.01, 0.4, -0.015, 0.15]) / SX
    limit = 0.025
    sol = mpc(limit).design(x)
    P = np.linalg.inv(sol.M[0])
    rng = np.random.default_rng(4)
    L = np.linalg.cholesky(sol.M[0])
    for _ in range(200):
        v = rng.standard_normal(4)
        xk = L @ (v / np.linalg.norm(v))  # x' P x = 1
        for _ in range(100):
            A, B = VERTS[rng.integers(2)]
            xk = (A + B @ sol.F) @ xk
            assert abs(STROKE @ xk) <= limit * (1 + 1e-6)
            assert xk @ P @ xk <= 1 + 1e-6


@pytest.mark.parametrize("lyapunov", ["common", "parameter-dependent"])
def test_the_soft_form_has_zero_slack_where_the_hard_form_is_feasible(lyapunov):
    x = np.array([-0.01, 0.4, -0.015, 0.15]) / SX
    hard = mpc(0.025, lyapunov).solve(x)
    soft_mpc = mpc(0.025, lyapunov, soft=True)
    soft = soft_mpc.solve(x)
    assert hard.certified and soft.certified
    assert soft.slack == 0.0
    assert soft.gamma == pytest.approx(hard.gamma, rel=1e-4)
    np.testing.assert_allclose(soft.F, hard.F, rtol=1e-3, atol=1e-6)


def test_where_the_limit_cannot_hold_the_hard_form_fails_and_the_soft_form_relaxes():
    """A stroke of 3 cm moving at 1 m/s against a 1 cm limit: no gain keeps it. Solved with
    the scenarios' solver, the interior-point method, whose answer is the central point
    whatever the CPU: Clarabel ends this soft problem "NumericalError" on one CPU (AMD EPYC)
    and solved on another (Intel), so its outcome is no property of the method."""
    x = np.array([0.0, -1.0, 0.03, 1.0]) / SX
    hard = mpc(0.01, solver="ipm").solve(x)
    assert hard.status == "infeasible" and not hard.certified
    soft = mpc(0.01, soft=True, solver="ipm").solve(x)
    assert soft.certified and soft.slack > 0.005


def _hard_multiplier(x, limit, lyapunov):
    """The multiplier of the hard program's output bound at ``x``: ``-d gamma / d zbound`` of
    the scaled problem, read from Clarabel's dual (cvxpy) of ``diag(Z_o) <= zbound``."""
    import cvxpy as cp

    from orftpc_cosim.control.lmi import output_bounds

    m = mpc(limit, lyapunov)
    prog, sc = m.program, float(np.linalg.norm(x))
    prog.set_values(x / sc, sc, m.p.strict, output_bounds(m.p, sc, m.p.strict))
    prog.problem.solve(solver=cp.CLARABEL)
    bound = prog.problem.constraints[1]  # gamma >= 0, then diag(Z_o) <= zbound (nu = 1)
    assert prog.Zo.var.id in {v.id for v in bound.variables()}
    return float(np.max(bound.dual_value)), prog.g.value * sc**2


@pytest.mark.parametrize("lyapunov", ["common", "parameter-dependent"])
def test_one_soft_solve_is_the_hard_optimum_where_the_penalty_exceeds_the_multiplier(lyapunov):
    """The exact penalty (method.md 7.4): the soft form solves one program, and where the hard
    problem is feasible and slack_weight exceeds the multiplier of its output bound (read from
    Clarabel's dual of the hard program) its solution is the hard optimum (the hard program's
    by the same solver, and Clarabel's to the ipm's gap); a penalty below
    the multiplier relaxes the limit although it can be kept (the issue's 7.8 mm at 1e3)."""
    x = np.array([-0.01, 0.4, -0.015, 0.15]) / SX
    lam, gamma = _hard_multiplier(x, 0.025, lyapunov)
    assert 1e3 < lam < 1e6
    soft = mpc(0.025, lyapunov, soft=True, solver="ipm")
    assert soft.program.sigma is not None and soft.p.slack_weight > lam
    sol = soft.solve(x)
    assert sol.certified and sol.slack == 0.0 and sol.path == "ipm-cold"
    hard = mpc(0.025, lyapunov, solver="ipm").solve(x)
    assert sol.gamma == pytest.approx(hard.gamma, rel=1e-5)
    assert sol.gamma == pytest.approx(gamma, rel=1e-3)  # the ipm stops at its own gap
    np.testing.assert_allclose(sol.F, hard.F, rtol=1e-3, atol=1e-6)
    below = mpc(0.025, lyapunov, soft=True, solver="ipm", slack_weight=lam / 10).solve(x)
    assert below.certified and below.slack > 1e-3 and below.gamma < sol.gamma


@pytest.mark.parametrize("lyapunov", ["common", "parameter-dependent"])
def test_the_output_multiplier_is_clarabels_dual_and_a_function_of_the_state(lyapunov):
    """``RobustMPC.output_multipliers``: where the bound binds, the ipm's dual of its row is
    Clarabel's dual of ``diag(Z_o) <= zbound`` (cvxpy) to the ipm's gap; it does not move
    when the state moves by 1e-12 (the central point, solved cold), nor with the MPC's warm
    start, which it leaves as it was; where the bound does not bind it is negligible against
    the penalty; a soft MPC has none to give."""
    x = np.array([-0.01, 0.4, -0.015, 0.15]) / SX
    lam, _ = _hard_multiplier(x, 0.025, lyapunov)
    m = mpc(0.025, lyapunov, solver="ipm")
    got = m.output_multipliers(x)
    assert got.shape == (1,) and got[0] == pytest.approx(lam, rel=1e-2)
    m.solve(0.5 * x)  # a warm start elsewhere
    warm = m.solvers["ipm"].ipm.warm
    again = m.output_multipliers(x * (1 + 1e-12))
    assert m.solvers["ipm"].ipm.warm is warm
    assert again[0] == pytest.approx(got[0], rel=1e-6)
    small = np.array([-0.001, 0.04, -0.0015, 0.015]) / SX  # far inside the limit
    assert m.solve(small).certified
    assert 0.0 < m.output_multipliers(small)[0] < 1e-6 * m.p.slack_weight
    with pytest.raises(SettingError, match="output multipliers need hard output bounds"):
        mpc(0.025, lyapunov, soft=True, solver="ipm").output_multipliers(x)


def test_the_soft_slack_falls_to_the_least_relaxation_as_gamma_grows_without_bound():
    """Where the limit cannot be kept (the offline design's outermost state, 0.04 m): the
    least relaxation, computed independently (min sum sigma, gamma free, Clarabel), is 25 mm;
    the one-solve soft form's relaxation lies above it and falls towards it as the penalty
    grows, while gamma grows faster than the relaxation falls: the least relaxation has no
    finite cost bound, so no penalty reaches it, and a lexicographic form has no solution."""
    import cvxpy as cp

    from orftpc_cosim.control.lmi import output_bounds

    x = np.array([-0.025, 0.94, -0.052, 0.2]) / SX
    m = mpc(0.04, "parameter-dependent", soft=True)
    prog, sc = m.program, float(np.linalg.norm(x))
    bound = output_bounds(m.p, sc, m.p.strict)
    prog.set_values(x / sc, sc, m.p.strict, bound)
    cp.Problem(cp.Minimize(cp.sum(prog.sigma)), prog.problem.constraints).solve(
        solver=cp.CLARABEL)
    least = (np.sqrt(bound[0] + prog.sigma.value[0]) * sc - 1) * 0.04
    assert 0.02 < least < 0.03
    sols = [mpc(0.04, "parameter-dependent", soft=True, solver="ipm",
                slack_weight=w).solve(x) for w in (1e3, 1e5, 1e6, 1e7)]
    assert all(s.certified for s in sols)
    slacks, gammas = np.array([s.slack for s in sols]), np.array([s.gamma for s in sols])
    assert np.all(slacks > least - 1e-4) and np.all(np.diff(slacks) < 0)
    assert np.all(np.diff(gammas) > 0)
    assert slacks[-1] - least < 0.1 * least < slacks[0] - least
    # the last decade of penalty buys 10% of the relaxation for 2.6 times the cost bound
    assert gammas[-1] / gammas[-2] > 2 and (slacks[-2] - slacks[-1]) < 0.15 * slacks[-2]


def test_the_soft_form_is_one_solve_per_sample():
    """Where the hard limit cannot hold, a soft sample's iterations are those of one solve of
    the soft program from a cold start: no hard solve before it, no fallback after it."""
    x = np.array([0.0, -1.0, 0.03, 1.0]) / SX
    m = mpc(0.01, soft=True, solver="ipm")
    sol = m.solve(x)
    sc = float(np.linalg.norm(x))
    from orftpc_cosim.control.lmi import output_bounds

    values = np.r_[x / sc, sc, 1.0 / sc, output_bounds(m.p, sc, m.strict)]
    alone = mpc(0.01, soft=True, solver="ipm").solvers["ipm"].solve(values, warm=False)
    assert sol.certified and sol.path == "ipm-cold"
    assert sol.iterations == alone.iterations and sol.slack > 0.005


def test_an_infeasible_hard_limit_is_a_named_error_at_design_time():
    x1 = np.array([-0.025, 0.94, -0.052, 0.2]) / SX
    with pytest.raises(InfeasibleLMIError, match="level 1"):
        OfflineRobustMPC(VERTS, Q, R, 1.0, geometric_states(x1, 3, 0.8),
                         output_constraints=[(STROKE, 0.005)], soft=False)


def test_small_bump_keeps_the_stroke_inside_the_limit_at_every_sample(tmp_path):
    """examples/paper_small_bump.toml: passive stays just inside 0.04 m, the hard stroke
    constraint is feasible throughout, and the controlled suspension keeps |x3| < 0.04 m."""
    import json

    import pandas as pd

    from orftpc_cosim.app.cli import main

    assert main(["run", "examples/paper_small_bump.toml", "--out", str(tmp_path), "--quiet",
                 "--no-figures", "--variant", "passive", "--variant",
                 "dynamic_fault_offline"]) == 0
    m = json.loads((tmp_path / "metrics.json").read_text())["variants"]
    assert 0.035 < m["passive"]["susp_defl_max"] < 0.04
    off = m["dynamic_fault_offline"]
    assert off["stroke_violations"] == 0 and off["output_slack_samples"] == 0
    assert off["body_acc_rms"] < 0.8 * m["passive"]["body_acc_rms"]
    tr = pd.read_csv(tmp_path / "variants" / "dynamic_fault_offline" / "trace.csv")
    assert tr["plant.x3"].abs().max() < 0.04
    assert (tr["controller.output_slack"] == 0).all()


def test_stroke_and_output_constraint_settings_are_checked():
    from orftpc_cosim.control.settings import ORFTPCSettings

    s = ORFTPCSettings(stroke_limit=0.04, output_constraints=[{"state": "x1", "limit": 0.02},
                                                              {"row": [0, 1, 0, 0],
                                                               "limit": 1.0}])
    assert s.problems() == []
    assert s.output_rows() == [([0.0, 0.0, 1.0, 0.0], 0.04), ([1.0, 0.0, 0.0, 0.0], 0.02),
                               ([0, 1, 0, 0], 1.0)]
    bad = ORFTPCSettings(stroke_limit=-1.0, output_form="loose",
                         output_constraints=[{"state": "x9", "limit": 0.1}, {"row": [1, 2]},
                                             {"row": [0, 0, 0, 0], "limit": 1.0},
                                             {"state": "x1", "limit": 0.0}]).problems()
    text = "\n".join(bad)
    for expected in ("stroke_limit = -1.0", "output_form = 'loose'", "state = 'x9' is unknown",
                     "output_constraints[1]", "output_constraints[2].row",
                     "output_constraints[3].limit"):
        assert expected in text


def test_small_bump_online_certifies_the_predicted_stroke_and_no_more(tmp_path):
    """examples/paper_small_bump.toml online: every sample's gain is certified with the hard
    limit, and what that certifies holds: the stroke the LPV model predicts one sample ahead
    from the estimate, at every vertex, |C (A_r x_hat_k + B_r u_k)| <= 0.04 m. The next
    estimate (after the observer's correction) and the true stroke are not covered, and
    exceed the limit by about a millimetre at most, as the scenario's description says."""
    import json

    import pandas as pd

    from orftpc_cosim.app.cli import main
    from orftpc_cosim.app.runner import sensor_matrix
    from orftpc_cosim.app.scenario import load_scenario
    from orftpc_cosim.control.solution import STATUS_CODES
    from orftpc_cosim.model.lpv import quarter_car_lpv

    assert main(["run", "examples/paper_small_bump.toml", "--out", str(tmp_path), "--quiet",
                 "--no-figures", "--variant", "dynamic_fault"]) == 0
    m = json.loads((tmp_path / "metrics.json").read_text())["variants"]["dynamic_fault"]
    counts = m["mpc_status_counts"]
    assert counts["optimal"] + counts["skipped"] == sum(counts.values())
    tr = pd.read_csv(tmp_path / "variants" / "dynamic_fault" / "trace.csv")
    assert (tr["controller.output_slack"] == 0).all()
    scn = load_scenario("examples/paper_small_bump.toml")
    v = next(v for v in scn.variants if v.name == "dynamic_fault")
    model = quarter_car_lpv(scn.model_parameters, scn.Ts, v.settings.beta,
                            sensor_matrix(v.sensors))
    xhat = tr[[f"controller.xhat[{i}]" for i in range(1, 5)]].to_numpy()
    u = tr["controller.u"].to_numpy()
    new = tr["controller.mpc_status"].to_numpy() == STATUS_CODES["optimal"]
    predicted = np.max([np.abs(xhat @ A[2] + u * B[2, 0]) for A, B in zip(model.A, model.B)],
                       axis=0)
    assert new.sum() > 300 and predicted[new].max() <= 0.04 * (1 + 1e-6)
    assert np.abs(tr["controller.xhat[3]"]).max() < 0.04 + 2e-3
    assert np.abs(tr["plant.x3"]).max() < 0.04 + 2e-3
