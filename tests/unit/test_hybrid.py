"""The hybrid MPC (orftpc_cosim.control.hybrid): its gains against the full problem's
certificate, the full online MPC, its library and its settings."""

from concurrent.futures import Future

import numpy as np
import pytest

from orftpc_cosim.control.hybrid import LEAD, HybridMPC, Library, extrapolated
from orftpc_cosim.control.lmi import certificate_margin, certified_bounds
from orftpc_cosim.control.offline import geometric_states
from orftpc_cosim.control.online import RobustMPC
from orftpc_cosim.control.settings import ORFTPCSettings
from orftpc_cosim.control.solution import Candidate
from orftpc_cosim.errors import SettingError
from orftpc_cosim.model.lpv import QUARTER_CAR_SX, quarter_car_lpv
from orftpc_cosim.model.quarter_car import QuarterCarParameters

X1 = np.array([-0.025, 0.94, -0.052, 0.2]) / QUARTER_CAR_SX


def model():
    return quarter_car_lpv(QuarterCarParameters(), 0.01).normalized(QUARTER_CAR_SX, [1500.0],
                                                                    [1.0], [1.0, 1.0])


def full_mpc(soft: bool) -> RobustMPC:
    m = model()
    out = [(np.array([0.0, 0.0, QUARTER_CAR_SX[2], 0.0]), 0.04)] if soft else None
    return RobustMPC(list(zip(m.A, m.B)), 115.0 * np.eye(4), 15.0 * np.eye(1), 1.0,
                     solver="ipm", output_constraints=out)


def closed_loop(mpc, samples: int = 60):
    """The polytopic model driven by ``mpc`` from a state the offline levels do not contain
    (their signs flipped), the vertex weight swept: each sample's state, solution and the
    hybrid MPC's combination ``lambda``, before the next sample."""
    m = model()
    x = 0.6 * X1 * np.array([1.0, -1.0, -1.0, 1.0])
    for k in range(samples):
        th = 0.5 + 0.5 * np.sin(0.3 * k)
        sol = mpc.solve(x)
        yield x, sol, getattr(mpc, "lam", np.zeros(0))  # checked before the next sample
        A = th * m.A[0] + (1 - th) * m.A[1]
        B = th * m.B[0] + (1 - th) * m.B[1]
        x = A @ x + B @ sol.u


@pytest.fixture(scope="module", params=[False, True], ids=["hard", "soft"])
def hybrid(request):
    return HybridMPC(full_mpc(request.param), geometric_states(X1, 10, 0.7), size=24)


def test_every_reduced_gain_passes_the_full_problems_certificate(hybrid):
    """Certified by construction: each sample's combination of library entries, written as a
    candidate of the full problem at that state (scaled to the unit state), passes the
    full problem's own certificate (:func:`~orftpc_cosim.control.lmi.certificate_margin`,
    every LMI of the online MPC by its eigenvalues), which the hybrid MPC never calls."""
    lib, p = hybrid.library, hybrid.full.p
    reduced = 0
    for x, sol, lam in closed_loop(hybrid):
        if sol.path != "reduced":
            continue
        reduced += 1
        s = float(np.linalg.norm(x))

        def comb(a, lam=lam):
            return np.tensordot(lam, a[:len(lam)], 1)

        Zo = np.diag(comb(lib.W)) if p.nz else None
        over = np.maximum(comb(lib.W) - 1.0, 0.0) / s**2 if hybrid.soft else None
        c = Candidate("solved", comb(lib.gamma) / s**2, comb(lib.X) / s**2,
                      comb(lib.Y) / s**2, [comb(lib.M[:, r]) / s**2 for r in range(2)],
                      np.diag(comb(lib.U)), Zo=None if Zo is None else Zo / s**2, sigma=over)
        assert certificate_margin(p, c, x / s, s, certified_bounds(p, s, over)) >= 0
        np.testing.assert_allclose(sol.F, np.linalg.solve(c.X.T, c.Y.T).T, rtol=1e-9)
        assert sol.gamma == pytest.approx(comb(lib.gamma), rel=1e-12)
        assert np.all(np.abs(sol.u) <= 1.0)
    assert reduced >= 40


def test_the_reduced_cost_bound_is_never_below_the_full_optimum(hybrid):
    """A combination is one feasible point of the full problem at the state: its cost bound
    is at least the full online MPC's optimum there (to the latter's tightening)."""
    full, checked = full_mpc(hybrid.soft), 0
    for x, sol, _ in closed_loop(hybrid, 30):
        if sol.path == "reduced":
            assert sol.gamma >= full.solve(x).gamma * (1 - 1e-3)
            checked += 1
    assert checked >= 20


