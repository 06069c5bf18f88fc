"""Observers (method.md section 4) and the LMI synthesis (5.1)."""

import numpy as np
import pytest

from orftpc_cosim.errors import DimensionError, InfeasibleLMIError
from orftpc_cosim.estimation.descriptor import DescriptorObserver, descriptor_matrices
from orftpc_cosim.estimation.design import (
    ObserverWeights,
    common_lyapunov_exists,
    design_observer,
    observer_gains,
)
from orftpc_cosim.estimation.dynamic_fault import DynamicFaultObserver, dynamic_fault_matrices
from orftpc_cosim.estimation.virtual import VirtualObserver
from orftpc_cosim.model.lpv import QUARTER_CAR_SX, LPVModel, quarter_car_lpv, stroke_weights, zoh
from orftpc_cosim.model.quarter_car import QuarterCarParameters, continuous_matrices

RNG = np.random.default_rng(0)


def normalized_model(C=None, Ns=2e5):
    m = quarter_car_lpv(QuarterCarParameters(Ns=Ns), 0.01, 0.2, C)
    Sy = [np.max(np.abs(r) * np.array(QUARTER_CAR_SX)) for r in m.C]
    return m.normalized(QUARTER_CAR_SX, [1500.0], [1.0], Sy)


@pytest.mark.parametrize("ny", [1, 2, 3])
def test_descriptor_identity(ny):
    C = RNG.standard_normal((ny, 4))
    dm = descriptor_matrices(C)
    np.testing.assert_allclose(dm["T1"] @ dm["E1"] + dm["T2"] @ dm["E2"], np.eye(4 + ny),
                               atol=1e-14)


def test_zoh_matches_closed_form_for_a_scalar():
    A, B = np.array([[-2.0]]), np.array([[3.0]])
    Ad, Bd = zoh(A, B, 0.1)
    assert Ad[0, 0] == pytest.approx(np.exp(-0.2))
    assert Bd[0, 0] == pytest.approx(3.0 / 2.0 * (1 - np.exp(-0.2)))


def test_lpv_vertices_and_weights():
    p = QuarterCarParameters()
    m = quarter_car_lpv(p, 0.01, 0.2)
    A2c = continuous_matrices(p, 0.04)[0]
    assert A2c[1, 2] == pytest.approx((p.ks + p.Ns * 0.04) / p.mus)
    assert A2c[3, 2] == pytest.approx(-(p.ks + p.Ns * 0.04) / p.ms)
    w = stroke_weights(0.2)
    np.testing.assert_allclose(w([0, 0, 0.1, 0]), [0.75, 0.25])
    np.testing.assert_allclose(w([0, 0, 0.5, 0]), [0.0, 1.0])
    np.testing.assert_allclose(m.at([0.75, 0.25])[0], 0.75 * m.A[0] + 0.25 * m.A[1])


def test_real_observer_reproduces_virtual_observer():
    """Fed the same data, eq. 9 (typos fixed) equals eq. 7 to 1e-10, scheduled gains too."""
    m = normalized_model()
    L = [RNG.standard_normal((6, 2)) * 0.1 for _ in range(2)]
    for preview in (False, True):
        real = DescriptorObserver(m, L, preview=preview)
        y = RNG.standard_normal((101, 2))
        virt = VirtualObserver(m, L, preview=preview, eta0=real.V + real.dm["T2"] @ y[0])
        u = w = None
        for k in range(100):
            est = real.make_step(y[k], u, w)
            np.testing.assert_allclose(np.r_[est.x, est.f], virt.eta, atol=1e-10)
            u, w = RNG.standard_normal(1), RNG.standard_normal(1)
            virt.advance(u, y[k], y[k + 1], w, est.rho)


def test_descriptor_error_is_block_triangular_with_open_loop_state_error():
    """In z = [e_x; E2 e] the error matrix is [[A, -L1], [0, -(C L1 + L2)]]: e_x ignores L."""
    m = normalized_model()
    dm = descriptor_matrices(m.C)
    L = RNG.standard_normal((6, 2))
    Acal = dm["T1"] @ np.hstack([m.A[0], np.zeros((4, 2))]) - L @ dm["E2"]
    Tz = np.vstack([dm["E1"], dm["E2"]])
    Z = Tz @ Acal @ np.linalg.inv(Tz)
    np.testing.assert_allclose(Z[:4, :4], m.A[0], atol=1e-12)
    np.testing.assert_allclose(Z[:4, 4:], -L[:4], atol=1e-12)
    np.testing.assert_allclose(Z[4:, :4], 0, atol=1e-12)
    np.testing.assert_allclose(Z[4:, 4:], -(m.C @ L[:4] + L[4:]), atol=1e-12)


