"""Per-sample time of the ORFTPC controller's robust MPC over the paper's scenario, online
(method.md 5.2) against offline (5.3, Wan & Kothare), and their closed-loop cost.

1. Replays the true-state trajectory of the paper's scenario (one co-simulation) through
   each MPC: online ``RobustMPC`` for each Lyapunov option and both build paths (``fast``:
   compiled once, parameters applied to the cached conic data, Clarabel called directly;
   ``naive``: ``Problem.solve`` with cvxpy Parameters), and ``OfflineRobustMPC`` with the
   levels of ``examples/paper.toml``'s ``dynamic_fault_offline`` variant. Prints the median
   and 95th percentile per sample, the share inside Clarabel, and the ratios. Solver
   tolerances are Clarabel's defaults throughout.
2. Runs the scenario closed loop with the dynamic-fault observer, online and offline, and
   prints the body-acceleration RMS and the quadratic cost ``sum x_n' Q x_n + u_n' R u_n``.

Run: ``python benchmarks/mpc_timing.py``.
"""

import warnings
from pathlib import Path

import numpy as np

from orftpc_cosim.app.metrics import compute_metrics
from orftpc_cosim.app.runner import metric_columns, run_scenario
from orftpc_cosim.app.scenario import load_scenario
from orftpc_cosim.control.offline import OfflineRobustMPC, geometric_states
from orftpc_cosim.control.online import RobustMPC
from orftpc_cosim.model.lpv import QUARTER_CAR_SX, quarter_car_lpv

warnings.filterwarnings("ignore", message="Solution may be inaccurate")
ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "examples" / "paper.toml"
STATES = [f"plant.x{i}" for i in range(1, 5)]


def scenario(*names):
    scn = load_scenario(SCENARIO)
    scn.variants = [v for v in scn.variants if v.name in names]
    return scn


def per_sample(mpc, xs) -> dict:
    sols = [mpc.solve(x) for x in xs]
    solved = [s for s in sols if s.status != "skipped"]
    t = np.array([s.solve_time for s in solved]) * 1e3
    return dict(median=np.median(t), p95=np.percentile(t, 95),
                share=sum(s.solver_time for s in solved) / sum(s.solve_time for s in solved),
                iters=np.median([s.iterations for s in solved]), counts=mpc.counts)


def main() -> None:
    scn = scenario("true_state", "dynamic_fault", "dynamic_fault_offline")
    off_settings = next(v.settings for v in scn.variants if v.name == "dynamic_fault_offline")
    Sx = np.array(QUARTER_CAR_SX)
    # the controller's own coordinates: the model normalized by Sx and umax
    m = quarter_car_lpv(scn.model_parameters, scn.Ts).normalized(Sx, [1500.0], [1.0],
                                                                  [1.0, 1.0])
    Q, R = 115.0 * np.eye(4), np.array([[15.0]])
    verts = list(zip(m.A, m.B))
    runs = run_scenario(scn, None, SCENARIO.parent)
    xs = runs.traces["true_state"][STATES].to_numpy() / Sx

    print(f"{len(xs)} samples of the paper's scenario, Ts = {scn.Ts * 1e3:.0f} ms")
    print(f"{'lyapunov':<22}{'mode':<15}{'median ms':>10}{'p95 ms':>9}{'solver %':>10}"
          f"{'iters':>7}")
    med = {}
    for lyap in ("parameter-dependent", "common"):
        for mode in ("online naive", "online fast", "offline"):
            if mode == "offline":
                states = geometric_states(np.asarray(off_settings.offline_state) / Sx,
                                          off_settings.offline_levels, off_settings.offline_ratio)
                mpc = OfflineRobustMPC(verts, Q, R, 1.0, states, lyapunov=lyap)
            else:
                mpc = RobustMPC(verts, Q, R, 1.0, lyapunov=lyap, fast=mode == "online fast")
            r = per_sample(mpc, xs)
            med[(lyap, mode)] = r["median"]
            print(f"{lyap:<22}{mode:<15}{r['median']:10.4f}{r['p95']:9.4f}"
                  f"{100 * r['share']:9.0f}%{r['iters']:7.0f}   {r['counts']}")
            if mode == "offline":
                print(f"{'':<22}{'':<15}offline design: {mpc.design_time:.2f} s for "
                      f"{len(mpc.levels)} levels")
    for lyap in ("parameter-dependent", "common"):
        print(f"{lyap}: online naive / online fast = "
              f"{med[(lyap, 'online naive')] / med[(lyap, 'online fast')]:.2f}, "
              f"online fast / offline = {med[(lyap, 'online fast')] / med[(lyap, 'offline')]:.0f}")
    print(f"online fast: parameter-dependent / common = "
          f"{med[('parameter-dependent', 'online fast')] / med[('common', 'online fast')]:.2f}")

    print("\nclosed loop, dynamic-fault observer, road unknown (examples/paper.toml)")
    Qn, Rn = 115.0, 15.0
    for name in ("dynamic_fault", "dynamic_fault_offline"):
        tr = runs.traces[name]
        met = compute_metrics(tr, metric_columns(scn), scn.model_parameters.static_tire_load,
                              scn.zmax)
        xn = tr[STATES].to_numpy() / Sx
        un = tr["controller.u"].to_numpy() / 1500.0
        J = float(np.sum(Qn * np.sum(xn ** 2, axis=1) + Rn * un ** 2))
        st = runs.metrics[name]["solve_time_median_ms"]
        print(f"{name:<24} body acc RMS {met['body_acc_rms']:.3f} m/s^2, u max "
              f"{met['u_max']:.0f} N, cost J = {J:.4g}, controller median {st:.4f} ms")


if __name__ == "__main__":
    main()
