"""The least peak stroke any actuator force within the limit can achieve on a scenario's bump.

A lower bound for every controller, clairvoyant ones included: with the road known in advance
and the plant linear (each LPV vertex in turn, ZOH at Ts), minimize the peak |x3| over all
input sequences with |u| <= umax: a linear program (cvxpy + Clarabel). When the bound is above
the stroke limit, no controller can keep the limit on that road, and the MPC's soft stroke
constraint is relaxed there.

Run: ``python examples/stroke_bound.py examples/paper.toml`` (or another scenario file).
"""

import sys

import cvxpy as cp
import numpy as np

from orftpc_cosim.app.scenario import load_scenario
from orftpc_cosim.model.lpv import quarter_car_lpv


def least_peak_stroke(A: np.ndarray, B: np.ndarray, D: np.ndarray, w: np.ndarray,
                      umax: float) -> tuple[float, float]:
    """The least ``max_k |x3(k)|`` over ``|u_k| <= umax`` from ``x(0) = 0`` with road
    velocity ``w_k``, and the same with ``u = 0`` (passive)."""
    n = len(w)
    u = cp.Variable(n)
    x = cp.Variable((n + 1, 4))
    cons = [x[0] == 0, cp.abs(u) <= umax]
    cons += [x[k + 1] == A @ x[k] + B[:, 0] * u[k] + D[:, 0] * w[k] for k in range(n)]
    peak = cp.Problem(cp.Minimize(cp.max(cp.abs(x[:, 2]))), cons)
    peak.solve(solver=cp.CLARABEL)
    xp = np.zeros(4)
    passive = 0.0
    for k in range(n):
        xp = A @ xp + D[:, 0] * w[k]
        passive = max(passive, abs(xp[2]))
    return float(peak.value), passive


def main(path: str) -> None:
    scn = load_scenario(path)
    v = next((v for v in scn.variants if v.controller == "orftpc"), scn.variants[0])
    limit = v.settings.stroke_limit or scn.zmax
    model = quarter_car_lpv(scn.model_parameters, scn.Ts, v.settings.beta)
    h = scn.Ts
    t = np.arange(round(scn.stop_time / h)) * h
    w = np.array([(scn.road.z0(tk + h) - scn.road.z0(tk)) / h for tk in t])
    print(f"{path}: umax = {v.settings.umax:g} N, stroke limit {limit:g} m")
    print(f"{'model':<32}{'passive peak':>14}{'least peak':>12}{'limit kept':>12}")
    for label, A, B, D in (("linear, a = 0 (vertex 1)", model.A[0], model.B[0], model.D[0]),
                           ("linear, a = beta^2 (vertex 2)", model.A[1], model.B[1], model.D[1])):
        best, passive = least_peak_stroke(A, B, D, w, v.settings.umax)
        print(f"{label:<32}{passive:12.4f} m{best:10.4f} m{'yes' if best <= limit else 'no':>12}")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "examples/paper.toml")