def _check_certificate(design, A, C, B, Cz, Dv, lam):
    """Re-check every block matrix by eigenvalues, independently of the module."""
    n, nv, nz = A[0].shape[0], B[0].shape[1], Cz.shape[0]
    for r in range(len(A)):
        assert np.all(np.linalg.eigvalsh(design.P[r]) > 0)
        for j in range(len(A)):
            G, H, P = design.G, design.H, design.P
            M = np.block([
                [P[j] - G - G.T, G @ A[r] - H[r] @ C, G @ B[r] - H[r] @ Dv, np.zeros((n, nz))],
                [(G @ A[r] - H[r] @ C).T, -lam ** 2 * P[r], np.zeros((n, nv)), Cz.T],
                [(G @ B[r] - H[r] @ Dv).T, np.zeros((nv, n)), -design.gamma ** 2 * np.eye(nv),
                 np.zeros((nv, nz))],
                [np.zeros((nz, n)), Cz, np.zeros((nz, nv)), -np.eye(nz)]])
            assert np.max(np.linalg.eigvalsh(0.5 * (M + M.T))) < 0
        # the certified gain: G^-1 H_r, and every vertex error matrix contracts
        np.testing.assert_allclose(design.L[r], np.linalg.solve(G, H[r]), atol=1e-9)
        assert np.max(np.abs(np.linalg.eigvals(A[r] - design.L[r] @ C))) < lam + 1e-9


def test_dynamic_fault_observer_gains_are_certified():
    m = normalized_model()
    d = design_observer(m, "dynamic-fault", ObserverWeights(fault_increment=[10.0, 0.001],
                                                            noise=0.1, decay=1.0))
    assert d.margin > 0 and np.isfinite(d.gamma)
    aug = dynamic_fault_matrices(m)
    W = np.diag([1.0, 10.0, 0.001])
    B = [np.hstack([dd @ W, np.zeros((6, 2))]) for dd in aug["D"]]
    Dv = np.hstack([np.zeros((2, 3)), 0.1 * np.eye(2)])
    Cz = np.hstack([np.eye(4), np.zeros((4, 2))])
    _check_certificate(d, aug["A"], aug["C"], B, Cz, Dv, 1.0)


def test_decay_rate_bound_is_certified_on_a_small_system():
    A = [np.array([[0.9, 0.2], [0.0, 0.8]]), np.array([[0.9, 0.3], [0.0, 0.7]])]
    C = np.array([[1.0, 0.0]])
    B = [np.eye(2) * 0.1] * 2
    d = observer_gains(A, C, B, np.eye(2), decay=0.6)
    _check_certificate(d, A, C, B, np.eye(2), np.zeros((1, 2)), 0.6)


def test_descriptor_lmi_infeasible_when_open_loop_not_stable():
    """method.md 4.2: the descriptor observer's LMI needs a quadratically stable polytope."""
    A = [np.array([[1.05, 0.0], [0.0, 0.5]])]
    assert not common_lyapunov_exists(A)
    m = LPVModel(A=A, B=[np.ones((2, 1))], D=[np.ones((2, 1))], C=np.array([[0.0, 1.0]]),
                 Ts=0.01, weights=lambda x: np.array([1.0]))
    with pytest.raises(InfeasibleLMIError, match="descriptor observer LMI.*not quadratically"):
        design_observer(m, "descriptor", ObserverWeights())
    assert common_lyapunov_exists(normalized_model().A)


def test_dynamic_fault_observer_tracks_state_and_fault_with_unknown_input():
    """Linear model, fault random walk, unknown road: estimates converge (LMI-designed gains)."""
    m = normalized_model()
    d = design_observer(m, "dynamic-fault", ObserverWeights(fault_increment=[10.0, 0.001]))
    obs = DynamicFaultObserver(m, d.L)
    x, f = np.zeros(4), np.array([0.0, 0.0])
    errs, u = [], None
    for k in range(600):
        f = f + (np.array([0.05, 0.0]) if k == 100 else 0.0)
        y = m.C @ x + f
        est = obs.make_step(y, u)
        errs.append(np.linalg.norm(np.r_[est.x - x, est.f - f]))
        u = np.array([0.1 * np.sin(0.05 * k)])
        A, B, _ = m.at(est.rho)  # the plant follows the same scheduling: the model is exact
        x = A @ x + B @ u
    assert errs[99] < 1e-9 and errs[-1] < 1e-3 * max(errs)


def test_dimension_errors_name_the_argument():
    m = normalized_model()
    with pytest.raises(DimensionError, match=r"L\[0\] has the wrong number of rows"):
        DescriptorObserver(m, [np.zeros((5, 2))])
    with pytest.raises(DimensionError, match="vertex list is empty"):
        LPVModel(A=[], B=[], D=[], C=np.eye(1), Ts=0.01, weights=None)


