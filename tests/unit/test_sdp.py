"""Well-posed LMI designs (orftpc_cosim.sdp): the selected point is the central-path point of
its definition, unique where the optimum is flat, and it does not move with the data's
rounding."""

from dataclasses import replace

import cvxpy as cp
import numpy as np
import pytest

from orftpc_cosim.errors import InfeasibleLMIError, SettingError
from orftpc_cosim.estimation import design
from orftpc_cosim.estimation.design import ObserverWeights, design_observer
from orftpc_cosim.model.lpv import QUARTER_CAR_SX, quarter_car_lpv
from orftpc_cosim.model.quarter_car import QuarterCarParameters
from orftpc_cosim.sdp import SymmetricVariable, solve_well_posed


@pytest.mark.parametrize("delta", [1e-3, 1e-2])
def test_a_flat_optimum_gives_the_central_path_point_in_closed_form(delta):
    """min g s.t. g >= 1, [[1, v], [v, 1]] >= 0: every |v| <= 1 is optimal. The barrier
    g/tau - log(g - 1) - log(1 - v^2) is least at v = 0, g = 1 + tau, and nu = 3 with
    3 tau = delta g gives g = 3 / (3 - delta)."""
    g, v, w = cp.Variable(), cp.Variable(), cp.Variable()
    cons = [g - 1 >= 0, cp.bmat([[1, v], [v, 1]]) >> 0]
    sel = solve_well_posed(g + 0 * w, cons, "flat", delta=delta)
    assert v.value == pytest.approx(0.0, abs=1e-9)
    assert g.value == pytest.approx(3.0 / (3.0 - delta), rel=1e-9)
    assert w.value == pytest.approx(0.0, abs=1e-12)  # seen by no constraint: fixed at zero
    assert sel.lower_bound <= 1.0 + 1e-9 <= sel.value


def test_infeasible_lmis_are_refused_with_the_design_named():
    g = cp.Variable()
    with pytest.raises(InfeasibleLMIError, match="toy"):
        solve_well_posed(g, [g - 1 >= 0, 0.5 - g >= 0], "toy")
    with pytest.raises(SettingError, match="delta"):
        solve_well_posed(g, [g - 1 >= 0], "toy", delta=1.5)


def test_a_symmetric_variable_is_symmetric():
    S = SymmetricVariable(3)
    S.var.value = np.arange(6.0)
    np.testing.assert_array_equal(S.value, S.value.T)


def _model(scale=1.0, rng=None, sx=QUARTER_CAR_SX, **parameters):
    m = quarter_car_lpv(QuarterCarParameters(Ns=2e5, **parameters), 0.01, 0.2,
                        np.array([[0, 0, 1.0, 0], [0, 0, 0, 1.0]]))
    Sy = [np.max(np.abs(r) * np.array(sx)) for r in m.C]
    m = m.normalized(sx, [1500.0], [1.0], Sy)
    if rng is None:
        return m

    def p(M):
        return M * (1.0 + 1e-12 * rng.standard_normal(M.shape))

    return replace(m, A=[p(a) for a in m.A], B=[p(b) for b in m.B], D=[p(d) for d in m.D],
                   C=p(m.C))


def test_the_dynamic_fault_observer_does_not_move_with_the_rounding_of_its_data():
    """The paper scenario's dynamic-fault design, solved on data perturbed by 1e-12
    (relative, two draws): gains and gamma agree to 1e-8, every block holds with a margin,
    and gamma lies within 1 / (1 - delta) of Clarabel's own least gamma, solved
    independently."""
    w = ObserverWeights(fault_increment=[10.0, 0.001], noise=0.1)
    a = design_observer(_model(rng=np.random.default_rng(1)), "dynamic-fault", w)
    b = design_observer(_model(rng=np.random.default_rng(2)), "dynamic-fault", w)
    for La, Lb in zip(a.L, b.L):
        np.testing.assert_allclose(La, Lb, rtol=0, atol=1e-8 * np.max(np.abs(La)))
    assert a.gamma == pytest.approx(b.gamma, rel=1e-8)
    assert a.status == "optimal" and a.margin > 0
    delta = design.OBSERVER_DELTA
    assert a.gamma_lower <= a.gamma <= a.gamma_lower / (1 - delta) * (1 + 1e-9)
    # Clarabel's least gamma in method.md's form (mu = gamma^2), solved independently and
    # accurate to about 2e-4 here ("inaccurate"): the selection is within delta of it
    m = _model()
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(design, "solve_well_posed", None)  # the method.md form never calls it
        ref = _reference_gamma(m, w)
    assert ref * (1 - 2e-4) <= a.gamma <= ref / (1 - delta) * (1 + 2e-4)