def test_with_period_one_it_is_the_full_online_mpc():
    """``period = 1``: every sample is a full solve, and ``u`` is the online MPC's (the
    central-path selection: where it was warm-started does not matter)."""
    h = HybridMPC(full_mpc(False), geometric_states(X1, 5, 0.7), period=1)
    ref = full_mpc(False)
    for x, sol, _ in closed_loop(h, 20):
        assert sol.path == "ipm"
        np.testing.assert_allclose(sol.u, ref.solve(x).u, rtol=1e-6, atol=1e-9)
    assert h.triggers["period"] == 20 and h.paths["reduced"] == 0


def test_the_library_replaces_the_entry_unused_for_longest():
    """Full, the library replaces the entry whose last use is oldest; ``Zhat`` is stored as
    it is, the other matrices times ``s^2`` (the unscaled problem's)."""
    lib = Library(2, 2, 1, 0, 1)

    def cand(g):
        return Candidate("solved", g, np.eye(2), np.ones((1, 2)), [g * np.eye(2)],
                         np.full((1, 1), 0.5))

    assert lib.add(cand(1.0), 2.0, now=1) == 0 and lib.add(cand(2.0), 1.0, now=2) == 1
    lib.used[0] = 5  # entry 0 was used since
    assert lib.add(cand(3.0), 1.0, now=6) == 1 and lib.count == 2
    np.testing.assert_allclose(lib.gamma, [4.0, 3.0])
    np.testing.assert_allclose(lib.M[0, 0], 4.0 * np.eye(2))
    np.testing.assert_allclose(lib.U[:, 0], [0.5, 0.5])


@pytest.mark.parametrize("kwargs, expected", [
    (dict(period=0), "hybrid period = 0; expected an integer >= 1"),
    (dict(ratio=0.5), "hybrid ratio = 0.5; expected a number >= 1"),
    (dict(size=3), "hybrid size = 3; expected an integer >= the 5 design states"),
    (dict(tol=2.0), "hybrid tol = 2.0; expected a number in (0, 1)"),
    (dict(iterations=-1), "hybrid iterations = -1; expected an integer >= 0"),
])
def test_bad_arguments_name_what_is_wrong(kwargs, expected):
    with pytest.raises(SettingError, match=expected.replace("(", r"\(").replace(")", r"\)")):
        HybridMPC(full_mpc(False), geometric_states(X1, 5, 0.7), **kwargs)


def test_a_disturbance_row_is_refused():
    """The disturbance row is not homogeneous in the LMIs' matrices: combinations would not
    be certified, so the hybrid MPC refuses it (and the settings say so)."""
    m = model()
    full = RobustMPC(list(zip(m.A, m.B, m.D)), 115.0 * np.eye(4), 15.0 * np.eye(1), 1.0,
                     disturbance_weight=1.0)
    with pytest.raises(SettingError, match="disturbance row is not homogeneous"):
        HybridMPC(full, geometric_states(X1, 5, 0.7))
    s = ORFTPCSettings(mpc="hybrid", offline_state=[-0.025, 0.94, -0.052, 0.2],
                       disturbance_weight=1.0)
    assert any("disturbance_weight is set with mpc = 'hybrid'" in p for p in s.problems())


def test_settings_need_the_offline_state_and_sane_hybrid_values():
    s = ORFTPCSettings(mpc="hybrid", hybrid_period=0, hybrid_ratio=0.9, hybrid_size=5,
                       hybrid_iterations=-1)
    problems = "\n".join(s.problems())
    assert "offline_state = None is invalid; expected 4 finite numbers, not all zero " \
           "(required with mpc = 'hybrid')" in problems
    assert "hybrid_period = 0 is invalid; expected an integer in [1, 1000000]" in problems
    assert "hybrid_ratio = 0.9 is invalid" in problems
    assert "hybrid_size = 5 is invalid; expected an integer in [20, 10000]" in problems
    assert "hybrid_iterations = -1 is invalid; expected an integer in [0, 1000]" in problems
    assert not ORFTPCSettings(hybrid_size=5).problems()  # only checked against the levels


