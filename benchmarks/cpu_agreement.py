"""How far a scenario's metrics move with the CPU: the same run under two OpenBLAS kernels
(``OPENBLAS_CORETYPE``, set here in the child processes only, never in tests or CI), two
runs side by side; prints the largest relative difference of every Table 2 metric, per
variant, that of the observer design's ``gamma`` and margin, and the integer diagnostics that
differ.

    python benchmarks/cpu_agreement.py [SCENARIO] [--kernels Haswell Sandybridge]

Kernels the machine's CPU cannot run are refused by OpenBLAS itself (it falls back); on x86
with FMA, Haswell (FMA) against Sandybridge (no FMA) stands in for two users' CPUs.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
METRICS = ("body_acc_max", "body_acc_rms", "susp_defl_max", "susp_defl_rms", "tire_defl_max",
           "tire_defl_rms", "u_max", "u_rms")
#: The observer design's figures (variants with an observer).
DESIGN = ("observer_gamma", "observer_margin")
WALL_CLOCK = ("wall_time_s", "solve_time_median_ms", "solve_time_p95_ms",
    "solve_time_p99_ms", "solve_time_max_ms")


def run(scenario: Path, kernel: str, out: Path) -> dict:
    """The scenario's metrics.json with ``OPENBLAS_CORETYPE=kernel``."""
    env = {**os.environ, "OPENBLAS_CORETYPE": kernel}
    subprocess.run([sys.executable, "-m", "orftpc_cosim.app.cli", "run", str(scenario),
                    "--out", str(out), "--quiet", "--no-figures"], env=env, check=True,
                   stdout=subprocess.DEVNULL)
    return json.loads((out / "metrics.json").read_text())["variants"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", default=str(ROOT / "examples" / "paper.toml"))
    ap.add_argument("--kernels", nargs=2, default=["Haswell", "Sandybridge"])
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp, ThreadPoolExecutor(2) as pool:
        # side by side, one child process per core
        a, b = pool.map(lambda k: run(Path(args.scenario), k, Path(tmp) / k), args.kernels)
    print(f"{args.scenario}: {args.kernels[0]} against {args.kernels[1]}")
    print(f"{'variant':32s} {'metrics':>9s} {'observer':>9s}  integer diagnostics that differ")
    worst = 0.0

    def apart(v: str, keys) -> float:
        keys = [k for k in keys if k in a[v]]
        return max((abs(a[v][k] - b[v][k]) / abs(a[v][k]) if a[v][k] else abs(b[v][k])
                    for k in keys), default=0.0)

    for v in a:
        d, o = apart(v, METRICS), apart(v, DESIGN)
        worst = max(worst, d, o)
        ints = [k for k in a[v] if k not in WALL_CLOCK and not isinstance(a[v][k], float)
                and a[v][k] != b[v][k]]
        design = f"{o:9.2e}" if DESIGN[0] in a[v] else f"{'-':>9s}"
        print(f"{v:32s} {d:9.2e} {design}  {', '.join(ints) or '-'}")
    print(f"largest: {worst:.2e}")


if __name__ == "__main__":
    main()
