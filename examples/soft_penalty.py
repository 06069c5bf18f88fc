"""The soft output limit's exact penalty on a scenario (method.md 7.4): how far each penalty
relaxes the limit against the least relaxation, and the multiplier the penalty must exceed.

The soft form solves one program per sample: ``min gamma + rho sum(sigma)`` with the output
bounds ``(Z_o)_jj <= z_max,j^2 + sigma_j``, ``sigma >= 0``. Where the hard problem is
feasible and ``rho`` exceeds the multiplier of its output bound, the solution is the hard
optimum. Printed:

- at the outermost state of the scenario's offline variant (``offline_state``), where the limit
  cannot be certified: the least relaxation (``min sum(sigma)`` with ``gamma`` free, Clarabel),
  then, for each penalty, the relaxation and ``gamma`` of the online MPC's one soft solve
  (the interior-point method): the relaxation falls towards the least one as ``gamma`` grows;
- along the closed loop of the scenario's online dynamic-fault variant: at every sample whose
  limit the MPC certified without relaxing it, the multiplier of the hard program's output
  bound (``RobustMPC.output_multipliers``: the dual at the interior-point method's central
  point, solved cold, a function of the state alone; Clarabel's status at these often
  near-degenerate states moved with 1e-9 in the states, and with it which samples it
  counted), its median and largest value (below ``slack_weight`` there: where the soft
  solve keeps the limit, its optimality conditions say so); then the samples where the soft
  solve relaxed the limit although the hard problem has a solution (its multiplier above
  ``slack_weight``: where one solve per sample gives up the limit to save cost), and by how
  much.

Run: ``python examples/soft_penalty.py examples/paper_stroke.toml``.
"""

from __future__ import annotations

import contextlib
import io
import sys
import tempfile
import warnings
from pathlib import Path

import cvxpy as cp
import numpy as np
import pandas as pd

from orftpc_cosim.app.cli import main as cli
from orftpc_cosim.app.runner import sensor_matrix
from orftpc_cosim.app.scenario import load_scenario
from orftpc_cosim.control.lmi import output_bounds
from orftpc_cosim.control.online import RobustMPC
from orftpc_cosim.control.orftpc import design_controller
from orftpc_cosim.control.settings import ORFTPCSettings
from orftpc_cosim.control.solution import STATUS_CODES
from orftpc_cosim.model.lpv import quarter_car_lpv

#: The penalties compared.
PENALTIES = (1e3, 1e5, 1e6, 1e7)


def designed_mpc(scn, variant) -> tuple[RobustMPC, np.ndarray]:
    """The variant's online MPC as designed for the scenario, and its state scaling ``Sx``."""
    model = quarter_car_lpv(scn.model_parameters, scn.Ts, variant.settings.beta,
                            sensor_matrix(variant.sensors))
    ctrl = design_controller(model, variant.settings)
    return ctrl.mpc, ctrl.model.Sx


def with_arguments(mpc: RobustMPC, **changes) -> RobustMPC:
    """The same MPC with some constructor arguments changed."""
    return RobustMPC(**{**mpc._arguments, **changes})


def relaxation(mpc: RobustMPC, zbound: float, sigma: float, s: float) -> float:
    """The relaxation [output units] of the scaled bound ``zbound + sigma`` at state norm
    ``s``: ``(sqrt(zbound + sigma) s - 1) z_max`` (the outputs normalized by their limits)."""
    return float((np.sqrt(zbound + sigma) * s - 1) * mpc.p.zmax[0])


def least_relaxation(mpc: RobustMPC, xn: np.ndarray) -> float:
    """The least relaxation of the output limit at ``xn`` with ``gamma`` free."""
    prog, s = mpc.program, float(np.linalg.norm(xn))
    bound = output_bounds(mpc.p, s, mpc.p.strict)
    prog.set_values(xn / s, s, mpc.p.strict, bound)
    cp.Problem(cp.Minimize(cp.sum(prog.sigma)), prog.problem.constraints).solve(
        solver=cp.CLARABEL)
    return relaxation(mpc, bound[0], float(prog.sigma.value[0]), s)


def main(path: str) -> None:
    warnings.simplefilter("ignore")  # Clarabel's "inaccurate" warnings (least_relaxation)
    scn = load_scenario(path)
    online = next(v for v in scn.variants if v.controller == "orftpc"
                  and v.settings.mpc == "online" and v.settings.observer == "dynamic-fault")
    offline = next(v for v in scn.variants if v.settings.mpc == "offline")
    mpc, Sx = designed_mpc(scn, online)
    xn = np.linalg.solve(Sx, np.asarray(offline.settings.offline_state, float))
    limit = float(mpc.p.zmax[0])
    print(f"{path}: output limit {limit:g} m, default slack_weight "
          f"{ORFTPCSettings().slack_weight:g}")
    print(f"at the offline outermost state {list(offline.settings.offline_state)}: "
          f"least relaxation {1e3 * least_relaxation(mpc, xn):.1f} mm (gamma free)")
    print(f"  {'slack_weight':>12}{'relaxation':>14}{'gamma':>11}")
    for rho in PENALTIES:
        sol = with_arguments(mpc, slack_weight=rho, solver="ipm").solve(xn)
        state = "" if sol.certified else f" ({sol.status})"
        print(f"  {rho:12.0e}{1e3 * sol.slack:11.1f} mm{sol.gamma:11.3g}{state}")
    hard = with_arguments(mpc, soft=False, solver="ipm")
    with tempfile.TemporaryDirectory() as tmp, contextlib.redirect_stdout(io.StringIO()):
        cli(["run", path, "--out", tmp, "--quiet", "--no-figures", "--variant", online.name])
        tr = pd.read_csv(Path(tmp) / "variants" / online.name / "trace.csv")
    xhat = tr[[f"controller.xhat[{i}]" for i in range(1, 5)]].to_numpy()
    slack = tr["controller.output_slack"].to_numpy()
    kept = (slack == 0) & (tr["controller.mpc_status"].to_numpy() == STATUS_CODES["optimal"])
    relaxed = slack > 0

    def multipliers(rows: np.ndarray) -> list:
        """The hard program's largest output multiplier at each of ``rows`` (or ``None``)."""
        out = (hard.output_multipliers(np.linalg.solve(Sx, x)) for x in xhat[rows])
        return [None if m is None else float(m.max()) for m in out]

    got = np.array([m for m in multipliers(kept) if m is not None])
    print(f"closed loop of {online.name}: {kept.sum()} samples with the limit certified "
          f"unrelaxed, {len(got)} solved hard; multiplier median {np.median(got):.3g}, "
          f"largest {got.max():.3g}")
    held = [(z, m) for z, m in zip(slack[relaxed], multipliers(relaxed)) if m is not None]
    line = f"  {relaxed.sum()} samples relaxed it; {len(held)} of them have a hard solution"
    if held:
        z, m = np.array(held).T
        line += (f", multiplier {m.min():.3g} to {m.max():.3g}: relaxed by at most "
                 f"{1e3 * z.max():.1f} mm")
    print(line)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "examples/paper_stroke.toml")