def test_a_full_solve_in_parts_joins_the_library_as_the_full_solve_would():
    """``iterations = 3``: a full solve the ratio, the period or a relaxation asks for runs
    three interior-point steps per sample beside the reduced solve, which gives the sample's
    gain; the entry it adds is the full online MPC's solution at the state it was started
    at (the central path's point, however its steps were divided)."""
    h = HybridMPC(full_mpc(False), geometric_states(X1, 10, 0.7), size=24, iterations=3)
    ref = full_mpc(False)
    pending, count, checked, reduced = None, h.library.count, 0, 0
    for x, sol, _ in closed_loop(h, 40):
        reduced += sol.path == "reduced"
        if h.library.count > count and sol.path == "reduced":  # a job ended this sample
            want = ref.solve(pending if pending is not None else x)
            assert h.library.gamma[h.library.count - 1] == pytest.approx(want.gamma, rel=1e-6)
            checked += 1
        count, pending = h.library.count, (h.job[0] if h.job is not None else None)
    assert checked >= 2 and reduced >= 36


class Inline:
    """An executor that runs each job at once, in the caller's thread: the worker that
    always keeps pace."""

    def submit(self, fn, *args):
        from concurrent.futures import Future

        f = Future()
        f.set_result(fn(*args))
        return f


def linear_states(samples: int = 40):
    """States on a straight line through the levels' region: the extrapolation
    ``2 x_k - x_(k-1)`` is then the next state itself."""
    a, b = 0.6 * X1 * np.array([1.0, -1.0, -1.0, 1.0]), -0.02 * X1
    return [a + k * b for k in range(samples)]


@pytest.mark.parametrize("soft", [False, True], ids=["hard", "soft"])
def test_ahead_the_run_is_the_same_to_the_bit_whether_the_worker_kept_pace(soft):
    """``ahead=True``: a worker thread that ran while the caller slept, one the samples
    waited for, and one run inline give the same gains and the same library, bit for bit
    (what it computes depends on the states alone); every gain is the reduced problem's
    but where it has no point."""
    import time

    runs = []
    for mode in ("slept", "waited", "inline"):
        h = HybridMPC(full_mpc(soft), geometric_states(X1, 10, 0.7), size=24, period=5,
                      ahead=True)
        if mode == "inline":
            h._worker = Inline()
        gains = []
        for _x, sol, _ in closed_loop(h, 50):
            gains.append(sol.F.copy())
            assert sol.path == "reduced" or h.triggers["infeasible"]
            if mode == "slept":
                time.sleep(0.02)  # the worker ends before the next sample
        h.wait()
        runs.append((gains, h.library.gamma.copy(), h.library.M.copy(), dict(h.triggers)))
    for other in runs[1:]:
        assert all(np.array_equal(a, b) for a, b in zip(runs[0][0], other[0]))
        assert np.array_equal(runs[0][1], other[1]) and np.array_equal(runs[0][2], other[2])
        assert runs[0][3] == other[3]
    assert sum(runs[0][3].values()) >= 3  # full solves did run ahead


def test_ahead_a_full_solve_runs_at_the_extrapolated_state_it_is_planned_for():
    """On states along a line the extrapolation is exact: the entry a sample adopts is the
    full online MPC's solution at that sample's state, planned :data:`LEAD` samples before,
    and the sample's reduced cost bound is then at most that solution's (it is one of the
    combinations)."""
    h = HybridMPC(full_mpc(False), geometric_states(X1, 10, 0.7), size=48, ratio=1.0,
                  ahead=True)
    ref = full_mpc(False)
    checked = 0
    for k, x in enumerate(linear_states()):
        count = h.library.count
        sol = h.solve(x)
        # planned at sample k - LEAD, from the second sample on: two states to go by
        if k > LEAD and h.library.count > count:
            want = ref.solve(x)
            assert h.library.gamma[h.library.count - 1] == pytest.approx(want.gamma, rel=1e-6)
            assert sol.gamma <= want.gamma * (1 + 1e-6)
            checked += 1
    h.wait()
    assert checked >= 2


def test_the_extrapolation_is_exact_on_a_parabola_and_falls_back_to_a_line():
    """:func:`extrapolated`: from three states on a parabola ``a + b j + c j^2`` it gives the
    parabola's state ``L`` samples on, for every lead; from two, the line's; from one, the
    state itself."""
    a, b, c = np.array([0.1, -0.2, 0.3, 0.05]), np.array([0.01, 0.02, -0.03, 0.0]), \
        np.array([-0.004, 0.001, 0.002, 0.003])

    def at(j):
        return a + b * j + c * j * j

    for lead in (1, 2, 3):
        got = extrapolated([at(5.0), at(4.0), at(3.0)], lead)
        np.testing.assert_allclose(got, at(5.0 + lead), rtol=0, atol=1e-15)
        np.testing.assert_allclose(extrapolated([a + 5 * b, a + 4 * b], lead),
                                   a + (5 + lead) * b, rtol=0, atol=1e-15)
    assert np.array_equal(extrapolated([a], 2), a)


