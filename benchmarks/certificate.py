"""Per-candidate time of the online MPC's certificate (``lmi.certificate_margin``, compiled)
against the same LMIs assembled by numpy from Python and their smallest eigenvalues by
``numpy.linalg.eigvalsh`` (what the certificate cost before it was compiled), side by side
in one run, on the candidates the ipm certifies along the paper's true-state trajectory:
parameter-dependent and common Lyapunov matrix, without and with the stroke limit (0.045 m,
soft). Prints the median microseconds per candidate and their ratio (that the two margins
agree, tests/unit/test_certificate.py checks on every form of the problem).

Run: ``python benchmarks/certificate.py``.
"""

import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np

import orftpc_cosim.control.online as online
from orftpc_cosim.app.runner import run_scenario
from orftpc_cosim.app.scenario import load_scenario
from orftpc_cosim.control.lmi import LMIVariables, certificate_margin, mpc_lmis
from orftpc_cosim.control.online import RobustMPC
from orftpc_cosim.model.lpv import QUARTER_CAR_SX, quarter_car_lpv

#: The paper's scenario (the earlier defaults, as benchmarks/mpc_timing.py replays it).
SCENARIO = Path(__file__).resolve().parents[1] / "examples" / "paper_untuned.toml"
STATES = [f"plant.x{i}" for i in range(1, 5)]
#: numpy's block assembly in place of cvxpy's (mpc_lmis calls ``lib.bmat``).
NUMPY = SimpleNamespace(bmat=np.block)


def numpy_margin(p, c, d, s, zbound) -> float:
    """The certificate from Python: mpc_lmis assembled by numpy, eigvalsh batched by size."""
    M = c.M * len(p.A) if p.common else c.M
    v = LMIVariables(c.gamma, c.X, c.X + c.X.T, c.Y, M, c.Z, c.Zo)
    worst = min(1.0 - float(np.max(np.diag(c.Z))), c.gamma)
    if p.nz:
        worst = min(worst, float(np.min(zbound - np.diag(c.Zo))))
    by_size: dict[int, list] = {}
    for _, m in mpc_lmis(NUMPY, p, v, d[:, None], uscale=s, dscale=1.0 / s):
        by_size.setdefault(m.shape[0], []).append(0.5 * (m + m.T))
    for ms in by_size.values():
        worst = min(worst, float(np.min(np.linalg.eigvalsh(np.stack(ms))[:, 0])))
    return worst


def candidates(mpc, xs) -> list:
    """The arguments of every certificate the MPC checks along ``xs``."""
    seen = []
    check = online.certificate_margin

    def recording(*args):
        seen.append(args)
        return check(*args)

    online.certificate_margin = recording
    try:
        for x in xs:
            mpc.solve(x)
    finally:
        online.certificate_margin = check
    return seen


def per_call(f, args) -> np.ndarray:
    out = []
    for a in args:
        t = time.perf_counter()
        f(*a)
        out.append(time.perf_counter() - t)
    return np.array(out) * 1e6


def main() -> None:
    scn = load_scenario(SCENARIO)
    scn.variants = [v for v in scn.variants if v.name == "true_state"]
    runs = run_scenario(scn, None, SCENARIO.parent, progress=False)
    Sx = np.array(QUARTER_CAR_SX)
    xs = runs.traces["true_state"][STATES].to_numpy() / Sx
    m = quarter_car_lpv(scn.model_parameters, scn.Ts).normalized(Sx, [1500.0], [1.0],
                                                                  [1.0, 1.0])
    verts = list(zip(m.A, m.B))
    Q, R = 115.0 * np.eye(4), np.array([[15.0]])
    stroke = [([0.0, 0.0, 1.0, 0.0], 0.045 / Sx[2])]
    print(f"{'lyapunov':<21}{'stroke':>7}{'candidates':>11}{'compiled us':>13}"
          f"{'numpy us':>10}{'numpy / compiled':>18}")
    for lyap in ("parameter-dependent", "common"):
        for limit in (None, stroke):
            mpc = RobustMPC(verts, Q, R, 1.0, lyapunov=lyap, solver="ipm",
                            output_constraints=limit)
            args = candidates(mpc, xs)
            compiled = per_call(certificate_margin, args)
            numpy = per_call(numpy_margin, args)
            print(f"{lyap:<21}{'on' if limit else 'off':>7}{len(args):>11}"
                  f"{np.median(compiled):13.1f}{np.median(numpy):10.1f}"
                  f"{np.median(numpy) / np.median(compiled):18.1f}")
    print("median microseconds per candidate the ipm found along the paper's true-state "
          "trajectory")


if __name__ == "__main__":
    main()
