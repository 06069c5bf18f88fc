r"""The online solvers of the robust MPC's compiled program, behind one interface.

Each solver takes the program's parameter values (the unit state ``d``, its norm ``s``, the
disturbance scale ``1/s`` and the output bounds, concatenated) and returns a
:class:`~orftpc_cosim.control.solution.Candidate`, ``solve(values, warm=None)``:

- :class:`ClarabelSolver`: Clarabel on the compiled conic data
  (:class:`~orftpc_cosim.compiled.CompiledProblem`);
- :class:`InteriorPointSolver`: the warm-started interior-point method of
  :mod:`~orftpc_cosim.control.ipm`, stopped on the central path.

Which solves a setting tries, and in which order, is data (:data:`CHAINS`);
:func:`solve_chain` walks it. Whether a candidate satisfies the LMIs is no solver's answer:
:func:`~orftpc_cosim.control.lmi.certificate_margin` decides, for any of them. A
:class:`Layout` reads the decision matrices out of a solution vector with numpy alone.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from orftpc_cosim.compiled import CompiledProblem
from orftpc_cosim.control.solution import Candidate
from orftpc_cosim.errors import SettingError

#: Centrality at which the online ipm stops: the point on the central path whose gap is
#: ``gap_rel`` of gamma, to this relative accuracy (a unique point, where the optimum's face
#: leaves the gain free; :class:`~orftpc_cosim.control.ipm.InteriorPoint`'s ``center``).
CENTRALITY = 1e-6
#: The solves each solver setting tries, in order, as ``(path, solver, warm)``: the first
#: whose candidate is final (solved; or infeasible from a cold start; or the last) gives the
#: sample's candidate, named by its path.
CHAINS = {"clarabel": (("clarabel", "clarabel", False),),
          "ipm": (("ipm", "ipm", True), ("ipm-cold", "ipm", False),
                  ("clarabel", "clarabel", False))}


@dataclass(frozen=True)
class Entry:
    """Where one decision variable lies in a solution vector.

    Attributes
    ----------
    offset : int
        Its first entry.
    shape : tuple
        Its shape (column-major, as cvxpy lays it out).
    T : ndarray or None
        For a symmetric matrix stored as its upper triangle: the map from that vector to
        the matrix's entries.
    """

    offset: int
    shape: tuple
    T: np.ndarray | None = None

    def read(self, x: np.ndarray) -> np.ndarray:
        """The variable's value in the solution vector ``x``.

        Parameters
        ----------
        x : ndarray
            A solution vector.
        """
        size = math.prod(self.shape) if self.T is None else self.T.shape[1]
        v = x[self.offset:self.offset + size]
        if self.T is None:
            return v.reshape(self.shape, order="F")
        n = self.shape[0]
        return (self.T @ v).reshape(n, n)


@dataclass(frozen=True)
class Layout:
    """The decision matrices of the robust MPC's program in a solution vector.

    Attributes
    ----------
    gamma, Y : Entry
        ``gamma`` and ``Y``.
    X : Entry or None
        ``X``; ``None`` with a common Lyapunov matrix (``X = M``).
    M : tuple of Entry
        ``M_r`` (one with a common Lyapunov matrix).
    Z : Entry or None
        ``Zhat``; ``None`` with one input, where it is the constant ``Zfixed``.
    Zfixed : float
        ``Zhat`` with one input (``1 - strict``).
    Zo, sigma : Entry or None
        The output bound matrix and the soft bounds' slack, where the program has them.
    """

    gamma: Entry
    X: Entry | None
    Y: Entry
    M: tuple
    Z: Entry | None
    Zfixed: float
    Zo: Entry | None = None
    sigma: Entry | None = None

    def candidate(self, x: np.ndarray, outcome: str, solver_time: float, iterations: int,
                  path: str) -> Candidate:
        """The :class:`Candidate` of solution vector ``x``.

        Parameters
        ----------
        x : ndarray
            The solver's primal vector.
        outcome, solver_time, iterations, path
            As :class:`Candidate`.
        """
        Ms = [m.read(x) for m in self.M]
        X = Ms[0] if self.X is None else self.X.read(x)
        Z = self.Z.read(x) if self.Z is not None else np.full((1, 1), self.Zfixed)
        Zo = self.Zo.read(x) if self.Zo is not None else None
        sigma = self.sigma.read(x) if self.sigma is not None else None
        return Candidate(outcome, float(self.gamma.read(x)), X, self.Y.read(x), Ms, Z,
                         solver_time, iterations, Zo, sigma, path)


def _clarabel_outcome(status: str) -> str:
    """Clarabel's status as a :class:`Candidate` outcome."""
    if status == "Solved":
        return "solved"
    if status == "AlmostSolved":
        return "inaccurate"
    return "infeasible" if "PrimalInfeasible" in status else "stall"


