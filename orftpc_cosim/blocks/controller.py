r"""Controller slaves for the master: passive, a state-feedback LQR baseline, and ORFTPC.

All are feedthrough components: the control ``u(k)`` applied over ``[t_k, t_k + Ts]`` is
computed from the measurements at ``t_k``, in ``set_inputs`` (one :meth:`make_step` per
sample); between samples the outputs are held (zero-order hold).
"""

from __future__ import annotations

import copy
import hashlib
import pickle

import numpy as np

from master.component import Port, PythonSlave
from orftpc_cosim.blocks.settings import ORFTPCSettings
from orftpc_cosim.control.lqr import lqr_gain
from orftpc_cosim.control.solution import SOLVE_PATHS, STATUS_CODES
from orftpc_cosim.errors import ScenarioError
from orftpc_cosim.estimation.descriptor import DescriptorObserver
from orftpc_cosim.estimation.dynamic_fault import DynamicFaultObserver
from orftpc_cosim.model.lpv import LPVModel

#: Designs already made in this process, by the digest of their inputs (a campaign's points
#: share most of them: a fault or a road axis does not change the controller).
_DESIGNS: dict[str, object] = {}


def designed(build, *args, **kwargs):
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

    ``u = clip(-K x, -umax, umax)`` with the gain of :func:`~orftpc_cosim.control.lqr.lqr_gain`
    on ``(A_1, B_1, Q I, R I)`` of the normalized model, in physical units.
    Inputs ``x[1..nx]`` (the true state), output ``u``.

    Parameters
    ----------
    name : str
        Component name.
    model : LPVModel
        Normalized model.
    Q, R : float
        Weights ``Q I``, ``R I`` in normalized units.
    umax : float
        Actuator limit [N].
    """

    feedthrough = True

    def __init__(self, name: str, model: LPVModel, Q: float, R: float, umax: float):
        super().__init__(name, inputs=[f"x[{i + 1}]" for i in range(model.nx)], outputs=["u"])
        Kn = lqr_gain(model.A[0], model.B[0], Q * np.eye(model.nx), R * np.eye(model.nu))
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


class ORFTPCController(PythonSlave):
    r"""Observer-based robust fault-tolerant predictive controller (the paper's ORFTPC).

    One :meth:`make_step` per sample: measurements ``y_f`` (physical units) -> the observer's
    estimate ``(x_hat, f_hat)`` and scheduling ``rho`` -> the robust MPC at ``x_hat``
    (method.md 5.2, or the offline levels of 5.3) -> ``u = F x_hat``. The block owns the units:
    it converts measurements to the normalized model's coordinates and back, in one place
    each; observer and MPC work in normalized coordinates only.

    Inputs ``y_f[1..ny]`` (``x[1..nx]`` for ``true-state``), ``w`` with preview. Outputs ``u``
    and the diagnostics ``mpc_status`` (:data:`~orftpc_cosim.control.solution.STATUS_CODES`),
    ``gamma`` (0 until the first certified solve), ``rho[r]``, ``xhat[i]``, ``fhat[j]``, with
    output constraints ``output_slack`` [m] (how far the certified bound of the sample's
    gain lies beyond its limit; 0 when it holds), and with ``solver = "ipm"`` ``mpc_solver``
    (the solve that gave the sample's gain, :data:`~orftpc_cosim.control.solution.SOLVE_PATHS`;
    0 for none).
    Solve times go to :attr:`solve_times` (for the metrics, never the trace).

    Parameters
    ----------
    name : str
        Component name.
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

    feedthrough = True
    #: What a user may tune without redesign (the exported FMU's parameters): attribute ->
    #: (description, unit, type).
    tunables = {"u_limit": ("saturation of u, at most the designed umax", "N", "real"),
                "enabled": ("apply u (false: u = 0, the observer keeps running)", "", "boolean")}

    def __init__(self, name: str, model: LPVModel, settings: ORFTPCSettings):
        # the design (cvxpy); a designed controller steps with numpy and scipy only
        from orftpc_cosim.control.offline import OfflineRobustMPC, geometric_states
        from orftpc_cosim.control.online import RobustMPC
        from orftpc_cosim.estimation.design import design_observer

        problems = settings.problems()
        if problems:
            raise ScenarioError(problems, "controller")
        self.s = settings
        nx, ny = model.nx, model.ny
        self.true_state = settings.observer == "true-state"
        inputs = [f"x[{i + 1}]" for i in range(nx)] if self.true_state else \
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
        self.observer = None
        if not self.true_state:
            self.design = designed(design_observer, self.model, settings.observer,
                                   settings.observer_weights())
            cls = DescriptorObserver if settings.observer == "descriptor" else DynamicFaultObserver
            self.observer = cls(self.model, self.design.L, preview=settings.preview)
        n = self.model
        args = (list(zip(n.A, n.B, n.D)), settings.Q * np.eye(nx), settings.R * np.eye(n.nu), 1.0)
        # output rows in SI act on x = Sx x_n: in the model's coordinates, row Sx
        outputs = [(np.asarray(row, float) @ n.Sx, limit) for row, limit in settings.output_rows()]
        extra = dict(output_constraints=outputs, soft=settings.output_form == "soft",
                     slack_weight=settings.slack_weight) if outputs else {}
        if settings.mpc == "offline":
            x1 = np.linalg.solve(n.Sx, np.asarray(settings.offline_state, float))
            self.mpc = designed(
                OfflineRobustMPC,
                *args, geometric_states(x1, settings.offline_levels, settings.offline_ratio),
                lyapunov=settings.lyapunov, disturbance_weight=settings.disturbance_weight,
                **extra)
        else:
            self.mpc = RobustMPC(*args, lyapunov=settings.lyapunov,
                                 disturbance_weight=settings.disturbance_weight,
                                 fast=settings.fast, solver=settings.solver, **extra)
        self.constrained = bool(outputs)
        if self.constrained:
            self.outputs["output_slack"] = Port("output_slack", unit="m")
        # which solve gave the gain, when there are fallbacks (SOLVE_PATHS; 0: none)
        self.solver_path = settings.mpc == "online" and settings.solver == "ipm"
        if self.solver_path:
            self.outputs["mpc_solver"] = Port("mpc_solver")
        self.u_limit, self.enabled = float(settings.umax), True
        self._out = dict.fromkeys(self.outputs, 0.0)
        self._applied: tuple[np.ndarray, np.ndarray] | None = None  # u_n, w of the last sample
        #: Wall time of every MPC solve [s]: for the metrics, never the trace (a seeded run's
        #: trace is reproducible byte for byte).
        self.solve_times: list[float] = []
        #: How far beyond its limit each sample's certified output bound lies (soft form).
        self.slacks: list[float] = []

    def set_inputs(self, values) -> None:
        """The measurements of a sample: run :meth:`make_step` on them."""
        super().set_inputs(values)
        self._out = self.make_step()

    def make_step(self) -> dict[str, float]:
        """One sample: estimate, schedule, solve, ``u``; the outputs of the sample."""
        m, nx, ny = self.model, self.model.nx, self.model.ny
        w = np.atleast_1d(self.u.get("w", 0.0))
        if self.observer is None:
            xn = np.linalg.solve(m.Sx, np.array([self.u[f"x[{i + 1}]"] for i in range(nx)]))
            fn, rho = np.zeros(ny), m.weights(xn)
        else:
            yn = np.linalg.solve(m.Sy, np.array([self.u[f"y_f[{j + 1}]"] for j in range(ny)]))
            un_prev, w_prev = self._applied if self._applied is not None else (None, None)
            est = self.observer.make_step(yn, un_prev, w_prev)
            xn, fn, rho = est.x, est.f, est.rho
        sol = self.mpc.solve(xn)
        self.solve_times.append(sol.solve_time)
        self.slacks.append(sol.slack)
        u = float(sol.u[0]) * float(m.Su[0, 0])
        applied = sol.u
        if not self.enabled or abs(u) > self.u_limit:
            u = min(max(u, -self.u_limit), self.u_limit) if self.enabled else 0.0
            applied = np.array([u / float(m.Su[0, 0])])
        self._applied = (applied, w)
        out = {"u": u,
               "mpc_status": float(STATUS_CODES[sol.status]),
               "gamma": sol.gamma if np.isfinite(sol.gamma) else 0.0}
        out.update({f"rho[{r + 1}]": float(v) for r, v in enumerate(rho)})
        out.update({f"xhat[{i + 1}]": float(v) for i, v in enumerate(m.Sx @ xn)})
        out.update({f"fhat[{j + 1}]": float(v) for j, v in enumerate(m.Sy @ fn)})
        if self.constrained:
            out["output_slack"] = self.slacks[-1]
        if self.solver_path:
            out["mpc_solver"] = float(SOLVE_PATHS.get(sol.path, 0))
        return out

    def get_outputs(self) -> dict[str, float]:
        """The outputs of the last sample (held until the next)."""
        return dict(self._out)

    def __getstate__(self) -> dict:
        """Pickled without the observer's design record (its LMI solution): the gains are in
        the observer, and loading needs no cvxpy."""
        return {**self.__dict__, "design": None}

    def do_step(self, t: float, h: float) -> None:
        """Nothing to advance: the observer advances at the next sample's :meth:`make_step`."""

    @property
    def counts(self) -> dict[str, int]:
        """MPC status counts so far."""
        return dict(self.mpc.counts)
