r"""Offline robust MPC (method.md 5.3): Wan & Kothare (2003), the real-time mode.

Offline, for states ``x_1, ..., x_N`` of decreasing size, solve the LMIs of
:mod:`orftpc_cosim.control.online` at ``x_i`` with the nesting constraints
``M_{r,i} \preceq M_{r,i-1}`` and store the level sets and gains

.. math::

    \mathcal{E}_i = \{x_n : x_n^T M_{r,i}^{-1} x_n \le 1 \;\forall r\}, \qquad
    F_i = Y_i X_i^{-1},

so that ``E_N ⊂ ... ⊂ E_1``, each ``E_i`` is invariant under ``F_i`` and ``|F_i x_n| <= 1`` on
it (in the coordinates of the vertices given, the input normalized by ``umax``). Online, find
the smallest
``E_i`` that contains the state and apply ``F_i``. With a common Lyapunov matrix
(``P_i = M_i^{-1}``), the gain is interpolated between levels where Wan & Kothare's condition

.. math::

    P_i - (A_r + B_r F_{i+1})^T P_i (A_r + B_r F_{i+1}) \succ 0 \quad \forall r

holds: ``F = alpha F_i + (1 - alpha) F_{i+1}`` with ``alpha`` solving
``x_n^T (alpha P_i + (1 - alpha) P_{i+1}) x_n = 1``. Online cost: one quadratic form per level.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Sequence

import numpy as np

from orftpc_cosim.control.solution import STATUS_CODES, LMISolution, MPCSolution
from orftpc_cosim.errors import DimensionError, InfeasibleLMIError, SettingError


def geometric_states(x1, levels: int, ratio: float) -> np.ndarray:
    """``x_i = ratio^(i-1) x_1`` for ``i = 1..levels``: the state sequence of Wan & Kothare.
    Parameters
    ----------
    x1 : array_like
        Outermost state.
    levels : int
        Number of states.
    ratio : float
        In ``(0, 1)``.


    Raises
    ------
    SettingError
        For ``levels < 1``, a ``ratio`` outside ``(0, 1)`` or a zero ``x1``.
    """
    x1 = np.asarray(x1, float).ravel()
    if levels < 1:
        raise SettingError(f"levels = {levels} must be >= 1")
    if not 0 < ratio < 1:
        raise SettingError(f"ratio = {ratio} must be in (0, 1)")
    if not np.any(x1):
        raise SettingError("x1 is zero; the levels need a nonzero starting state")
    return np.array([x1 * ratio ** i for i in range(levels)])


class OfflineRobustMPC:
    r"""Wan & Kothare's offline robust MPC (module docstring) on a polytopic system.

    Parameters
    ----------
    vertices, Q, R, umax, lyapunov, disturbance_weight, solver_options, performance
        As for :class:`~orftpc_cosim.control.online.RobustMPC`.
    output_constraints, soft, slack_weight
        Output (stroke) constraints, as for :class:`~orftpc_cosim.control.online.RobustMPC`:
        every level's certified ellipsoid keeps them (the soft form's exact penalty relaxes a
        level only where the hard one has no solution, :class:`~orftpc_cosim.control.online.
        RobustMPC`).
    strict : float
        Tightening of the LMIs (``RobustMPC``'s ``strict``); a level whose certificate check
        fails is designed again with 10 and then 100 times more.
    states : array_like, shape (N, nx)
        States of decreasing size, e.g. :func:`geometric_states`.
        The LMIs must be feasible at ``states[0]``.
    interpolate : bool
        Interpolate the gain between levels where the condition holds (common Lyapunov only).

    Attributes
    ----------
    levels : list of LMISolution
        The certified level sets and gains, outermost first.
    interpolable : ndarray of bool, shape (N - 1,)
        Whether Wan & Kothare's condition holds between level ``i`` and ``i + 1``.
    design_time : float
        Wall time of the offline design [s].
    truncated : str or None
        Why the sequence stopped before the last state (a warning is issued too): the
        innermost level designed so far keeps its gain, which is certified inside it.

    Raises
    ------
    DimensionError
        As :class:`~orftpc_cosim.control.online.RobustMPC`, and for states of the wrong shape.
    InfeasibleLMIError
        When the first level cannot be designed (names its state).
    """

    def __init__(self, vertices: Sequence, Q, R, umax, states, lyapunov: str = "common",
                 disturbance_weight: float | None = None, interpolate: bool = True,
                 strict: float = 1e-4, solver_options: dict | None = None,
                 output_constraints: Sequence | None = None, soft: bool = True,
                 slack_weight: float = 1e6, performance: Sequence | None = None):
        from orftpc_cosim.control.online import RobustMPC  # design time only: cvxpy

        t0 = time.perf_counter()
        self._lmi = RobustMPC(vertices, Q, R, umax, lyapunov=lyapunov,
                              disturbance_weight=disturbance_weight, fast=False,
                              solver_options=solver_options,
                              output_constraints=output_constraints, soft=soft,
                              slack_weight=slack_weight, performance=performance)
        lmi = self._lmi
        states = np.atleast_2d(np.asarray(states, float))
        if states.ndim != 2 or states.shape[1] != lmi.nx or len(states) == 0:
            raise DimensionError(f"states must have shape (N, {lmi.nx}); got {states.shape}")
        self.nx, self.nu, self.umax = lmi.nx, lmi.nu, lmi.umax
        self.strict = strict
        self.levels: list[LMISolution] = []
        self.truncated: str | None = None
        for i, x in enumerate(states):
            inside = self.levels[-1].M if self.levels else None
            try:
                self.levels.append(self._design(x, inside, strict))
            except InfeasibleLMIError as exc:
                msg = f"offline robust MPC level {i + 1} at state {x.tolist()}: {exc}"
                if not self.levels:
                    raise InfeasibleLMIError(msg) from None
                self.truncated = msg
                warnings.warn(f"{msg}; keeping the {i} levels designed so far", stacklevel=2)
                break
        self._P = np.array([[np.linalg.inv(M) for M in lev.M] for lev in self.levels])
        self._F = np.array([lev.F for lev in self.levels])
        self.interpolable = np.array([
            interpolate and lyapunov == "common" and self._condition(i)
            for i in range(len(self.levels) - 1)], dtype=bool)
        self.vertices = lmi.normalized_vertices
        del self._lmi  # the cvxpy problem: the table alone is the controller (numpy only)
        self.design_time = time.perf_counter() - t0
        self.F = self.levels[0].F * 0.0
        self.gamma = float("nan")
        self.counts = dict.fromkeys(STATUS_CODES, 0)
        #: Samples whose ``u`` the final clipping changed (outside the levels, or inside them
        #: with a disturbance row, whose ellipsoids are not invariant).
        self.clipped = 0

    def _design(self, x: np.ndarray, inside, strict: float) -> LMISolution:
        """One level: when the certificate check fails, retry with the LMIs tightened 10 and
        100 times more (a design offline can afford the extra conservatism)."""
        for k in range(3):
            try:
                return self._lmi.design(x, inside, strict=strict * 10**k)
            except InfeasibleLMIError as exc:
                if "certificate" not in str(exc) or k == 2:
                    raise

    def _condition(self, i: int) -> bool:
        """Wan & Kothare's interpolation condition between levels ``i`` and ``i + 1``."""
        P, F = self._P[i][0], self._F[i + 1]
        for A, B in self._lmi.normalized_vertices:
            Acl = A + B @ F
            if np.min(np.linalg.eigvalsh(P - Acl.T @ P @ Acl)) <= 0:
                return False
        return True

    def level_of(self, x) -> int:
        """Index of the smallest level set containing ``x``; ``-1`` when ``x`` lies outside
        the outermost one.

        Parameters
        ----------
        x : array_like
            State.
        """
        return self._level(np.asarray(x, float).reshape(self.nx))[0]

    def _level(self, xn: np.ndarray) -> tuple[int, np.ndarray]:
        v = np.einsum("i,lrij,j->lr", xn, self._P, xn).max(axis=1)
        inside = np.flatnonzero(v <= 1.0)
        return (int(inside[-1]) if inside.size else -1), v

    def gain(self, x) -> tuple[np.ndarray, int]:
        """Gain ``F_n`` (to the normalized input) for state ``x`` and its level.

        Parameters
        ----------
        x : array_like
            State.
        """
        i, v = self._level(np.asarray(x, float).reshape(self.nx))
        if i < 0:
            return self._F[0], i
        if i + 1 < len(self.levels) and self.interpolable[i]:
            alpha = (v[i + 1] - 1.0) / (v[i + 1] - v[i])
            return alpha * self._F[i] + (1.0 - alpha) * self._F[i + 1], i
        return self._F[i], i

    def solve(self, x) -> MPCSolution:
        """The control at state ``x``: same result type as
        :meth:`RobustMPC.solve <orftpc_cosim.control.online.RobustMPC.solve>`.

        Status ``"optimal"`` inside the outermost level set, ``"outside"`` beyond it (the
        outermost gain is applied with no guarantee; ``u`` is clipped to ``umax``).

        Parameters
        ----------
        x : array_like
            State.
        """
        t0 = time.perf_counter()
        Fn, i = self.gain(x)
        status = "optimal" if i >= 0 else "outside"
        self.F = np.diag(self.umax) @ Fn
        self.gamma = self.levels[max(i, 0)].gamma
        self.counts[status] += 1
        raw = self.F @ np.asarray(x, float).reshape(self.nx)
        u = np.clip(raw, -self.umax, self.umax)
        clipped = bool(np.any(u != raw))
        self.clipped += clipped
        return MPCSolution(u=u, F=self.F.copy(), gamma=self.gamma, status=status,
                           solve_time=time.perf_counter() - t0, certified=i >= 0,
                           slack=self.levels[max(i, 0)].slack, clipped=clipped)