class ClarabelSolver:
    """Clarabel on the compiled data.

    Parameters
    ----------
    compiled : CompiledProblem
        The program's conic data.
    layout : Layout
        Where its variables lie.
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
        return self.layout.candidate(s.x, _clarabel_outcome(s.status), s.solver_time,
                                     s.iterations, "clarabel")


class InteriorPointSolver:
    """The interior-point method of :mod:`~orftpc_cosim.control.ipm` on the compiled data,
    stopped on the central path at ``CENTRALITY``; numba compiles it when it is built.

    Parameters
    ----------
    compiled : CompiledProblem
        The program's conic data: nonnegative and PSD cones only.
    layout : Layout
        Where its variables lie.
    options : dict, optional
        Keyword arguments of :class:`~orftpc_cosim.control.ipm.InteriorPoint`.

    Raises
    ------
    SettingError
        For a program with other cones.
    """

    def __init__(self, compiled: CompiledProblem, layout: Layout, options: dict | None = None):
        # imported here: numba (and its compilation, cached) only where it is used
        from orftpc_cosim.control.ipm import InteriorPoint

        d = compiled.dims
        if d.zero or d.soc or d.exp or d.p3d:
            raise SettingError("solver 'ipm' handles nonnegative and PSD cones only; "
                               f"this problem has {d}")
        self.compiled, self.layout = compiled, layout
        self.ipm = InteriorPoint(compiled.c, d.nonneg, d.psd,
                                 **{"center": CENTRALITY, **(options or {})})
        self._data: tuple | None = None  # the last values and their (G, h)

    def __getstate__(self) -> dict:
        """Pickled without the last data (rebuilt at the next solve)."""
        return {**self.__dict__, "_data": None}

    @property
    def can_warm(self) -> bool:
        """Whether the last solve left a point to start from."""
        return self.ipm.warm is not None

    def solve(self, values: np.ndarray, warm: bool | None = True) -> Candidate:
        """Solve at the parameter values, from the last solution when ``warm`` and there is
        one.

        Parameters
        ----------
        values : ndarray
            The program's parameter values, concatenated.
        warm : bool
            Start from the last solution.
        """
        t0 = time.perf_counter()
        if self._data is None or not np.array_equal(self._data[0], values):
            self._data = (np.array(values), *self.compiled.dense_data(values))
        _, G, h = self._data
        r = self.ipm.solve(G, h, warm=bool(warm))
        return self.layout.candidate(r.x, r.status, time.perf_counter() - t0, r.iterations,
                                     "ipm" if warm else "ipm-cold")


def solve_chain(solvers: dict, chain: tuple, values: np.ndarray) -> Candidate:
    """Walk ``chain`` (an entry of :data:`CHAINS`): the first final candidate, with the time
    and the iterations of every solve tried. A warm start is skipped where there is no
    point to start from.

    Parameters
    ----------
    solvers : dict
        Solver name -> solver (``solve(values, warm) -> Candidate``).
    chain : tuple of (path, solver, warm)
        The solves to try.
    values : ndarray
        The program's parameter values, concatenated.
    """
    spent, iterations = 0.0, 0
    for k, (path, name, warm) in enumerate(chain):
        solver = solvers[name]
        if warm and not solver.can_warm:
            continue
        c = solver.solve(values, warm=warm)
        spent, iterations = spent + c.solver_time, iterations + c.iterations
        if c.outcome == "solved" or (c.outcome == "infeasible" and not warm) \
                or k == len(chain) - 1:
            c.solver_time, c.iterations, c.path = spent, iterations, path
            return c
    raise AssertionError("a chain ends with a solve that is always final")
