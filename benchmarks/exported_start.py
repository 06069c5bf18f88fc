"""How long an exported online controller (``solver = "ipm"``) takes to instantiate, the first
time on a machine and after: each in a fresh process, the way ``cosim run`` or another
importer loads it (a new temporary folder per run), with a fresh FMU cache.

    python benchmarks/exported_start.py [SCENARIO] [--variant NAME]

The first instantiation copies the bundled sources to the per-user cache and compiles the
solver there (numba); later ones load the compiled code.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
INSTANTIATE = """
import sys
from fmpy import extract, instantiate_fmu, read_model_description
fmu = sys.argv[1]
inst = instantiate_fmu(extract(fmu), read_model_description(fmu))
inst.terminate()
inst.freeInstance()
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", default=str(ROOT / "examples" / "paper.toml"))
    ap.add_argument("--variant", default="dynamic_fault")
    ap.add_argument("--runs", type=int, default=3)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "export"
        subprocess.run([sys.executable, "-m", "orftpc_cosim.app.cli", "export", args.scenario,
                        "--variant", args.variant, "--out", str(out)], check=True,
                       stdout=subprocess.DEVNULL)
        fmu = str(out / "ORFTPCController.fmu")
        env = {**os.environ, "ORFTPC_COSIM_CACHE": str(Path(tmp) / "cache")}
        times = []
        for _ in range(args.runs):
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-c", INSTANTIATE, fmu], check=True, cwd=tmp,
                           env=env)
            times.append(time.perf_counter() - t0)
    print(f"{args.scenario} {args.variant}: instantiation in a fresh process, whole process")
    for i, t in enumerate(times, 1):
        print(f"  run {i}: {t:6.1f} s")
    print(f"first / later (median): {times[0] / sorted(times[1:])[len(times[1:]) // 2]:.1f}x")


if __name__ == "__main__":
    main()
