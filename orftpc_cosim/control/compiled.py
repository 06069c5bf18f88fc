r"""Re-solving a parametrized cvxpy problem without cvxpy: its compiled Clarabel data.

The robust MPC is built once with its parameters (the state, the input bound, the
disturbance scale, the tightening) entering only the constant vector of the conic program,
affinely:

.. math::

    b(p) = b_0 + B_p p, \qquad \min c^T z \;\text{s.t.}\; A z + s = b(p),\; s \in \mathcal K.

:class:`CompiledProblem` extracts ``c``, ``A``, the cones, ``b_0`` and ``B_p`` (one column per
parameter entry, by differences at unit parameters) and solves with Clarabel directly: one
small product per sample instead of cvxpy's canonicalization. This module is the only user of
cvxpy's internals (``get_problem_data``, the parameter map, ``dims_to_solver_cones``).
"""

from __future__ import annotations

from dataclasses import dataclass

import clarabel
import cvxpy as cp
import numpy as np
from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import dims_to_solver_cones
from cvxpy.reductions.solvers.conic_solvers.conic_solver import ConicSolver
from scipy import sparse


@dataclass
class Solve:
    """Outcome of one Clarabel solve of the compiled problem.

    Attributes
    ----------
    x : ndarray
        The primal solution vector (cvxpy's variable layout).
    status : str
        Clarabel's status (``"Solved"``, ``"AlmostSolved"``, ...).
    solver_time : float
        Clarabel's own time [s].
    iterations : int
        Interior-point iterations.
    """

    x: np.ndarray
    status: str
    solver_time: float
    iterations: int


class CompiledProblem:
    """``problem`` compiled once for Clarabel, re-solved for new parameter values.

    Parameters
    ----------
    problem : cvxpy.Problem
        DPP-compliant, its parameters entering only the constant vector (affinely).
    parameters : list of cvxpy.Parameter
        In the order :meth:`solve` takes their values; scalars or vectors.
    fixed : dict, optional
        Parameters held at a fixed value (not in ``parameters``), by parameter.
    solver_options : dict, optional
        Clarabel settings (attribute name -> value).
    """

    def __init__(self, problem: cp.Problem, parameters: list, fixed: dict | None = None,
                 solver_options: dict | None = None):
        data, _, _ = problem.get_problem_data(cp.CLARABEL)
        pp = data[cp.settings.PARAM_PROB]
        fixed = {p.id: np.array(v) for p, v in (fixed or {}).items()}
        sizes = [p.size for p in parameters]

        def b_of(values):
            given = {p.id: np.asarray(v, float).reshape(p.shape) if p.shape else np.array(v)
                     for p, v in zip(parameters, values)}
            return pp.apply_parameters({**given, **fixed})

        zero = [np.zeros(p.shape) if p.shape else 0.0 for p in parameters]
        _, _, A0, b0 = b_of(zero)
        cols = []
        for k, p in enumerate(parameters):
            for e in (np.eye(p.size) if p.shape else [1.0]):
                values = list(zero)
                values[k] = e
                cols.append(b_of(values)[3] - b0)
        self.b0, self.Bp = b0, np.column_stack(cols)
        self.n_parameters = sum(sizes)
        self.columns = pp.var_id_to_col
        q = data["c"]
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        for k, v in (solver_options or {}).items():
            setattr(settings, k, v)
        self._data = (sparse.csc_matrix((q.size, q.size)), q, sparse.csc_matrix(-A0),
                      dims_to_solver_cones(data[ConicSolver.DIMS]), settings)

    def solve(self, values: np.ndarray) -> Solve:
        """Solve at the parameter values (concatenated in the order of ``parameters``).

        Parameters
        ----------
        values : ndarray
            The parameters' values, concatenated.
        """
        P, q, A, cones, settings = self._data
        b = self.b0 + self.Bp @ values
        sol = clarabel.DefaultSolver(P, q, A, b, cones, settings).solve()
        return Solve(np.asarray(sol.x), str(sol.status), float(sol.solve_time),
                     int(sol.iterations))

    def value(self, variable: cp.Variable, x: np.ndarray) -> np.ndarray:
        """The entries of ``variable`` in the solution vector ``x`` (column-major, as cvxpy
        lays them out), reshaped.

        Parameters
        ----------
        variable : cvxpy.Variable
            A variable of the problem.
        x : ndarray
            A solution vector.
        """
        c = self.columns[variable.id]
        return x[c:c + variable.size].reshape(variable.shape, order="F")
