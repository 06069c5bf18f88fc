"""Per-sample time of the ORFTPC controller's robust MPC over the paper's scenario.

Replays the true-state trajectory of the paper's scenario (one co-simulation) through
RobustMPC for each Lyapunov option and both build paths (``fast``: compiled once, state vector
applied directly, Clarabel called on the cached data; ``naive``: ``Problem.solve`` with the
state as a cvxpy Parameter), and prints the median and 95th percentile per sample, the share
spent inside Clarabel, and the ratios. Solver tolerances are Clarabel's defaults throughout.

Run: ``python benchmarks/mpc_timing.py``.
"""

import warnings
from pathlib import Path

import numpy as np

from orftpc_cosim.lpv import QUARTER_CAR_SX, quarter_car_lpv
from orftpc_cosim.mpc import RobustMPC
from orftpc_cosim.runner import run_scenario
from orftpc_cosim.scenario import load_scenario

warnings.filterwarnings("ignore", message="Solution may be inaccurate")
ROOT = Path(__file__).resolve().parents[1]


def states() -> np.ndarray:
    scn = load_scenario(ROOT / "examples" / "paper.toml")
    scn.variants = [v for v in scn.variants if v.name == "true_state"]
    tr = run_scenario(scn, None, ROOT / "examples").traces["true_state"]
    return tr[[f"plant.x{i}" for i in range(1, 5)]].to_numpy()


def main() -> None:
    xs = states()
    scn = load_scenario(ROOT / "examples" / "paper.toml")
    m = quarter_car_lpv(scn.model_parameters, scn.Ts)
    Sx = np.array(QUARTER_CAR_SX)
    Q, R = np.diag(115.0 / Sx ** 2), np.array([[15.0 / 1500.0 ** 2]])
    print(f"{len(xs)} samples of the paper's scenario, Ts = {scn.Ts * 1e3:.0f} ms")
    print(f"{'lyapunov':<22}{'path':<7}{'median ms':>10}{'p95 ms':>9}{'solver %':>10}"
          f"{'iters':>7}")
    medians = {}
    for lyap in ("parameter-dependent", "common"):
        for fast in (False, True):
            mpc = RobustMPC(list(zip(m.A, m.B)), Q, R, 1500.0, lyapunov=lyap,
                            state_scale=Sx, fast=fast)
            sols = [mpc.solve(x) for x in xs]
            solved = [s for s in sols if s.status != "skipped"]
            t = np.array([s.solve_time for s in solved]) * 1e3
            share = sum(s.solver_time for s in solved) / sum(s.solve_time for s in solved)
            it = np.median([s.iterations for s in solved])
            name = "fast" if fast else "naive"
            medians[(lyap, name)] = np.median(t)
            print(f"{lyap:<22}{name:<7}{np.median(t):10.1f}{np.percentile(t, 95):9.1f}"
                  f"{100 * share:9.0f}%{it:7.0f}   {mpc.counts}")
    for lyap in ("parameter-dependent", "common"):
        print(f"{lyap}: naive / fast = "
              f"{medians[(lyap, 'naive')] / medians[(lyap, 'fast')]:.2f}")
    print(f"parameter-dependent / common (fast) = "
          f"{medians[('parameter-dependent', 'fast')] / medians[('common', 'fast')]:.2f}")


if __name__ == "__main__":
    main()