def _reference_gamma(m, w):
    """The least gamma of the dynamic-fault LMI by one Clarabel solve of method.md's form."""
    aug = design.dynamic_fault_matrices(m)
    nx, ny = m.nx, m.ny
    W = np.diag([w.road] + list(w.fault_increment))
    Bd = [np.hstack([d @ W, np.zeros((nx + ny, ny))]) for d in aug["D"]]
    Dv = np.hstack([np.zeros((ny, 1 + ny)), w.noise * np.eye(ny)])
    Cz = np.hstack([np.eye(nx), np.zeros((nx, ny))])
    return design.observer_gains(aug["A"], aug["C"], Bd, Cz, Dv=Dv, delta=None).gamma


def test_a_design_whose_barrier_reaches_the_rounding_floor_ends_there():
    """A point of examples/tuning.toml (tire-deflection scale 0.005, noise weight 1): the
    final Newton solve reaches the accuracy its system allows (a decrement of 1.1e-10) and
    its steps stop changing the barrier. Such a step is no decrease: the solve ends there
    (it used to accept the unchanged value as one, and stalled for 500 steps into "did not
    converge"). The design is certified and, on data perturbed by 1e-12, its gains agree to
    1e-8 and its gamma to 1e-9: the point still does not move with rounding."""
    w = ObserverWeights(fault_increment=[10.0, 0.001], noise=1.0)
    sx = (0.005, 0.1, 0.01, 0.1)
    a = design_observer(_model(rng=np.random.default_rng(1), sx=sx), "dynamic-fault", w)
    b = design_observer(_model(rng=np.random.default_rng(2), sx=sx), "dynamic-fault", w)
    assert a.status == "optimal" and a.margin > 0
    for La, Lb in zip(a.L, b.L):
        np.testing.assert_allclose(La, Lb, rtol=0, atol=1e-8 * np.max(np.abs(La)))
    assert a.gamma == pytest.approx(b.gamma, rel=1e-9)


def test_a_design_whose_barrier_rounds_above_its_decrement_takes_full_newton_steps():
    """A point of examples/validation.toml (body mass 875.7 kg) with tire-deflection scale
    0.0018, body-velocity scale 0.05 and noise weight 0.05: near the minimizer the rounding
    of the barrier's value (about 5e-6 of 9.4e3) exceeds the decrease a Newton step makes
    (half the decrement, 1.1e-6), so a line search on it found no step and whether the
    design stopped with "did not converge in 3 steps (decrement 2.28e-06)" depended on the
    data's rounding (it did on the exact data and on one of three 1e-12 perturbations).
    Within lambda <= 1/4 the full step needs no line search (self-concordance,
    sdp._newton). On the exact data and on three perturbations the design is certified,
    its gains agree to 1e-8 and its gamma to 1e-9, and gamma lies within 1 / (1 - delta) of
    Clarabel's least gamma, solved independently."""
    w = ObserverWeights(fault_increment=[10.0, 0.001], noise=0.05)
    sx = (0.0018, 0.1, 0.01, 0.05)
    a, *others = [design_observer(_model(rng=rng, sx=sx, ms=875.7), "dynamic-fault", w)
                  for rng in (None, *(np.random.default_rng(k) for k in (1, 2, 3)))]
    assert a.status == "optimal" and a.margin > 0
    for b in others:
        assert b.status == "optimal" and b.margin > 0
        for La, Lb in zip(a.L, b.L):
            np.testing.assert_allclose(La, Lb, rtol=0, atol=1e-8 * np.max(np.abs(La)))
        assert a.gamma == pytest.approx(b.gamma, rel=1e-9)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(design, "solve_well_posed", None)  # the method.md form never calls it
        ref = _reference_gamma(_model(sx=sx, ms=875.7), w)
    assert ref * (1 - 2e-4) <= a.gamma <= ref / (1 - design.OBSERVER_DELTA) * (1 + 2e-4)
