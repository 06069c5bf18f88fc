r"""Performance metrics of a run (the paper's Table 2 and more).

For a trace with the plant's ``x1`` (tire deflection), ``x3`` (suspension deflection),
``body_acc``, ``tire_force`` and the control ``u``:

- ``*_max = max_k |s_k|`` and ``*_rms = sqrt(mean_k s_k^2)`` for body acceleration,
  suspension deflection and tire deflection;
- ``u_max``, ``u_rms``; ``tire_load_ratio_max = max_k |F_t| / ((ms + mus) g)``;
- ``stroke_violations``: number of samples with ``|x3| > zmax``.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence

import numpy as np
import pandas as pd

from orftpc_cosim.control.orftpc import Diagnostics
from orftpc_cosim.control.solution import SOLVE_PATHS, STATUS_CODES

#: The paper's Table 2: signal -> ((passive max, passive rms), (active max, active rms)).
PAPER_TABLE2 = {
    "body_acc": ((8.695, 2.432), (6.3232, 1.317)),
    "susp_defl": ((0.0450, 0.0102), (0.0200, 0.0066)),
    "tire_defl": ((0.058, 3.452e-3), (0.0025, 4.7913e-4)),
}


def _max_rms(s: np.ndarray) -> tuple[float, float]:
    return float(np.max(np.abs(s))), float(np.sqrt(np.mean(s ** 2)))


def compute_metrics(trace: pd.DataFrame, columns: dict[str, str], static_load: float,
                    zmax: float) -> dict[str, float]:
    """Metrics of the module docstring.

    Parameters
    ----------
    trace : DataFrame
        One variant's trace.
    columns : dict
        ``{"body_acc", "x1", "x3", "tire_force", "u"}`` -> column name in ``trace``.
    static_load : float
        Static tire load [N].
    zmax : float
        Stroke limit [m].
    """
    out: dict[str, float] = {}
    for key, col in (("body_acc", "body_acc"), ("susp_defl", "x3"), ("tire_defl", "x1")):
        out[f"{key}_max"], out[f"{key}_rms"] = _max_rms(trace[columns[col]].to_numpy(float))
    out["u_max"], out["u_rms"] = _max_rms(trace[columns["u"]].to_numpy(float))
    ft = trace[columns["tire_force"]].to_numpy(float)
    out["tire_load_ratio_max"] = float(np.max(np.abs(ft)) / static_load)
    out["stroke_violations"] = int(np.sum(np.abs(trace[columns["x3"]].to_numpy(float)) > zmax))
    return out


def table2(metrics: dict[str, dict], reference: str = "passive") -> str:
    """A Table 2-style text table of every variant, with the paper's numbers beside.

    Columns: max / RMS of body acceleration, suspension deflection, tire deflection, the
    body-acceleration RMS change against ``reference``, ``u_max`` and stroke violations.

    Parameters
    ----------
    metrics : dict
        Metrics by variant, as in ``metrics.json``.
    reference : dict, optional
        Rows to print below (the paper's Table 2 by default).
    """
    head = (f"{'variant':<28}{'acc max':>9}{'acc rms':>9}{'defl max':>10}{'defl rms':>10}"
            f"{'tire max':>10}{'tire rms':>11}{'d acc rms':>10}{'u max':>8}{'viol':>6}")
    lines = [head, "-" * len(head)]
    ref = metrics.get(reference, {}).get("body_acc_rms")
    for name, m in metrics.items():
        change = (f"{100 * (m['body_acc_rms'] / ref - 1):+.0f}%" if ref and name != reference
                  else "")
        lines.append(
            f"{name:<28}{m['body_acc_max']:9.3f}{m['body_acc_rms']:9.3f}{m['susp_defl_max']:10.4f}"
            f"{m['susp_defl_rms']:10.4f}{m['tire_defl_max']:10.4f}{m['tire_defl_rms']:11.3e}"
            f"{change:>10}{m['u_max']:8.0f}{m['stroke_violations']:6d}")
    for label, idx in (("paper: passive", 0), ("paper: active FTPC", 1)):
        (am, ar), (dm, dr), (tm, tr) = (PAPER_TABLE2[k][idx] for k in
                                         ("body_acc", "susp_defl", "tire_defl"))
        acc = PAPER_TABLE2["body_acc"]
        change = f"{100 * (acc[1][1] / acc[0][1] - 1):+.0f}%" if idx else ""
        lines.append(f"{label:<28}{am:9.3f}{ar:9.3f}{dm:10.4f}{dr:10.4f}{tm:10.4f}{tr:11.3e}"
                     f"{change:>10}{'':>8}{'':>6}")
    return "\n".join(lines)


def controller_metrics(diagnostics: Sequence[Diagnostics], paths: bool,
                       slack: bool) -> dict[str, object]:
    """What a run reports of its ORFTPC controller, from every sample's diagnostics: the
    count of each MPC status, the samples the MPC's clipping changed, the median, the 95th
    and 99th percentiles and the largest solve time [ms]; with ``paths`` the count of each
    solve that gave a gain, with ``slack`` the samples whose certified output bound lies
    beyond its limit and the largest excess.

    Parameters
    ----------
    diagnostics : sequence of Diagnostics
        One per sample, in order.
    paths, slack : bool
        Whether to report the solve paths and the output slack.
    """
    statuses = Counter(d.status for d in diagnostics)
    times = np.array([d.solve_time for d in diagnostics])
    out: dict[str, object] = {
        "mpc_status_counts": {s: statuses[s] for s in STATUS_CODES},
        "mpc_clipped": sum(d.clipped for d in diagnostics),
        "solve_time_median_ms": float(np.median(times) * 1e3),
        "solve_time_p95_ms": float(np.percentile(times, 95) * 1e3),
        "solve_time_p99_ms": float(np.percentile(times, 99) * 1e3),
        "solve_time_max_ms": float(np.max(times) * 1e3)}
    if paths:
        solved = Counter(d.path for d in diagnostics)
        out["mpc_solver_paths"] = {p: solved[p] for p in SOLVE_PATHS}
    if slack:
        s = np.array([d.slack for d in diagnostics])
        out.update(output_slack_samples=int(np.sum(s > 0)),
                   output_slack_max=float(s.max(initial=0.0)))
    return out
