"""What an MPC returns, and the names its settings take: numpy only, so that a designed
controller loads where cvxpy is not installed (an exported FMU of the offline MPC).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Status codes recorded in traces.
STATUS_CODES = {"optimal": 0, "skipped": 1, "inaccurate": 2, "infeasible": 3, "outside": 4,
                "stall": 5, "uncertified": 6}
LYAPUNOV = ("parameter-dependent", "common")
#: The online solvers of :class:`~orftpc_cosim.control.online.RobustMPC`.
SOLVERS = ("clarabel", "ipm")
#: The solves that can give a sample's gain (``RobustMPC.paths``, ``HybridMPC.paths``), with
#: their trace codes: ``"reduced"`` is the hybrid MPC's reduced problem.
SOLVE_PATHS = {"ipm": 1, "ipm-cold": 2, "clarabel": 3, "reduced": 4}


@dataclass
class Candidate:
    """A solver's answer for the scaled problem, before the certificate check.

    Attributes
    ----------
    outcome : str
        ``"solved"``, ``"inaccurate"`` (Clarabel's "almost solved"), ``"infeasible"`` or
        ``"stall"`` (anything else: iteration limit, numerical trouble).
    gamma : float
        Scaled cost bound.
    X, Y, Z : ndarray or None
        The decision matrices (``None`` when the solver returned nothing); ``Z`` is
        ``Zhat`` of the input LMI.
    M : list of ndarray
        ``M_r`` (one matrix with a common Lyapunov matrix).
    solver_time : float
        The solvers' own time [s].
    iterations : int
        Their iterations.
    Zo : ndarray or None
        Output bound matrix (with output constraints).
    sigma : ndarray or None
        Slack of the soft output bounds.
    path : str
        Which solve gave it: ``"ipm"`` (warm-started), ``"ipm-cold"`` or ``"clarabel"``.
    """

    outcome: str
    gamma: float
    X: np.ndarray | None
    Y: np.ndarray | None
    M: list
    Z: np.ndarray | None
    solver_time: float = 0.0
    iterations: int = 0
    Zo: np.ndarray | None = None
    sigma: np.ndarray | None = None
    path: str = "clarabel"


@dataclass
class MPCSolution:
    """One sample of :meth:`RobustMPC.solve`.

    Attributes
    ----------
    u : ndarray
        Control input, ``|u_i| <= umax_i``.
    F : ndarray, shape (nu, nx)
        Feedback gain used (the new one, or the last certified one after a failure).
    gamma : float
        Cost bound of the gain used (``nan`` before any certified solve).
    status : str
        ``"optimal"``; ``"inaccurate"`` (Clarabel's "almost solved", whose certificate
        passed: the new gain is used); ``"outside"`` (offline: the state is outside the
        outermost level). Without a new gain, the last certified one is kept:
        ``"skipped"`` (state too small), ``"infeasible"`` (the LMIs have no solution),
        ``"stall"`` (the solvers gave up: iteration limit, numerical trouble) or
        ``"uncertified"`` (a solution that fails the certificate check).
    solve_time : float
        Wall time of the whole call [s].
    solver_time : float
        The solvers' own share of it [s].
    iterations : int
        The solvers' iterations.
    certified : bool
        Whether this sample's solution passed the numerical certificate check.
    slack : float
        With soft output constraints: how far the certified output bound of this sample's
        gain lies beyond the limit (largest over the outputs, in the outputs' units); 0 when
        the limit holds.
    path : str
        The solve that gave the new gain (``"ipm"``, ``"ipm-cold"``, ``"clarabel"``, the
        hybrid MPC's ``"reduced"``; empty without one).
    clipped : bool
        Whether the final clipping to ``umax`` changed ``u``.
    """

    u: np.ndarray
    F: np.ndarray
    gamma: float
    status: str
    solve_time: float
    solver_time: float = 0.0
    iterations: int = 0
    certified: bool = False
    slack: float = 0.0
    path: str = ""
    clipped: bool = False


@dataclass
class LMISolution:
    """A certified solution of the LMIs at one state (input normalized by ``umax``).

    Attributes
    ----------
    gamma : float
        Cost bound.
    F : ndarray, shape (nu, nx)
        Gain ``Y X^-1`` (to the normalized input).
    M : list of ndarray
        ``M_r`` per vertex (one matrix for ``lyapunov="common"``): the set
        ``{x : x^T M_r^-1 x <= 1 for all r}`` is invariant under ``F`` and ``|F x| <= 1`` on it.
    margin : float
        :func:`~orftpc_cosim.control.lmi.certificate_margin` at the solution.
    slack : float
        How far its certified output bound lies beyond the limit (soft form), else 0.
    """

    gamma: float
    F: np.ndarray
    M: list
    margin: float
    slack: float = 0.0
