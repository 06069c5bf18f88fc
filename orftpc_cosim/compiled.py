r"""Re-solving a parametrized cvxpy problem without cvxpy: its compiled Clarabel data.

The robust MPC is built once with its parameters (the state, the state's norm, the
disturbance scale, the output bounds, the tightening) entering the conic program affinely:

.. math::

    b(p) = b_0 + B_p p, \quad A(p) = A_0 + \sum_k p_k \Delta A_k, \qquad
    \min c^T z \;\text{s.t.}\; A(p) z + s = b(p),\; s \in \mathcal K.

:class:`CompiledProblem` extracts ``c`` (and a quadratic objective's ``P``: no parameter may
enter the objective), ``A_0``, the cones, ``b_0``, ``B_p`` (one column per parameter entry, by
differences at unit parameters) and the ``Delta A_k`` that are not zero (the state's norm in
the input LMI; the preview MPC's scheduling weights), and solves with Clarabel directly: one
small product per sample instead of cvxpy's canonicalization. This module is the only user of
cvxpy's internals (``get_problem_data``, the parameter map); only the compilation imports cvxpy, so
a compiled problem loads and solves with numpy, scipy and Clarabel alone (a designed
controller's pickle, :mod:`~orftpc_cosim.control.online`). It sits beside
:mod:`~orftpc_cosim.sdp`, below both the designs that use it (the observer's, through the
well-posed selection) and the MPC's solvers; :class:`ClarabelSolver` is the MPC's online
solver on it (the other is :class:`~orftpc_cosim.control.ipm.InteriorPointSolver`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy import sparse

from orftpc_cosim.errors import SettingError

if TYPE_CHECKING:
    import cvxpy as cp

    from orftpc_cosim.control.lmi import Layout
    from orftpc_cosim.control.solution import Candidate


@dataclass(frozen=True)
class Cones:
    """The cone of a compiled problem: the dimensions of its cones, in cvxpy's (and
    Clarabel's) order of rows.

    Attributes
    ----------
    zero, nonneg, exp : int
        Rows of the zero cone and of the orthant; exponential cones.
    soc, psd, p3d : tuple
        Sizes of the second-order cones, orders of the PSD blocks; the 3-d power cones'
        exponents.
    """

    zero: int
    nonneg: int
    soc: tuple
    psd: tuple
    exp: int
    p3d: tuple

    @classmethod
    def of(cls, dims) -> Cones:
        """The cones of cvxpy's ``ConeDims`` (which would need cvxpy to load).

        Parameters
        ----------
        dims : cvxpy ConeDims
            The compiled data's cone dimensions.
        """
        if getattr(dims, "pnd", None):
            raise SettingError("the compiled problem has n-dimensional power cones, which "
                             "orftpc_cosim does not solve")
        return cls(int(dims.zero), int(dims.nonneg), tuple(int(n) for n in dims.soc),
                   tuple(int(n) for n in dims.psd), int(dims.exp),
                   tuple(float(a) for a in dims.p3d))

    def clarabel(self) -> list:
        """The cones as Clarabel's objects, in order (as cvxpy's Clarabel interface)."""
        import clarabel

        cones = [clarabel.ZeroConeT(self.zero)] if self.zero else []
        cones += [clarabel.NonnegativeConeT(self.nonneg)] if self.nonneg else []
        cones += [clarabel.SecondOrderConeT(n) for n in self.soc]
        cones += [clarabel.PSDTriangleConeT(n) for n in self.psd]
        cones += [clarabel.ExponentialConeT() for _ in range(self.exp)]
        return cones + [clarabel.PowerConeT(a) for a in self.p3d]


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
        DPP-compliant, its parameters entering the constraints affinely (not the objective).
    parameters : list of cvxpy.Parameter
        In the order :meth:`solve` takes their values; scalars or vectors.
    fixed : dict, optional
        Parameters held at a fixed value (not in ``parameters``), by parameter.
    solver_options : dict, optional
        Clarabel settings (attribute name -> value).
    """

    def __init__(self, problem: cp.Problem, parameters: list, fixed: dict | None = None,
                 solver_options: dict | None = None):
        import cvxpy as cp  # the compilation only
        from cvxpy.reductions.solvers.conic_solvers.conic_solver import ConicSolver

        data, _, _ = problem.get_problem_data(cp.CLARABEL)
        pp = data[cp.settings.PARAM_PROB]
        fixed = {p.id: np.array(v) for p, v in (fixed or {}).items()}
        sizes = [p.size for p in parameters]
        quadratic = data.get("P") is not None

        def b_of(values):
            given = {p.id: np.asarray(v, float).reshape(p.shape) if p.shape else np.array(v)
                     for p, v in zip(parameters, values)}
            out = pp.apply_parameters({**given, **fixed}, quad_obj=quadratic)
            return out if quadratic else (None, *out)

        zero = [np.zeros(p.shape) if p.shape else 0.0 for p in parameters]
        P0, q0, d0, A0, b0 = b_of(zero)
        A0 = sparse.csc_matrix(A0)
        P0 = sparse.csc_matrix(P0) if quadratic else sparse.csc_matrix((A0.shape[1],) * 2)
        cols, self.dA = [], []
        for k, p in enumerate(parameters):
            for e in (np.eye(p.size) if p.shape else [1.0]):
                values = list(zero)
                values[k] = e
                Pk, qk, dk, Ak, bk = b_of(values)
                if not np.array_equal(qk, q0) or dk != d0 or (
                        quadratic and abs(sparse.csc_matrix(Pk) - P0).sum() > 0):
                    raise SettingError(f"parameter {p.name()!r} enters the objective; "
                                       "expected it in the constraints only")
                cols.append(bk - b0)
                delta = sparse.csc_matrix(Ak) - A0
                delta.eliminate_zeros()
                if delta.nnz:
                    self.dA.append((len(cols) - 1, sparse.csc_matrix(-delta)))
        self.b0 = b0
        self.Bp = np.column_stack(cols) if cols else np.zeros((b0.size, 0))
        self.n_parameters = sum(sizes)
        self.columns = pp.var_id_to_col
        self.c, self.A0, self.P, self.offset = data["c"], sparse.csc_matrix(-A0), P0, float(d0)
        self._on_pattern()
        #: The cone (:class:`Cones`).
        self.dims = Cones.of(data[ConicSolver.DIMS])
        #: Clarabel's settings (attribute name -> value).
        self.solver_options = dict(solver_options or {})

    def _on_pattern(self) -> None:
        """``A(p)``'s entries on one sparsity pattern, ``a_0 + G p`` (the union of ``A_0``'s and
        every ``Delta A_k``'s): one product per solve however many parameters enter ``A``."""
        pattern = abs(self.A0)
        for _, dA in self.dA:
            pattern = pattern + abs(dA)
        pattern = sparse.csc_matrix(pattern)
        pattern.sort_indices()
        rows = pattern.indices
        cols = np.repeat(np.arange(pattern.shape[1]), np.diff(pattern.indptr))

        def entries(M) -> np.ndarray:
            return np.asarray(sparse.csc_matrix(M)[rows, cols]).ravel()

        self._pattern = (pattern.indices.copy(), pattern.indptr.copy(), pattern.shape)
        self._a0 = entries(self.A0)
        self._k = np.array([k for k, _ in self.dA], int)
        self._G = sparse.csc_matrix(np.column_stack([entries(dA) for _, dA in self.dA])) \
            if self.dA else None

    def data(self, values: np.ndarray) -> tuple:
        """``A(p)`` (sparse) and ``b(p)`` at the parameter values.

        Parameters
        ----------
        values : ndarray
            The parameters' values, concatenated.
        """
        a = self._a0 if self._G is None else self._a0 + self._G @ values[self._k]
        indices, indptr, shape = self._pattern
        return sparse.csc_matrix((a, indices, indptr), shape=shape), self.b0 + self.Bp @ values

    def solve(self, values: np.ndarray) -> Solve:
        """Solve at the parameter values (concatenated in the order of ``parameters``).

        Parameters
        ----------
        values : ndarray
            The parameters' values, concatenated.
        """
        import clarabel

        settings = clarabel.DefaultSettings()
        settings.verbose = False
        for k, v in self.solver_options.items():
            setattr(settings, k, v)
        A, b = self.data(values)
        sol = clarabel.DefaultSolver(self.P, self.c, A, b, self.dims.clarabel(),
                                     settings).solve()
        return Solve(np.asarray(sol.x), str(sol.status), float(sol.solve_time),
                     int(sol.iterations))

    def objective(self, x: np.ndarray) -> float:
        """The problem's objective at solution vector ``x``: ``c^T x + x^T P x / 2`` and
        cvxpy's constant offset.

        Parameters
        ----------
        x : ndarray
            A solution vector.
        """
        return float(self.c @ x + 0.5 * x @ (self.P @ x) + self.offset)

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


