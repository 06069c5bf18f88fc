r"""The ORFTPC controller over arrays: designed once, then one :meth:`ORFTPC.step` per sample.

One sample (method.md 4-5, the paper's Algorithm 1)::

    y_f (SI) --Sy^-1--> observer: (x_hat, f_hat, rho) --> robust MPC at x_hat: u_n = F x_hat
             --Su--> u (SI), saturated at u_limit

The controller owns the units: it converts the measurements to the normalized model's
coordinates and back, in one place each; observer and MPC work in normalized coordinates
only. :func:`design_controller` is the design (cvxpy: the observer's LMI, the offline levels,
the online MPC's program); the designed :class:`ORFTPC` steps with numpy and the online
solver alone. The co-simulation slave of :mod:`orftpc_cosim.blocks.controller` maps ports to
these arrays.
"""

from __future__ import annotations

import copy
import hashlib
import pickle
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from orftpc_cosim.control.settings import ORFTPCSettings
from orftpc_cosim.errors import ScenarioError
from orftpc_cosim.estimation.base import Observer
from orftpc_cosim.model.lpv import LPVModel

#: Designs already made in this process, by the digest of their inputs (a campaign's points
#: share most of them: a fault or a road axis does not change the controller).
_DESIGNS: dict[str, object] = {}


def designed(build: Callable, *args, **kwargs):
    """``build(*args, **kwargs)``, a pure design (observer gains, an offline table), made once
    per process for equal inputs (by the SHA-256 of their pickle) and copied for each use, so
    that no caller sees another's state.

    Parameters
    ----------
    build : callable
        The design; its arguments follow.
    """
    key = hashlib.sha256(pickle.dumps((build.__module__, build.__qualname__, args, kwargs)))
    key = key.hexdigest()
    if key not in _DESIGNS:
        if len(_DESIGNS) >= 64:
            _DESIGNS.pop(next(iter(_DESIGNS)))
        _DESIGNS[key] = build(*args, **kwargs)
    return copy.deepcopy(_DESIGNS[key])


@dataclass(frozen=True)
class Diagnostics:
    """What one :meth:`ORFTPC.step` decided besides ``u``.

    Attributes
    ----------
    status : str
        The MPC's status of the sample (:data:`~orftpc_cosim.control.solution.STATUS_CODES`).
    gamma : float
        Cost bound of the gain applied (``nan`` before the first certified solve).
    rho : ndarray
        Scheduling weights of the estimate.
    x_hat : ndarray
        State estimate [SI] (the measured state without an observer).
    f_hat : ndarray
        Sensor-fault estimate [SI] (zeros without an observer).
    slack : float
        How far the certified output bound of the sample's gain lies beyond its limit
        [output units]; 0 when it holds or without output constraints.
    path : str
        The solve that gave a new gain (``"ipm"``, ``"ipm-cold"``, ``"clarabel"``,
        ``"reduced"``; empty without one).
    clipped : bool
        Whether the MPC's clipping to ``umax`` changed ``u``.
    solve_time : float
        Wall time of the MPC's solve [s] (for the metrics, never a trace).
    """

    status: str
    gamma: float
    rho: np.ndarray
    x_hat: np.ndarray
    f_hat: np.ndarray
    slack: float
    path: str
    clipped: bool
    solve_time: float


@dataclass(frozen=True)
class ObserverRecord:
    """What a run reports of the observer's design.

    Attributes
    ----------
    gamma : float
        Certified H-infinity bound (method.md 5.1).
    margin : float
        Certificate margin (> 0: certified).
    """

    gamma: float
    margin: float


