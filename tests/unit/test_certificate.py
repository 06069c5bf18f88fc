"""The compiled certificate (lmi.certificate_margin) against the LMIs as cvxpy assembles them
(lmi.mpc_lmis, the program's own writing) and numpy's eigenvalues, on every form of the
problem, at candidates that pass and candidates that fail."""

from dataclasses import replace

import cvxpy as cp
import numpy as np
import pytest

from orftpc_cosim.control.lmi import LMIVariables, certificate_margin, mpc_lmis
from orftpc_cosim.control.online import RobustMPC
from orftpc_cosim.control.problem import mpc_problem
from orftpc_cosim.control.solution import Candidate


def reference_margin(p, c, d, s, zbound) -> float:
    """The certificate's definition, computed independently: each LMI matrix of mpc_lmis
    evaluated as cvxpy constants, symmetrized, its smallest eigenvalue by numpy; and the
    bounds ``1 - Zhat_ii``, ``zbound - (Z_o)_jj``, ``gamma``."""
    M = c.M * len(p.A) if p.common else c.M
    v = LMIVariables(c.gamma, c.X, c.X + c.X.T, c.Y, M, c.Z, c.Zo)
    worst = min(1.0 - np.max(np.diag(c.Z)), c.gamma)
    if p.nz:
        worst = min(worst, np.min(zbound - np.diag(c.Zo)))
    for _, m in mpc_lmis(cp, p, v, d[:, None], uscale=s, dscale=1.0 / s):
        value = np.asarray(m.value)
        worst = min(worst, np.linalg.eigvalsh(0.5 * (value + value.T))[0])
    return float(worst)


def random_problem(rng, common, disturbance, performance, outputs):
    nx, nr = 3, 2
    vertices = []
    for _ in range(nr):
        A = 0.6 * np.eye(nx) + 0.05 * rng.standard_normal((nx, nx))
        B = rng.standard_normal((nx, 2))
        vertices.append((A, B, 0.3 * rng.standard_normal((nx, 1))) if disturbance else (A, B))
    perf = [(0.3 * rng.standard_normal((1, nx)), 0.3 * rng.standard_normal((1, 2)))
            for _ in range(nr)]
    return mpc_problem(vertices, np.diag([2.0, 1.0, 0.5]), np.diag([0.3, 0.1]), [1.0, 2.0],
                       "common" if common else "parameter-dependent",
                       disturbance_weight=3.0 if disturbance else None,
                       output_constraints=[([0, 1, 0], 0.5), ([1, 0, -1], 2.0)] if outputs
                       else None, performance=perf if performance else None)


def random_candidate(rng, p, scale):
    """A candidate near a feasible one (X large and symmetric, gamma large), moved by
    ``scale``: small scales pass, large ones fail some LMI."""
    nx, nu, nz = p.nx, p.nu, p.nz
    X = 3.0 * np.eye(nx) + scale * rng.standard_normal((nx, nx))
    Ms = [3.0 * np.eye(nx) + scale * rng.standard_normal((nx, nx))
          for _ in range(1 if p.common else len(p.A))]
    Zo = 10.0 * np.eye(nz) + scale * rng.standard_normal((nz, nz)) if nz else None
    return Candidate("solved", 50.0 + scale * rng.standard_normal(), X,
                     0.05 * rng.standard_normal((nu, nx)), Ms,
                     0.5 * np.eye(nu) + 0.1 * scale * rng.standard_normal((nu, nu)), 0.0, 0, Zo,
                     None, "ipm")


@pytest.mark.parametrize("common", [False, True])
@pytest.mark.parametrize("disturbance", [False, True])
@pytest.mark.parametrize("performance", [False, True])
@pytest.mark.parametrize("outputs", [False, True])
def test_the_compiled_margin_is_the_lmis_smallest_eigenvalue(common, disturbance, performance,
                                                             outputs):
    """On all 16 forms, at 40 candidates each, the compiled margin equals the reference to
    1e-12 (relative to the matrices' size); both signs occur, and on at least a quarter of
    the candidates the margin is an LMI's eigenvalue, below every scalar bound (so the
    comparison is not only of the bounds)."""
    rng = np.random.default_rng([common, disturbance, performance, outputs])
    p = random_problem(rng, common, disturbance, performance, outputs)
    signs, by_an_lmi = set(), 0
    for k in range(40):
        c = random_candidate(rng, p, scale=[0.01, 0.3, 3.0, 30.0][k % 4])
        d = rng.standard_normal(p.nx)
        d /= np.linalg.norm(d)
        s = float(rng.uniform(0.5, 10.0))
        zbound = np.diag(c.Zo) + rng.uniform(0.5, 2.0, p.nz) if p.nz else None
        got = certificate_margin(p, c, d, s, zbound)
        want = reference_margin(p, c, d, s, zbound)
        assert got == pytest.approx(want, abs=1e-12 * max(1.0, abs(want), 50.0))
        signs.add(np.sign(want))
        bounds = [1.0 - np.max(np.diag(c.Z)), c.gamma] + ([np.min(zbound - np.diag(c.Zo))]
                                                           if p.nz else [])
        by_an_lmi += want < min(bounds) - 1e-9
    assert signs >= {-1.0, 1.0}
    assert by_an_lmi >= 10


def test_a_solved_candidate_is_certified_and_its_perturbation_is_not():
    """A solve's certified candidate has a margin >= 0 by both computations; moving its
    ``M_r`` so that the state LMI ``[1, d^T; d, M_r]`` fails (``M_r`` shrunk below
    ``d d^T``) gives a negative margin by both, the same to 1e-12."""
    A = np.array([[1.0, 0.1], [0.0, 1.0]])
    B = np.array([[0.005], [0.1]])
    mpc = RobustMPC([(A, B), (1.05 * A, B)], np.eye(2), np.array([[0.1]]), umax=1.0,
                    solver="ipm")
    x = np.array([0.3, -0.2])
    assert mpc.solve(x).certified
    c, s = mpc.candidate
    d = x / np.linalg.norm(x)
    assert certificate_margin(mpc.p, c, d, s) >= 0
    assert reference_margin(mpc.p, c, d, s, None) >= 0
    bad = replace(c, M=[0.5 * np.outer(d, d) + 1e-3 * np.eye(2) for _ in c.M])
    got, want = certificate_margin(mpc.p, bad, d, s), reference_margin(mpc.p, bad, d, s, None)
    assert got < 0
    assert got == pytest.approx(want, abs=1e-12)
