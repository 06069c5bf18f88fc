"""CompiledProblem (orftpc_cosim/compiled.py) against cvxpy's own solve of the same program:
parameters in the constant vector and in the matrix (one sparsity pattern for all), a
quadratic objective, and the refusal of a parameter that enters the objective."""

import cvxpy as cp
import numpy as np
import pytest

from orftpc_cosim.compiled import CompiledProblem
from orftpc_cosim.errors import SettingError


def program():
    """A least-squares program with a parameter in the right-hand side (``b``), two in the
    matrix (``r``: a scheduling-like weight on two rows of constraints), a cone and bounds."""
    x, z = cp.Variable(4), cp.Variable(2)
    b, r = cp.Parameter(2), cp.Parameter(2)
    M = np.array([[1.0, 2.0, 0.0, -1.0], [0.5, -1.0, 3.0, 0.0]])
    N = np.array([[0.0, 1.0, 1.0, 1.0], [2.0, 0.0, -1.0, 0.5]])
    cons = [z == r[0] * (M @ x) + r[1] * (N @ x) + b, cp.abs(x) <= 1.0,
            cp.sum_squares(x[:2]) <= 0.5]
    prob = cp.Problem(cp.Minimize(cp.sum_squares(z - 1.0) + 0.1 * cp.sum_squares(x)
                                  + cp.sum(x)), cons)
    return prob, x, b, r


@pytest.mark.parametrize("seed", range(4))
def test_the_compiled_program_solves_as_cvxpy_does_at_every_parameter(seed):
    prob, x, b, r = program()
    compiled = CompiledProblem(prob, [b, r])
    rng = np.random.default_rng(seed)
    b.value, r.value = rng.normal(size=2), rng.uniform(0.0, 1.0, size=2)
    prob.solve(solver="CLARABEL")
    sol = compiled.solve(np.concatenate([b.value, r.value]))
    assert sol.status == "Solved" and prob.status == "optimal"
    np.testing.assert_allclose(compiled.value(x, sol.x), x.value, atol=1e-7)
    assert compiled.objective(sol.x) == pytest.approx(prob.value, rel=1e-7)
    # A(p) is the matrix cvxpy builds at p, on one pattern
    A, _ = compiled.data(np.concatenate([b.value, r.value]))
    assert A.has_sorted_indices and A.shape == compiled.A0.shape


@pytest.mark.parametrize("objective", [lambda x, w: w * cp.sum_squares(x) + cp.sum(x),
                                       lambda x, w: cp.sum_squares(x) + w * cp.sum(x),
                                       lambda x, w: cp.sum_squares(x) + w])
def test_a_parameter_in_the_objective_is_refused_by_name(objective):
    """The compiled objective is fixed: a parameter in its quadratic, linear or constant
    part would be silently held at zero."""
    x, w = cp.Variable(2), cp.Parameter(nonneg=True, name="w")
    prob = cp.Problem(cp.Minimize(objective(x, w)), [cp.abs(x) <= 1])
    with pytest.raises(SettingError, match="parameter 'w' enters the objective; expected it "
                                           "in the constraints only"):
        CompiledProblem(prob, [w])