def test_a_descriptor_design_warns_nothing():
    """No library warning reaches the user from the descriptor observer's design (warnings
    raised as errors here), and its selection is recorded as "optimal"."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        d = design_observer(normalized_model(np.array([[0, 0, 1.0, 0], [0, 0, 0, 1.0]])),
                            "descriptor", ObserverWeights())
    assert d.status == "optimal" and d.margin > 0


def _descriptor_error_system(m):
    """The descriptor observer's error system of method.md 5.1: ``A_r = T1 Abar_r``, the gain
    multiplying ``E2``, the road through ``T1 D_r``, ``z = e_x``."""
    dm = descriptor_matrices(m.C)
    nx, ny = m.nx, m.ny
    A = [dm["T1"] @ np.hstack([a, np.zeros((nx, ny))]) for a in m.A]
    B = [ObserverWeights().road * dm["T1"] @ d for d in m.D]
    Cz = np.hstack([np.eye(nx), np.zeros((nx, ny))])
    return dm, A, B, Cz


def test_the_descriptor_error_transfer_does_not_depend_on_the_gain():
    """From a zero error, e(k+1) = (T1 Abar - L E2) e + T1 D v gives the same e for every L
    (E2 T1 = 0 and E2 T1 Abar = 0: E2 e stays 0), and e = T1 e_x: simulated with a random
    gain (scaled so that E2 e's own dynamics -E2 L contract, else rounding grows) and with
    L = 0 on a random road, at either vertex."""
    m = normalized_model()
    dm, A, B, _ = _descriptor_error_system(m)
    v = RNG.standard_normal(200)
    gain = RNG.standard_normal((6, 2))
    gain *= 0.5 / np.max(np.abs(np.linalg.eigvals(dm["E2"] @ gain)))
    for r in range(2):
        runs = []
        for L in (np.zeros((6, 2)), gain):
            e, es = np.zeros(6), []
            for vk in v:
                e = (A[r] - L @ dm["E2"]) @ e + B[r][:, 0] * vk
                es.append(e)
            runs.append(np.array(es))
        np.testing.assert_allclose(runs[1], runs[0], rtol=0, atol=1e-12 * np.abs(runs[0]).max())
        np.testing.assert_allclose(runs[0], runs[0][:, :4] @ dm["T1"].T, atol=1e-15)


def test_the_descriptor_observers_estimate_does_not_depend_on_its_gain():
    """Eq. 9's ``Lcal = L + Acal T2`` is zero, so ``E2 V(k+1) = -E2 L E2 V(k)`` stays 0 from
    ``V(0) = 0``: fed the same random measurements, inputs and road, the observer with a
    gain (``-E2 L`` contracting) and with ``L = 0`` give the same estimates."""
    m = normalized_model()
    dm = descriptor_matrices(m.C)
    gain = RNG.standard_normal((6, 2))
    gain *= 0.5 / np.max(np.abs(np.linalg.eigvals(dm["E2"] @ gain)))
    with_gain = DescriptorObserver(m, [gain, 2 * gain / 3], preview=True)
    zero = DescriptorObserver(m, [np.zeros((6, 2))], preview=True)
    u = w = None
    for _ in range(300):
        y = RNG.standard_normal(2)
        a, b = with_gain.make_step(y, u, w), zero.make_step(y, u, w)
        scale = np.abs(np.r_[b.x, b.f]).max()
        np.testing.assert_allclose(np.r_[a.x, a.f], np.r_[b.x, b.f], rtol=0,
                                   atol=1e-12 * scale)
        u, w = RNG.standard_normal(1), RNG.standard_normal(1)


def test_the_descriptor_gain_zero_attains_the_least_gamma_of_every_gain():
    """method.md 5.1's LMI (one Clarabel solve of the least mu, every gain free) against the
    same LMI at L = 0 (the gain's row multiplied by zero): the same least gamma, to the
    solver's accuracy; the design's gamma, selected on the state error's LMI, lies within
    1 / (1 - delta) of it, its gains are zero and its certificate holds (re-checked)."""
    from types import SimpleNamespace

    from orftpc_cosim.estimation.design import OBSERVER_DELTA

    m = normalized_model()
    dm, A, B, Cz = _descriptor_error_system(m)
    free = observer_gains(A, dm["E2"], B, Cz, delta=None).gamma
    zero = observer_gains(A, np.zeros((2, 6)), B, Cz, delta=None).gamma
    assert zero == pytest.approx(free, rel=1e-6)
    d = design_observer(m, "descriptor", ObserverWeights())
    assert free * (1 - 1e-6) <= d.gamma <= free / (1 - OBSERVER_DELTA)
    assert all(np.all(L == 0) for L in d.L) and len(d.L) == 2
    state = SimpleNamespace(P=d.P, G=d.G, H=d.H, gamma=d.gamma,
                            L=[np.linalg.solve(d.G, h) for h in d.H])
    _check_certificate(state, list(m.A), np.zeros((2, 4)), list(m.D), Cz @ dm["T1"],
                       np.zeros((2, 1)), 1.0)


def test_the_descriptor_design_is_a_function_of_its_data():
    """Data perturbed by 1e-12 (relative, random) move the descriptor design's gamma by no
    more than 1e-8 and its margin (an eigenvalue at the selected point, to the accuracy the
    barrier's Newton solves reach) by no more than 1e-6 relative: no flat face amplifies
    rounding (the LMI's own point moved its gains by 1.2e-4 between two OpenBLAS kernels)."""
    m = normalized_model()
    base = design_observer(m, "descriptor", ObserverWeights())
    rng = np.random.default_rng(1)
    for _ in range(2):
        A = [a * (1 + 1e-12 * rng.standard_normal(a.shape)) for a in m.A]
        moved = design_observer(LPVModel(A=A, B=m.B, D=m.D, C=m.C, Ts=m.Ts,
                                         weights=m.weights), "descriptor", ObserverWeights())
        assert moved.gamma == pytest.approx(base.gamma, rel=1e-8)
        assert moved.margin == pytest.approx(base.margin, rel=1e-6)


def _recession(A, C, B, Dv, Cz, decay):
    """The direction ``(dP_r, dG, dH_r)``, entries in [-1, 1], that makes the linear part of
    every bounded-real block (method.md 5.1, ``gamma`` held) most negative while staying
    negative semidefinite, with ``dP_r >= 0``: its trace sum, and the direction."""
    import cvxpy as cp

    from orftpc_cosim.estimation import design
    from orftpc_cosim.sdp import SymmetricVariable

    n, ny = A[0].shape[0], C.shape[0]
    dP = [SymmetricVariable(n).expr for _ in A]
    dG, dH = cp.Variable((n, n)), [cp.Variable((n, ny)) for _ in A]
    cons = [p >> 0 for p in dP] + [cp.abs(dG) <= 1] + [cp.abs(h) <= 1 for h in dH] + \
        [cp.abs(p) <= 1 for p in dP]
    blocks = []
    for r in range(len(A)):
        for j in range(len(A)):
            M = design._blocks(cp, design.ErrorSystem(A, B, C, Dv, np.zeros_like(Cz), decay),
                               design.Certificate(dP, dG, dH, 0.0), r, j)
            blocks.append(0.5 * (M + M.T))
            cons.append(blocks[-1] << 0)
    prob = cp.Problem(cp.Minimize(sum(cp.trace(M) for M in blocks)), cons)
    prob.solve(solver=cp.CLARABEL)
    assert prob.status == "optimal"
    return prob.value, [p.value for p in dP], dG.value, [h.value for h in dH]


def test_the_descriptor_lmi_leaves_its_gain_free_along_a_recession_direction():
    """Why the descriptor observer's gain is not taken from its LMI (docs/method.md 7.1), on
    the paper's model: the LMI (decay 1) has a direction ``D`` along which every block's
    linear part is negative semidefinite (to the solver's tolerance), ``dP >= 0`` and gamma
    unchanged. In exact arithmetic ``x + t D`` is then feasible for every ``t >= 0`` and the
    barrier decreases without bound: no central point exists. The gain ``G^-1 H`` of the
    LMI's own point is not constant along it: moving by the solution's own scale changes it
    far beyond rounding (2.7% on one machine; the bound asserted, 1e-4, holds for any
    direction of the face the solver may return)."""
    from orftpc_cosim.estimation import design

    m = normalized_model()
    dm, A, B, Cz = _descriptor_error_system(m)
    Dv = np.zeros((m.ny, 1))
    value, dP, dG, dH = _recession(A, dm["E2"], B, Dv, Cz, 1.0)
    assert value < -1.0
    assert min(np.linalg.eigvalsh(p).min() for p in dP) > -1e-6
    system = design.ErrorSystem(A, B, dm["E2"], Dv, np.zeros_like(Cz), 1.0)
    linear = [design._blocks(np, system, design.Certificate(dP, dG, dH, 0.0), r, j)
              for r in range(2) for j in range(2)]
    assert max(np.linalg.eigvalsh(0.5 * (M + M.T)).max() for M in linear) < 1e-6
    d = observer_gains(A, dm["E2"], B, Cz, delta=None)
    # dL/dt = G^-1 (dH - dG L) at the LMI's point, over the solution's scale
    rate = max(np.abs(np.linalg.solve(d.G, h - dG @ L)).max() / np.abs(L).max()
               for h, L in zip(dH, d.L))
    assert rate * np.abs(d.G).max() > 1e-4
