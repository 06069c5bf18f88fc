r"""Controller slaves for the master: passive, a state-feedback LQR baseline, and ORFTPC.

All are feedthrough components: the control ``u(k)`` applied over ``[t_k, t_k + Ts]`` is
computed from the measurements at ``t_k``. A controller solves at most once per communication
point; between its ``do_step`` and the next inputs it holds its outputs (zero-order hold).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import solve_discrete_are

from master import PythonSlave
from orftpc_cosim.control.offline import OfflineRobustMPC, geometric_states
from orftpc_cosim.control.online import STATUS_CODES, RobustMPC
from orftpc_cosim.errors import InfeasibleLMIError, ScenarioError
from orftpc_cosim.estimation.design import ObserverDesign, common_lyapunov_exists, observer_gains
from orftpc_cosim.estimation.observers import (
    DescriptorObserver,
    DynamicFaultObserver,
    descriptor_matrices,
    dynamic_fault_matrices,
)
from orftpc_cosim.model.lpv import QUARTER_CAR_SX, LPVModel

OBSERVERS = ("descriptor", "dynamic-fault", "true-state")
MPC_MODES = ("online", "offline")
LYAPUNOV = ("parameter-dependent", "common")
#: The largest weight a setting takes: beyond it the normalized LMIs cannot be posed.
LARGEST = 1e12


class Passive(PythonSlave):
    """``u = 0``: the passive suspension."""

    feedthrough = True

    def __init__(self, name: str = "controller"):
        super().__init__(name, outputs=["u"])

    def get_outputs(self) -> dict[str, float]:
        """``{"u": 0.0}``."""
        return {"u": 0.0}

    def do_step(self, t: float, h: float) -> None:
        """Nothing to advance."""


class StateFeedbackLQR(PythonSlave):
    r"""Full-state-feedback baseline: discrete LQR on one vertex of the model, saturated.

    ``u = clip(-K x, -umax, umax)`` with ``K = (R + B^T P B)^{-1} B^T P A`` from the discrete
    algebraic Riccati equation of ``(A_1, B_1, Q, R)`` in normalized coordinates.
    Inputs ``x[1..nx]`` (the true state), output ``u``.
    """

    feedthrough = True

    def __init__(self, name: str, model: LPVModel, Q: float, R: float, umax: float):
        super().__init__(name, inputs=[f"x[{i + 1}]" for i in range(model.nx)], outputs=["u"])
        A, B = model.A[0], model.B[0]
        Pm = solve_discrete_are(A, B, Q * np.eye(model.nx), R * np.eye(model.nu))
        Kn = np.linalg.solve(R * np.eye(model.nu) + B.T @ Pm @ B, B.T @ Pm @ A)
        self.K = model.Su @ Kn @ np.linalg.inv(model.Sx)
        self.umax, self.nx = umax, model.nx
        self._u = 0.0

    def set_inputs(self, values) -> None:
        """Store the state and compute ``u``."""
        super().set_inputs(values)
        x = np.array([self.u[f"x[{i + 1}]"] for i in range(self.nx)])
        self._u = float(np.clip(-(self.K @ x)[0], -self.umax, self.umax))

    def get_outputs(self) -> dict[str, float]:
        """``{"u": u}``."""
        return {"u": self._u}

    def do_step(self, t: float, h: float) -> None:
        """Nothing to advance."""


@dataclass
class ORFTPCSettings:
    """Settings of the ORFTPC controller (method.md sections 4-5)."""

    observer: str = "dynamic-fault"
    """``"descriptor"`` (eq. 9), ``"dynamic-fault"`` (4.4) or ``"true-state"`` (reference)."""
    preview: bool = False
    """Whether the road velocity ``w`` is known to the observer (4.3)."""
    Q: float = 115.0
    """State weight ``Q = Q I`` in normalized units."""
    R: float = 15.0
    """Input weight ``R = R I`` in normalized units."""
    umax: float = 1500.0
    """Actuator limit [N]."""
    lyapunov: str = "parameter-dependent"
    """``"parameter-dependent"`` (Mao 2003) or ``"common"`` (Kothare 1996)."""
    disturbance_weight: float | None = None
    """``mu_d`` of the MPC disturbance row; ``None`` leaves it out."""
    beta: float = 0.2
    """Stroke bound of the LPV polytope [m]."""
    road_weight: float = 1.0
    """Observer weight on the road velocity (normalized)."""
    fault_increment: float | list[float] = 1.0
    """Observer weight on the fault increment ``d_f`` (normalized), one for all sensors or one
    per sensor."""
    noise_weight: float = 0.1
    """Observer weight on sensor noise (normalized)."""
    decay: float = 1.0
    """Decay-rate bound ``lambda`` of the observer LMI."""
    fault_error_weight: float = 0.0
    """Weight of the fault-estimate error in the observer's performance output."""
    state_scale: list[float] = field(default_factory=lambda: list(QUARTER_CAR_SX))
    """Normalization ``Sx`` of the state."""
    fast: bool = True
    """Use the compiled fast path of :class:`~orftpc_cosim.mpc.RobustMPC`."""
    mpc: str = "online"
    """``"online"`` (method.md 5.2, one LMI solve per sample) or ``"offline"`` (5.3, Wan &
    Kothare's nested ellipsoids: the real-time mode)."""
    offline_state: list[float] | None = None
    """Outermost state of the offline levels [SI units]; required with ``mpc = "offline"``."""
    offline_levels: int = 20
    """Number of offline levels."""
    offline_ratio: float = 0.8
    """Size ratio of consecutive offline levels, in ``(0, 1)``."""

    def problems(self) -> list[str]:
        """Every invalid setting, each naming the key, what is expected and what was given."""
        out = []

        def need(name: str, ok: bool, expected: str) -> None:
            if not ok:
                out.append(f"controller {name} = {getattr(self, name)!r} is invalid; "
                           f"expected {expected}")

        def positive(x) -> bool:
            return _finite(x) and 0 < x <= LARGEST

        if self.observer not in OBSERVERS:
            out.append(f"controller observer {self.observer!r} is unknown; expected one of "
                       f"{list(OBSERVERS)}")
        for name in ("Q", "R", "umax", "beta", "road_weight"):
            need(name, positive(getattr(self, name)), f"a number in (0, {LARGEST:g}]")
        need("noise_weight", positive(self.noise_weight), f"a number in (0, {LARGEST:g}]")
        need("fault_error_weight", _finite(self.fault_error_weight)
             and 0 <= self.fault_error_weight <= LARGEST, f"a number in [0, {LARGEST:g}]")
        inc = self.fault_increment if isinstance(self.fault_increment, list) \
            else [self.fault_increment]
        need("fault_increment", bool(inc) and all(positive(v) for v in inc),
             f"a number in (0, {LARGEST:g}] or a list of them, one per sensor")
        need("decay", _finite(self.decay) and 0 < self.decay <= 1, "a number in (0, 1]")
        if self.lyapunov not in LYAPUNOV:
            out.append(f"controller lyapunov {self.lyapunov!r} is unknown; expected one of "
                       f"{list(LYAPUNOV)}")
        need("disturbance_weight", self.disturbance_weight is None
             or positive(self.disturbance_weight), f"a number in (0, {LARGEST:g}] or absent")
        need("state_scale", isinstance(self.state_scale, list) and len(self.state_scale) == 4
             and all(positive(v) for v in self.state_scale), "4 numbers > 0 (one per state)")
        if self.mpc not in MPC_MODES:
            out.append(f"controller mpc {self.mpc!r} is unknown; expected one of "
                       f"{list(MPC_MODES)}")
        if self.mpc == "offline" or self.offline_state is not None:
            need("offline_state", isinstance(self.offline_state, list)
                 and len(self.offline_state) == 4 and all(_finite(v) for v in self.offline_state)
                 and any(v != 0 for v in self.offline_state),
                 "4 finite numbers, not all zero (required with mpc = 'offline')")
        need("offline_levels", isinstance(self.offline_levels, int)
             and not isinstance(self.offline_levels, bool) and 1 <= self.offline_levels <= 1000,
             "an integer in [1, 1000]")
        need("offline_ratio", _finite(self.offline_ratio) and 0 < self.offline_ratio < 1,
             "a number in (0, 1)")
        return out