def clarabel_outcome(status: str) -> str:
    """Clarabel's status as a candidate's outcome (:class:`~orftpc_cosim.control.solution.
    Candidate`).

    Parameters
    ----------
    status : str
        Clarabel's status (``"Solved"``, ``"AlmostSolved"``, ...).
    """
    if status == "Solved":
        return "solved"
    if status == "AlmostSolved":
        return "inaccurate"
    return "infeasible" if "PrimalInfeasible" in status else "stall"


class ClarabelSolver:
    """The MPC's online solver on Clarabel (``solve(values, warm) -> Candidate``, as
    :class:`~orftpc_cosim.control.ipm.InteriorPointSolver`): its compiled data solved as
    they are.

    Parameters
    ----------
    compiled : CompiledProblem
        The program's conic data.
    layout : Layout
        Where its variables lie (:class:`~orftpc_cosim.control.lmi.Layout`).
    """

    def __init__(self, compiled: CompiledProblem, layout: Layout):
        self.compiled, self.layout = compiled, layout

    def solve(self, values: np.ndarray, warm: bool | None = None) -> Candidate:
        """Solve at the parameter values (``warm`` is ignored: Clarabel starts cold).

        Parameters
        ----------
        values : ndarray
            The program's parameter values, concatenated.
        warm : bool, optional
            Ignored.
        """
        s = self.compiled.solve(values)
        return self.layout.candidate(s.x, clarabel_outcome(s.status), s.solver_time,
                                     s.iterations, "clarabel")
