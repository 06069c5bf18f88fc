"""Settings of the ORFTPC controller (method.md sections 4-5), validated as a whole.

They live beside the controller design that consumes them
(:func:`~orftpc_cosim.control.orftpc.design_controller`); the scenario (``app``) fills them
from a file, and nothing here depends on the app.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from orftpc_cosim.control.solution import LYAPUNOV, SOLVERS
from orftpc_cosim.model.lpv import QUARTER_CAR_SX

if TYPE_CHECKING:
    from orftpc_cosim.estimation.design import ObserverWeights

OBSERVERS = ("descriptor", "dynamic-fault", "true-state")
STATES = ("x1", "x2", "x3", "x4")
MPC_MODES = ("online", "offline", "hybrid", "preview")
#: The largest weight a setting takes: beyond it the normalized LMIs cannot be posed.
LARGEST = 1e12


@dataclass
class ORFTPCSettings:
    """Settings of the ORFTPC controller (method.md sections 4-5)."""

    observer: str = "dynamic-fault"
    """``"descriptor"`` (eq. 9), ``"dynamic-fault"`` (4.4) or ``"true-state"`` (reference)."""
    preview: bool = False
    """Whether the road velocity ``w`` is known to the observer (4.3)."""
    acc_weight: float = 0.0
    """Weight of the body acceleration [per (m/s^2)^2] in the MPC's stage cost, beside ``Q``
    and ``R`` (method.md 5.2): 0, none."""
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
    """Use the compiled fast path of :class:`~orftpc_cosim.control.online.RobustMPC`."""
    solver: str = "ipm"
    """The online MPC's solver: ``"ipm"`` (the default: the warm-started interior-point
    method, :mod:`~orftpc_cosim.control.ipm`, with a cold start and Clarabel as fallbacks;
    certified at every sample and its gains do not move with the CPU, where Clarabel's
    "inaccurate" answers moved the closed loop by several percent) or ``"clarabel"``. An
    exported controller compiles the ipm once per machine
    (:func:`orftpc_cosim.app.exported.forwarding.stable_sources`)."""
    mpc: str = "online"
    """``"online"`` (method.md 5.2, one LMI solve per sample), ``"offline"`` (5.3, Wan &
    Kothare's nested ellipsoids: the real-time mode) or ``"hybrid"`` (5.4: a reduced problem
    over a library of certified online solutions every sample, the online problem at least
    every ``hybrid_period`` samples) or ``"preview"`` (5.5: the road previewed over
    ``preview_horizon`` samples in the prediction, the robust MPC's LMIs beyond it; needs
    ``preview = true``)."""
    offline_state: list[float] | None = None
    """Outermost state of the offline levels [SI units]; required with ``mpc = "offline"`` and
    ``"hybrid"`` (whose library starts with the solutions at the offline levels' states) and
    ``"preview"`` (whose terminal ellipsoid contains it)."""
    offline_levels: int = 20
    """Number of offline levels."""
    offline_ratio: float = 0.8
    """Size ratio of consecutive offline levels, in ``(0, 1)``."""
    hybrid_period: int = 100
    """The hybrid MPC solves the online problem at least every this many samples."""
    hybrid_ratio: float = 1.1
    """... where the reduced problem's penalized cost per ``|x|^2`` exceeds this times the
    last online solve's, and where it relaxes an output limit (method.md 5.4)."""
    hybrid_size: int = 48
    """The most certified solutions the hybrid MPC's library keeps."""
    hybrid_iterations: int = 0
    """Interior-point steps per sample of a full solve in progress, beside the reduced solve
    (``solver = "ipm"``); 0: each full solve within the sample that asks for it."""
    hybrid_ahead: bool = False
    """The hybrid MPC decides and runs its full solves two samples ahead, on a worker thread
    between samples, at the state extrapolated from the last three (method.md 5.4): each
    sample's gain the reduced problem's; the same run, to the bit, however fast the worker."""
    preview_horizon: int = 20
    """Samples of road preview in the prediction of ``mpc = "preview"`` (method.md 5.5)."""
    stroke_limit: float | None = None
    """Suspension stroke limit [m]: ``|x3| <= stroke_limit`` becomes a constraint of the MPC
    (Kothare's output constraint), beside the actuator limit; ``None``: none."""
    output_constraints: list | None = None
    """Other constrained outputs, for other plants: tables ``{ row = [c1, c2, c3, c4],
    limit = z_max }`` (``|row . x| <= z_max``, SI units) or ``{ state = "x3", limit = ... }``."""
    output_form: str = "soft"
    """``"soft"``: one solve per sample with the limits relaxed by a slack under an exact
    penalty: zero where the limits can be certified, else where one more unit of relaxation
    would lower the cost bound by less than ``slack_weight`` (the slack is recorded);
    ``"hard"``: where the limits cannot be certified the sample keeps the last gain."""
    slack_weight: float = 1e6
    """The penalty of the soft limits' slack (method.md 7.4): above the limits' multiplier,
    the soft form's solution is the hard one wherever that is feasible."""

    def output_rows(self) -> list[tuple[list[float], float]]:
        """Every output constraint as ``(row, limit)`` in SI units: the stroke limit first."""
        rows = [([0.0, 0.0, 1.0, 0.0], self.stroke_limit)] if self.stroke_limit is not None \
            else []
        for c in self.output_constraints or []:
            row = c.get("row") if "row" in c else [float(s == c.get("state")) for s in STATES]
            rows.append((list(row), c.get("limit")))
        return rows

    def observer_weights(self) -> ObserverWeights:
        """The observer LMI's weights (:func:`~orftpc_cosim.estimation.design.design_observer`)."""
        from orftpc_cosim.estimation.design import ObserverWeights  # cvxpy: design time only

        return ObserverWeights(road=self.road_weight, fault_increment=self.fault_increment,
                               noise=self.noise_weight, decay=self.decay,
                               fault_error=self.fault_error_weight)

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
        if self.solver not in SOLVERS:
            out.append(f"controller solver {self.solver!r} is unknown; expected one of "
                       f"{list(SOLVERS)}")
        if self.mpc not in MPC_MODES:
            out.append(f"controller mpc {self.mpc!r} is unknown; expected one of "
                       f"{list(MPC_MODES)}")
        if self.mpc in ("offline", "hybrid", "preview") or self.offline_state is not None:
            need("offline_state", isinstance(self.offline_state, list)
                 and len(self.offline_state) == 4 and all(_finite(v) for v in self.offline_state)
                 and any(v != 0 for v in self.offline_state),
                 f"4 finite numbers, not all zero (required with mpc = {self.mpc!r})"
                 if self.mpc != "online" else "4 finite numbers, not all zero")
        if self.mpc == "hybrid" and self.disturbance_weight is not None:
            out.append("controller disturbance_weight is set with mpc = 'hybrid'; expected it "
                       "absent (the disturbance row is not homogeneous in the LMIs' matrices, "
                       "so combinations of solutions are not certified)")
        if self.mpc == "preview":
            if self.preview is not True:
                out.append(f"controller preview = {self.preview!r} with mpc = 'preview'; "
                           "expected true (the MPC previews the road, so it must be known)")
            if self.disturbance_weight is not None:
                out.append("controller disturbance_weight is set with mpc = 'preview'; "
                           "expected it absent (the road is known over the horizon)")
            if self.output_form != "soft":
                out.append(f"controller output_form = {self.output_form!r} with mpc = "
                           "'preview'; expected 'soft' (its limits hold over the horizon "
                           "under an exact penalty)")
        need("preview_horizon", _integer(self.preview_horizon)
             and 1 <= self.preview_horizon <= 500, "an integer in [1, 500]")
        need("offline_levels",
             _integer(self.offline_levels) and 1 <= self.offline_levels <= 1000,
             "an integer in [1, 1000]")
        need("offline_ratio", _finite(self.offline_ratio) and 0 < self.offline_ratio < 1,
             "a number in (0, 1)")
        need("hybrid_period", _integer(self.hybrid_period) and 1 <= self.hybrid_period <= 10**6,
             "an integer in [1, 1000000]")
        need("hybrid_ratio", _finite(self.hybrid_ratio) and 1 <= self.hybrid_ratio <= LARGEST,
             f"a number in [1, {LARGEST:g}]")
        need("hybrid_iterations", _integer(self.hybrid_iterations)
             and 0 <= self.hybrid_iterations <= 1000, "an integer in [0, 1000]")
        need("hybrid_ahead", isinstance(self.hybrid_ahead, bool), "true or false")
        if self.hybrid_ahead is True and _integer(self.hybrid_iterations) \
                and self.hybrid_iterations:
            out.append(f"controller hybrid_ahead = true with hybrid_iterations = "
                       f"{self.hybrid_iterations}; expected hybrid_iterations = 0 (the full "
                       "solves run ahead, or in parts)")
        levels = self.offline_levels if self.mpc == "hybrid" and _integer(self.offline_levels) \
            else 1
        need("hybrid_size", _integer(self.hybrid_size) and levels <= self.hybrid_size <= 10000,
             f"an integer in [{levels}, 10000] (at least offline_levels with mpc = 'hybrid')")
        need("stroke_limit", self.stroke_limit is None or positive(self.stroke_limit),
             "a number > 0 [m] or absent")
        need("output_form", self.output_form in ("soft", "hard"), "'soft' or 'hard'")
        need("slack_weight", positive(self.slack_weight), f"a number in (0, {LARGEST:g}]")
        need("acc_weight", _finite(self.acc_weight) and 0 <= self.acc_weight <= LARGEST,
             f"a number in [0, {LARGEST:g}]")
        out += _output_problems(self.output_constraints)
        return out


def _output_problems(constraints) -> list[str]:
    """Every problem of the ``output_constraints`` tables."""
    if constraints is None:
        return []
    if not isinstance(constraints, list):
        return [f"controller output_constraints = {constraints!r} is invalid; expected a list "
                "of tables"]
    out = []
    for i, c in enumerate(constraints):
        where = f"controller output_constraints[{i}]"
        if not isinstance(c, dict) or set(c) - {"row", "state", "limit"} \
                or ("row" in c) == ("state" in c) or "limit" not in c:
            out.append(f"{where} = {c!r} is invalid; expected {{ row = [4 numbers] or state = "
                       "'x1'..'x4', limit = z_max }")
            continue
        if "row" in c and not (isinstance(c["row"], list) and len(c["row"]) == 4
                               and all(_finite(v) for v in c["row"]) and any(c["row"])):
            out.append(f"{where}.row = {c['row']!r} is invalid; expected 4 finite numbers, not "
                       "all zero")
        if "state" in c and c["state"] not in STATES:
            out.append(f"{where}.state = {c['state']!r} is unknown; expected one of "
                       f"{list(STATES)}")
        if not (_finite(c["limit"]) and c["limit"] > 0):
            out.append(f"{where}.limit = {c['limit']!r} is invalid; expected a number > 0")
    return out


def _integer(x) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)


def _finite(x) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)
