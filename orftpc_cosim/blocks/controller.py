r"""Controller slaves for the master: passive, a state-feedback LQR baseline, and ORFTPC.

All are feedthrough components (:mod:`master.component`): the control ``u(k)`` applied over
``[t_k, t_k + Ts]`` is computed from the measurements at ``t_k`` when the master sets them
(``set_inputs``), and held until the next sample (zero-order hold).
"""

from __future__ import annotations

import numpy as np

from master.component import Port, PythonSlave
from orftpc_cosim.control.lqr import lqr_gain
from orftpc_cosim.control.orftpc import ORFTPC, Diagnostics
from orftpc_cosim.control.solution import SOLVE_PATHS, STATUS_CODES
from orftpc_cosim.model.lpv import LPVModel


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
    r"""A designed :class:`~orftpc_cosim.control.orftpc.ORFTPC` as a co-simulation slave.

    Maps ports to the controller's arrays through tables built once, and calls its
    :meth:`~orftpc_cosim.control.orftpc.ORFTPC.step` when the master sets a sample's inputs.

    Inputs ``y_f[1..ny]`` (``x[1..nx]`` without an observer), ``w`` with preview and
    ``w_ahead[1..N-1]`` with the road previewed over ``N`` samples in the MPC. Outputs
    ``u`` and the diagnostics ``mpc_status`` (:data:`~orftpc_cosim.control.solution.
    STATUS_CODES`), ``gamma`` (0 until the first certified solve), ``rho[r]``, ``xhat[i]``,
    ``fhat[j]``, with output constraints ``output_slack`` [m], and with the ipm solver or the
    hybrid MPC ``mpc_solver`` (the solve that gave the sample's gain, :data:`~orftpc_cosim.control.
    solution.SOLVE_PATHS`; 0 for none). Every sample's
    :class:`~orftpc_cosim.control.orftpc.Diagnostics` goes to :attr:`diagnostics` (the
    run's metrics read them; solve times never reach the trace).

    Parameters
    ----------
    name : str
        Component name.
    controller : ORFTPC
        The designed controller.
    preview : bool
        Whether the controller reads the road velocity ``w``.
    constrained : bool
        Whether its MPC has output constraints (the ``output_slack`` output).
    solver_path : bool
        Whether its MPC has fallback solves (the ``mpc_solver`` output).
    """

    feedthrough = True
    #: What a user may tune without redesign (the exported FMU's parameters): attribute ->
    #: (description, unit, type).
    tunables = {"u_limit": ("saturation of u, at most the designed umax", "N", "real"),
                "enabled": ("apply u (false: u = 0, the observer keeps running)", "", "boolean")}

    def __init__(self, name: str, controller: ORFTPC, preview: bool = False,
                 constrained: bool = False, solver_path: bool = False):
        m = controller.model
        measured = [f"x[{i + 1}]" for i in range(m.nx)] if controller.observer is None else \
            [f"y_f[{j + 1}]" for j in range(m.ny)]
        outputs = (["u", "mpc_status", "gamma"]
                   + [f"rho[{r + 1}]" for r in range(m.n_vertices)]
                   + [f"xhat[{i + 1}]" for i in range(m.nx)]
                   + [f"fhat[{j + 1}]" for j in range(m.ny)])
        s = controller.settings
        road = (["w"] if preview else []) + ([f"w_ahead[{i}]" for i in
                                              range(1, s.preview_horizon)]
                                             if s.mpc == "preview" else [])
        super().__init__(name, inputs=measured + road, outputs=outputs)
        if constrained:
            self.outputs["output_slack"] = Port("output_slack", unit="m")
        if solver_path:
            self.outputs["mpc_solver"] = Port("mpc_solver")
        self.controller = controller
        self._measured = measured
        self._road = road
        self._out = dict.fromkeys(self.outputs, 0.0)
        #: Every sample's diagnostics, in order.
        self.diagnostics: list[Diagnostics] = []

    @property
    def u_limit(self) -> float:
        """Saturation of ``u`` [N] (:attr:`ORFTPC.u_limit`)."""
        return self.controller.u_limit

    @u_limit.setter
    def u_limit(self, value: float) -> None:
        self.controller.u_limit = float(value)

    @property
    def enabled(self) -> bool:
        """Whether ``u`` is applied (:attr:`ORFTPC.enabled`)."""
        return self.controller.enabled

    @enabled.setter
    def enabled(self, value: bool) -> None:
        self.controller.enabled = bool(value)

    def set_inputs(self, values) -> None:
        """The measurements of a sample: one :meth:`ORFTPC.step`, its outputs held."""
        self.u.update(values)
        w = [self.u[n] for n in self._road] if self._road else None
        u, d = self.controller.step(np.array([self.u[n] for n in self._measured], float), w)
        self.diagnostics.append(d)
        out = {"u": float(u[0]), "mpc_status": float(STATUS_CODES[d.status]),
               "gamma": d.gamma if np.isfinite(d.gamma) else 0.0}
        out.update({f"rho[{r + 1}]": float(v) for r, v in enumerate(d.rho)})
        out.update({f"xhat[{i + 1}]": float(v) for i, v in enumerate(d.x_hat)})
        out.update({f"fhat[{j + 1}]": float(v) for j, v in enumerate(d.f_hat)})
        if "output_slack" in self.outputs:
            out["output_slack"] = d.slack
        if "mpc_solver" in self.outputs:
            out["mpc_solver"] = float(SOLVE_PATHS.get(d.path, 0))
        self._out = out

    def get_outputs(self) -> dict[str, float]:
        """The outputs of the last sample (held until the next)."""
        return dict(self._out)

    def terminate(self) -> None:
        """Wait for what the MPC runs between samples (the hybrid MPC's worker looking
        ahead, :meth:`~orftpc_cosim.control.hybrid.HybridMPC.wait`), so that nothing of it
        outlives the run."""
        wait = getattr(self.controller.mpc, "wait", None)
        if wait is not None:
            wait()

    def do_step(self, t: float, h: float) -> None:
        """Nothing to advance: the observer advances at the next sample."""
