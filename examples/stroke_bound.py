"""What any actuator force within the limit can achieve on a scenario's bump: the least of each
of the paper's Table 2 metrics, and the least peak stroke against the stroke limit.

A lower bound for every controller, clairvoyant ones included: with the road known in advance
and the plant linear (each LPV vertex in turn, ZOH at Ts), each metric is minimized on its own
over all input sequences with ``|u_k| <= umax`` from rest: the peak ``max_k |s_k|`` by a linear
program, the RMS ``sqrt(mean_k s_k^2)`` by a quadratic one (cvxpy + Clarabel), for the signals
of Table 2 at the samples ``k = 0..n``: body acceleration ``x4' = A_4 x_k + B_4 u_k`` (the
continuous model's row, the sample's force), suspension deflection ``x3`` and tire deflection
``x1``. Each signal is affine in the inputs, ``s = H u + s_0`` (``H`` the lower-triangular
Toeplitz matrix of the signal's Markov parameters, ``s_0`` the passive response), so each
program has the ``n`` inputs as its only variables. No controller can do better on that model
than its row says (minimizing one metric may worsen the others), so a reduction of the paper's
Table 2 beyond it cannot be reached on this road: the ``reachable`` column. When the least peak
stroke is above the stroke limit, no controller can keep the limit, and the MPC's soft stroke
constraint is relaxed there.

Run: ``python examples/stroke_bound.py examples/paper.toml`` (or another scenario file).
"""

import sys

import cvxpy as cp
import numpy as np

from orftpc_cosim.app.metrics import PAPER_TABLE2
from orftpc_cosim.app.scenario import load_scenario
from orftpc_cosim.model.lpv import quarter_car_lpv
from orftpc_cosim.model.quarter_car import continuous_matrices

#: Table 2's signals: name -> (label, index of the state; ``None`` for the acceleration).
SIGNALS = {"body_acc": ("body acc", None), "susp_defl": ("deflection", 2),
           "tire_defl": ("tire", 0)}


def lifted(A: np.ndarray, B: np.ndarray, D: np.ndarray, c: np.ndarray, d: float,
           w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(H, s_0)`` of ``s_k = c x_k + d u_k``, ``x_{k+1} = A x_k + B u_k + D w_k``, ``x_0 = 0``,
    for ``k = 0..n`` (``u_n = 0``): ``H[k, j] = c A^{k-1-j} B`` for ``j < k``, ``d`` for
    ``j = k``; ``s_0`` the response to the road alone."""
    n = len(w)
    markov = np.zeros(n + 1)
    x = B[:, 0].copy()
    for k in range(1, n + 1):
        markov[k] = c @ x
        x = A @ x
    markov[0] = d
    H = np.zeros((n + 1, n))
    for j in range(n):
        H[j:, j] = markov[:n + 1 - j]
    s0, x = np.zeros(n + 1), np.zeros(A.shape[0])
    for k in range(n + 1):
        s0[k] = c @ x
        if k < n:
            x = A @ x + D[:, 0] * w[k]
    return H, s0


def measure(s: np.ndarray, kind: str) -> float:
    """``max_k |s_k|`` (``kind = "max"``) or ``sqrt(mean_k s_k^2)``."""
    return float(np.max(np.abs(s)) if kind == "max" else np.sqrt(np.mean(s**2)))


def least(H: np.ndarray, s0: np.ndarray, umax: float, kind: str) -> tuple[float, np.ndarray]:
    """The least peak (``kind = "max"``) or RMS of ``H u + s_0`` over ``|u| <= umax``, posed
    in units of the passive value and of ``umax`` (unscaled, a 0.04 m stroke against a
    1500 N force, Clarabel reported "optimal" 25% above the least peak), and measured at the
    input found, which is returned with it."""
    scale = measure(s0, kind)
    u = cp.Variable(H.shape[1])
    s = (umax / scale) * H @ u + s0 / scale
    objective = cp.max(cp.abs(s)) if kind == "max" else cp.sum_squares(s) / s0.size
    cp.Problem(cp.Minimize(objective), [cp.abs(u) <= 1]).solve(solver=cp.CLARABEL)
    u = umax * np.clip(u.value, -1, 1)
    return measure(H @ u + s0, kind), u


def paper_change(signal: str, kind: str) -> float:
    """The paper's Table 2 change of a metric, active against passive."""
    (pmax, prms), (amax, arms) = PAPER_TABLE2[signal]
    return amax / pmax - 1 if kind == "max" else arms / prms - 1


def main(path: str) -> None:
    scn = load_scenario(path)
    v = next((v for v in scn.variants if v.controller == "orftpc"), scn.variants[0])
    limit, umax = v.settings.stroke_limit or scn.zmax, v.settings.umax
    model = quarter_car_lpv(scn.model_parameters, scn.Ts, v.settings.beta)
    h = scn.Ts
    t = np.arange(round(scn.stop_time / h)) * h
    w = np.array([(scn.road.z0(tk + h) - scn.road.z0(tk)) / h for tk in t])
    print(f"{path}: umax = {umax:g} N, stroke limit {limit:g} m; each metric minimized on "
          "its own, the road known")
    for r, label in enumerate(("linear, a = 0 (vertex 1)", "linear, a = beta^2 (vertex 2)")):
        Ac, Bc, _ = continuous_matrices(scn.model_parameters, (0.0, v.settings.beta**2)[r])
        A, B, D = model.A[r], model.B[r], model.D[r]
        print(label)
        print(f"  {'metric':<16}{'passive':>11}{'least':>11}{'change':>8}{'paper':>8}"
              f"{'reachable':>11}")
        for signal, (name, i) in SIGNALS.items():
            c, d = (Ac[3], Bc[3, 0]) if i is None else (np.eye(4)[i], 0.0)
            H, s0 = lifted(A, B, D, c, d, w)
            for kind in ("max", "rms"):
                passive = measure(s0, kind)
                best, _ = least(H, s0, umax, kind)
                change, claim = best / passive - 1, paper_change(signal, kind)
                print(f"  {name + ' ' + kind:<16}{passive:11.4g}{best:11.4g}{change:+8.1%}"
                      f"{claim:+8.1%}{'yes' if change <= claim else 'no':>11}")
                if signal == "susp_defl" and kind == "max":
                    stroke = best
        print(f"  least peak stroke {stroke:.4f} m: the limit {limit:g} m "
              f"{'can' if stroke <= limit else 'cannot'} be kept")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "examples/paper.toml")