def test_ahead_a_caller_that_reuses_its_state_array_gets_the_same_gains():
    """The states kept for the extrapolation are copies: a caller that writes each state
    into the same array (an observer's buffer) gets the gains of one that passes new
    arrays."""
    runs = []
    for reuse in (False, True):
        h = HybridMPC(full_mpc(False), geometric_states(X1, 10, 0.7), size=24, period=3,
                      ahead=True)
        h._worker = Inline()
        buf, gains = np.zeros(4), []
        for x in linear_states(20):
            if reuse:
                buf[:] = x
            gains.append(h.solve(buf if reuse else x.copy()).F.copy())
        h.wait()
        runs.append(gains)
    assert all(np.array_equal(a, b) for a, b in zip(*runs))


def test_ahead_a_copy_waits_for_the_worker_and_goes_on_alike():
    """A copy (pickling, deepcopy) of a hybrid MPC running ahead waits for its worker, keeps
    no thread, and from there gives the same gains as the original."""
    import copy

    h = HybridMPC(full_mpc(False), geometric_states(X1, 10, 0.7), size=24, ahead=True)
    xs = linear_states(30)
    for x in xs[:10]:
        h.solve(x)
    twin = copy.deepcopy(h)
    assert twin._worker is None and not any(isinstance(p, Future) for _, p in twin._plans)
    for x in xs[10:]:
        assert np.array_equal(h.solve(x).F, twin.solve(x).F)


def test_ahead_is_not_with_solves_in_parts():
    with pytest.raises(SettingError, match="hybrid ahead with iterations = 2; expected "
                                           "iterations = 0"):
        HybridMPC(full_mpc(False), geometric_states(X1, 5, 0.7), iterations=2, ahead=True)
    problems = "\n".join(ORFTPCSettings(hybrid_ahead=True, hybrid_iterations=2).problems())
    assert "hybrid_ahead = true with hybrid_iterations = 2; expected hybrid_iterations = 0" \
        in problems
    assert "hybrid_ahead = 'yes' is invalid; expected true or false" in "\n".join(
        ORFTPCSettings(hybrid_ahead="yes").problems())


def test_the_controller_block_waits_for_the_worker_when_the_run_ends():
    """The controller slave's ``terminate`` waits for the hybrid MPC's worker looking ahead:
    no job outlives the run (the master and the exported FMUs call it)."""
    from orftpc_cosim.blocks.controller import ORFTPCController
    from orftpc_cosim.control.orftpc import ORFTPC

    h = HybridMPC(full_mpc(False), geometric_states(X1, 10, 0.7), size=24, period=1,
                  ahead=True)
    block = ORFTPCController("controller", ORFTPC(model(), None, h, ORFTPCSettings()))
    block.set_inputs({f"x[{i + 1}]": float(v) for i, v in enumerate(0.5 * X1 *
                                                                    QUARTER_CAR_SX)})
    # period 1: a full solve is running ahead, for the sample after next
    assert [(k, isinstance(p, Future)) for k, p in h._plans] == [(1 + LEAD, True)]
    block.terminate()
    assert [(k, p.due) for k, p in h._plans] == [(1 + LEAD, "period")]
    block.terminate()  # safe twice


def test_no_sample_compiles_anything(hybrid):
    """The compiled reduced solve and per-sample checks are compiled (or loaded) when the
    hybrid MPC is built, for the types every sample passes: a strided state (a column of a
    Fortran-ordered array, a row of a trace) is made contiguous first. Before, such a state
    compiled another specialization of both inside a sample (14.6 s with a cold cache)."""
    from orftpc_cosim.control import reduced

    before = (len(reduced.reduced_solve.signatures), len(reduced.combination.signatures))
    assert before[0] >= 1 and before[1] >= 1
    states = np.asfortranarray(np.array([0.3 * X1, -0.2 * X1, 0.1 * X1]))
    assert not states[0].flags.c_contiguous
    for x in states:
        hybrid.solve(x)
    after = (len(reduced.reduced_solve.signatures), len(reduced.combination.signatures))
    assert after == before