def _finite(x) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)


def design_observer(model: LPVModel, s: ORFTPCSettings) -> ObserverDesign:
    """Observer gains for ``s.observer`` by the LMI of method.md 5.1 (normalized model).

    Raises
    ------
    InfeasibleLMIError
        With the likely cause (for the descriptor observer: an open-loop polytope that is not
        quadratically stable, method.md 4.2).
    """
    nx, ny = model.nx, model.ny
    Cz_state = np.hstack([np.eye(nx), np.zeros((nx, ny))])
    Cz_fault = s.fault_error_weight * np.hstack([np.zeros((ny, nx)), np.eye(ny)])
    Cz = np.vstack([Cz_state, Cz_fault]) if s.fault_error_weight > 0 else Cz_state
    if s.observer == "descriptor":
        dm = descriptor_matrices(model.C)
        Ab = [dm["T1"] @ np.hstack([a, np.zeros((nx, ny))]) for a in model.A]
        Bd = [s.road_weight * dm["T1"] @ d for d in model.D]
        stable = common_lyapunov_exists(model.A)
        hint = ("" if stable else "Likely cause: the open-loop polytope is not quadratically "
                "stable, and the descriptor observer's state error evolves with the open-loop A "
                "(method.md 4.2); lower Ns or beta.")
        return observer_gains(Ab, dm["E2"], Bd, Cz, decay=1.0, name="descriptor observer",
                              hint=hint)
    aug = dynamic_fault_matrices(model)
    nw = model.D[0].shape[1]
    inc = np.atleast_1d(np.asarray(s.fault_increment, float))
    if inc.size not in (1, ny):
        raise ScenarioError(f"fault_increment has {inc.size} entries for {ny} sensors; expected "
                            f"one or {ny}", "controller")
    inc = np.broadcast_to(inc, (ny,))
    W = np.diag([s.road_weight] * nw + list(inc))
    Bd = [np.hstack([d @ W, np.zeros((nx + ny, ny))]) for d in aug["D"]]
    Dv = np.hstack([np.zeros((ny, nw + ny)), s.noise_weight * np.eye(ny)])
    return observer_gains(aug["A"], aug["C"], Bd, Cz, Dv=Dv, decay=s.decay,
                          name="dynamic-fault observer",
                          hint="Likely cause: weights or decay rate too demanding; try a "
                               "larger decay (closer to 1) or smaller fault_increment.")