class ORFTPC:
    r"""A designed ORFTPC controller (module docstring); made by :func:`design_controller`.

    Parameters
    ----------
    model : LPVModel
        The normalized model (its ``Sx``, ``Sy``, ``Su`` are the units).
    observer : Observer or None
        The observer; ``None`` feeds the measured state to the MPC (``true-state``).
    mpc : RobustMPC or OfflineRobustMPC
        The MPC on the normalized model (``solve(x) -> MPCSolution``).
    settings : ORFTPCSettings
        The settings it was designed with (:attr:`settings`; ``umax`` is the designed
        actuator limit).
    observer_record : ObserverRecord or None
        The observer design's figures.

    Attributes
    ----------
    u_limit : float
        Saturation of ``u`` [N], at most ``umax`` (tunable without redesign).
    enabled : bool
        Apply ``u`` (``False``: ``u = 0``; the observer keeps running).
    """

    def __init__(self, model: LPVModel, observer: Observer | None, mpc,
                 settings: ORFTPCSettings, observer_record: ObserverRecord | None = None):
        self.model, self.observer, self.mpc = model, observer, mpc
        self.settings, self.observer_record = settings, observer_record
        self.u_limit, self.enabled = float(settings.umax), True
        self._applied: tuple[np.ndarray, np.ndarray] | None = None  # u_n, w of the last sample

    def step(self, y, w=None) -> tuple[np.ndarray, Diagnostics]:
        r"""One sample: ``u(k)`` [N] from the measurements ``y_f(k)`` [SI].

        ``y_n = Sy^-1 y_f``; the observer advances with ``u_n(k-1)``, ``w(k-1)`` and
        estimates ``(x_hat, f_hat, rho)`` (method.md 4.2-4.4); the MPC solves at ``x_hat``
        (5.2, or the level of 5.3) for ``u_n = F x_hat`` (with the road previewed, 5.5:
        the first input of its plan); ``u = Su u_n``, saturated at
        :attr:`u_limit` (0 when not :attr:`enabled`).

        Parameters
        ----------
        y : array_like, shape (ny,)
            Measurements [SI]; the state ``x`` (nx,) without an observer.
        w : array_like, optional
            Road velocity of the sample [m/s] (used with preview); with ``mpc = "preview"``
            the velocities of this sample and the ``preview_horizon - 1`` next ones.
        """
        m = self.model
        road = np.atleast_1d(0.0 if w is None else np.asarray(w, float))
        w = road[:m.D[0].shape[1]]
        if self.observer is None:
            xn = np.linalg.solve(m.Sx, np.asarray(y, float))
            fn, rho = np.zeros(m.ny), m.weights(xn)
        else:
            yn = np.linalg.solve(m.Sy, np.asarray(y, float))
            un_prev, w_prev = self._applied if self._applied is not None else (None, None)
            est = self.observer.make_step(yn, un_prev, w_prev)
            xn, fn, rho = est.x, est.f, est.rho
        sol = self.mpc.solve(xn, road.reshape(-1, w.size)) if self.settings.mpc == "preview" \
            else self.mpc.solve(xn)
        su = np.diag(m.Su)
        u, applied = sol.u * su, sol.u
        if not self.enabled:
            u = np.zeros_like(u)
            applied = u
        elif np.any(np.abs(u) > self.u_limit):
            u = np.clip(u, -self.u_limit, self.u_limit)
            applied = u / su
        self._applied = (applied, w)
        return u, Diagnostics(status=sol.status, gamma=sol.gamma, rho=np.asarray(rho),
                              x_hat=m.Sx @ xn, f_hat=m.Sy @ fn, slack=sol.slack,
                              path=sol.path, clipped=sol.clipped, solve_time=sol.solve_time)