class ORFTPCController(PythonSlave):
    r"""Observer-based robust fault-tolerant predictive controller (the paper's ORFTPC).

    Per sample: estimate ``(x_hat, f_hat)`` from ``y_f`` (or take the true state), schedule
    ``rho`` from the estimated stroke, solve the robust MPC at ``x_hat`` (method.md 5.2, or
    look up the offline levels of 5.3), apply ``u = F x_hat``; then advance the observer with ``u``.

    Inputs ``y_f[1..ny]`` (``x[1..nx]`` for ``true-state``), ``w`` with preview. Outputs ``u``
    and the diagnostics ``mpc_status`` (0 optimal, 1 skipped, 2 inaccurate, 3 failed, 4 outside
    the offline levels: see
    :data:`~orftpc_cosim.mpc.STATUS_CODES`), ``gamma`` (0 until the first
    certified solve), ``rho[r]``,
    ``xhat[i]``, ``fhat[j]``.

    Parameters
    ----------
    name : str
        Component name.
    model : LPVModel
        Physical-units LPV model (its ``C`` gives the sensors).
    settings : ORFTPCSettings
        Observer and MPC settings.
    """

    feedthrough = True

    def __init__(self, name: str, model: LPVModel, settings: ORFTPCSettings):
        problems = settings.problems()
        if problems:
            raise ScenarioError(problems, "controller")
        self.s = settings
        nx, ny = model.nx, model.ny
        true_state = settings.observer == "true-state"
        inputs = [f"x[{i + 1}]" for i in range(nx)] if true_state else \
            [f"y_f[{j + 1}]" for j in range(ny)]
        if settings.preview:
            inputs.append("w")
        outputs = (["u", "mpc_status", "gamma"]
                   + [f"rho[{r + 1}]" for r in range(model.n_vertices)]
                   + [f"xhat[{i + 1}]" for i in range(nx)] + [f"fhat[{j + 1}]" for j in range(ny)])
        super().__init__(name, inputs=inputs, outputs=outputs)
        Sx = np.asarray(settings.state_scale, float)
        Sy = np.array([np.max(np.abs(row) * Sx) for row in model.C])
        self.model = model.normalized(Sx, [settings.umax] * model.nu, [1.0] * model.D[0].shape[1],
                                      Sy)
        self.design = None
        if true_state:
            self.observer = None
        else:
            self.design = design_observer(self.model, settings)
            cls = DescriptorObserver if settings.observer == "descriptor" else DynamicFaultObserver
            self.observer = cls(self.model, self.design.L, preview=settings.preview)
        n = self.model
        args = (list(zip(n.A, n.B, n.D)), settings.Q * np.eye(nx), settings.R * np.eye(n.nu), 1.0)
        if settings.mpc == "offline":
            x1 = np.linalg.solve(n.Sx, np.asarray(settings.offline_state, float))
            self.mpc = OfflineRobustMPC(
                *args, geometric_states(x1, settings.offline_levels, settings.offline_ratio),
                lyapunov=settings.lyapunov, disturbance_weight=settings.disturbance_weight)
        else:
            self.mpc = RobustMPC(*args, lyapunov=settings.lyapunov,
                                 disturbance_weight=settings.disturbance_weight,
                                 fast=settings.fast)
        self._fresh = False
        self._out = dict.fromkeys(outputs, 0.0)
        #: Wall time of every MPC solve [s]: for the metrics, never the trace (a seeded run's
        #: trace is reproducible byte for byte).
        self.solve_times: list[float] = []
        self._last = None

    def set_inputs(self, values) -> None:
        """Store the measurements of the current sample."""
        super().set_inputs(values)
        self._fresh = True

    def _sample(self) -> None:
        m, nx, ny = self.model, self.model.nx, self.model.ny
        w = self.u.get("w", 0.0)
        if self.observer is None:
            x = np.array([self.u[f"x[{i + 1}]"] for i in range(nx)])
            xn, fn, yn = np.linalg.solve(m.Sx, x), np.zeros(ny), None
        else:
            y = np.array([self.u[f"y_f[{j + 1}]"] for j in range(ny)])
            yn = np.linalg.solve(m.Sy, y)
            xn, fn = self.observer.estimate(yn)
        rho = m.weights(xn)
        sol = self.mpc.solve(xn)
        self.solve_times.append(sol.solve_time)
        u = float(sol.u[0]) * float(m.Su[0, 0])
        self._last = (sol.u, yn, w, rho)
        out = {"u": u, "mpc_status": float(STATUS_CODES[sol.status]),
               "gamma": sol.gamma if np.isfinite(sol.gamma) else 0.0}
        out.update({f"rho[{r + 1}]": float(v) for r, v in enumerate(rho)})
        out.update({f"xhat[{i + 1}]": float(v) for i, v in enumerate(m.Sx @ xn)})
        out.update({f"fhat[{j + 1}]": float(v) for j, v in enumerate(m.Sy @ fn)})
        self._out = out

    def get_outputs(self) -> dict[str, float]:
        """Solve once for fresh measurements; otherwise hold the last outputs."""
        if self._fresh:
            self._sample()
            self._fresh = False
        return dict(self._out)

    def do_step(self, t: float, h: float) -> None:
        """Advance the observer with the applied ``u``."""
        if self._fresh:  # inputs set but outputs never read: still apply the law
            self._sample()
            self._fresh = False
        if self.observer is not None and self._last is not None:
            un, yn, w, rho = self._last
            self.observer.update(un, yn, np.atleast_1d(w), rho)

    @property
    def counts(self) -> dict[str, int]:
        """MPC status counts so far."""
        return dict(self.mpc.counts)


__all__ = ["InfeasibleLMIError", "ORFTPCController", "ORFTPCSettings", "Passive",
           "StateFeedbackLQR", "design_observer"]