def design_controller(model: LPVModel, settings: ORFTPCSettings) -> ORFTPC:
    r"""Design the ORFTPC controller of ``settings`` on a physical-units model.

    Normalizes the model (``Sx`` of the settings, ``Su = umax``, ``Sy_j = max_i |C_ji| Sx_i``),
    designs the observer gains (method.md 4.4 or eq. 9, :func:`~orftpc_cosim.estimation.
    design.design_observer`) and the MPC: online (5.2, the program compiled once), the
    offline levels (5.3), the hybrid MPC's library at the offline levels' states (5.4) or
    the preview MPC's terminal ellipsoid at the offline state (5.5);
    output rows in SI act on ``x = Sx x_n``, so the model's row is ``c Sx``; with
    ``acc_weight`` the model's performance output (the body acceleration) joins the stage cost,
    ``acc_weight |C_p Sx x_n + D_p Su u_n|^2``.

    Parameters
    ----------
    model : LPVModel
        Physical-units LPV model (its ``C`` gives the sensors).
    settings : ORFTPCSettings
        Observer and MPC settings.

    Raises
    ------
    ScenarioError
        Listing every invalid setting.
    InfeasibleLMIError
        When the observer or the offline MPC cannot be designed.
    """
    # the design (cvxpy); a designed controller steps with numpy and its solver only
    from orftpc_cosim.control.offline import OfflineRobustMPC, geometric_states
    from orftpc_cosim.control.online import RobustMPC
    from orftpc_cosim.estimation.descriptor import DescriptorObserver
    from orftpc_cosim.estimation.design import design_observer
    from orftpc_cosim.estimation.dynamic_fault import DynamicFaultObserver

    problems = settings.problems()
    if problems:
        raise ScenarioError(problems, "controller")
    s = settings
    Sx = np.asarray(s.state_scale, float)
    Sy = np.array([np.max(np.abs(row) * Sx) for row in model.C])
    n = model.normalized(Sx, [s.umax] * model.nu, [1.0] * model.D[0].shape[1], Sy)
    observer, record = None, None
    if s.observer != "true-state":
        design = designed(design_observer, n, s.observer, s.observer_weights())
        cls = DescriptorObserver if s.observer == "descriptor" else DynamicFaultObserver
        observer = cls(n, design.L, preview=s.preview)
        record = ObserverRecord(design.gamma, design.margin)
    args = (list(zip(n.A, n.B, n.D)), s.Q * np.eye(n.nx), s.R * np.eye(n.nu), 1.0)
    outputs = [(np.asarray(row, float) @ n.Sx, limit) for row, limit in s.output_rows()]
    perf = None  # the body acceleration in the stage cost: its weight times |x4'|^2
    if s.acc_weight:
        if n.Cp is None:
            raise ScenarioError(["controller acc_weight needs a model with a performance "
                                 "output (the body acceleration); this model has none"],
                                "controller")
        perf = [(np.sqrt(s.acc_weight) * c, np.sqrt(s.acc_weight) * d)
                for c, d in zip(n.Cp, n.Dp)]
    extra = dict(output_constraints=outputs, soft=s.output_form == "soft",
                 slack_weight=s.slack_weight) if outputs else {}
    if s.mpc == "preview":
        from orftpc_cosim.control.preview import PreviewMPC, terminal_solution
        from orftpc_cosim.control.problem import mpc_problem

        xT = np.linalg.solve(n.Sx, np.asarray(s.offline_state, float))
        terminal = designed(terminal_solution, *args, xT, performance=perf)
        problem = mpc_problem(*args, performance=perf, **extra)
        mpc = designed(PreviewMPC, problem, n.D, terminal, n.weights, s.preview_horizon)
        return ORFTPC(n, observer, mpc, s, record)
    if s.mpc == "offline":
        x1 = np.linalg.solve(n.Sx, np.asarray(s.offline_state, float))
        mpc = designed(OfflineRobustMPC, *args,
                       geometric_states(x1, s.offline_levels, s.offline_ratio),
                       lyapunov=s.lyapunov, disturbance_weight=s.disturbance_weight,
                       performance=perf, **extra)
    else:
        mpc = RobustMPC(*args, lyapunov=s.lyapunov, disturbance_weight=s.disturbance_weight,
                        fast=s.fast, solver=s.solver, performance=perf, **extra)
        if s.mpc == "hybrid":
            from orftpc_cosim.control.hybrid import HybridMPC  # numba: its reduced solver

            x1 = np.linalg.solve(n.Sx, np.asarray(s.offline_state, float))
            mpc = HybridMPC(mpc, geometric_states(x1, s.offline_levels, s.offline_ratio),
                            period=s.hybrid_period, ratio=s.hybrid_ratio, size=s.hybrid_size,
                            iterations=s.hybrid_iterations, ahead=s.hybrid_ahead)
    return ORFTPC(n, observer, mpc, s, record)
