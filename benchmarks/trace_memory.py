"""Peak memory of a run against its length: 10^5 and 10^6 steps of a light C FMU (Probe2, 11
outputs of every FMI 2 type), the trace streamed to CSV and Parquet, each run in a fresh
process. Beside it, the same runs keeping every row in memory (``keep=True``), the way the
master worked before traces streamed. Prints peak RSS and the growth from 10^5 to 10^6 steps.

Run: ``python benchmarks/trace_memory.py``.
"""

import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from cfmu import build_c_fmu  # noqa: E402

CHILD = """
import resource, sys
from master import Settings, System, load_fmu, run
fmu, steps, out, keep = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4] == "1"
res = run(System([load_fmu("m", fmu, {"u": 1.0})]), Settings(stop_time=steps * 1e-3, step=1e-3,
          progress=False), out_csv=out, parquet=True, keep=keep)
assert res.rows == steps + 1
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
"""


def peak_mib(fmu: Path, steps: int, keep: bool, tmp: Path) -> float:
    out = tmp / f"trace-{steps}-{int(keep)}.csv"
    done = subprocess.run([sys.executable, "-c", CHILD, str(fmu), str(steps), str(out),
                           "1" if keep else "0"], capture_output=True, text=True, check=True)
    return float(done.stdout.strip())


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        fmu = build_c_fmu("probe2", Path(tmp), ("CoSimulation",))
        print(f"{'trace':<22}{'10^5 steps':>12}{'10^6 steps':>12}{'growth':>10}")
        for label, keep in (("streamed (default)", False), ("every row kept", True)):
            small, large = (peak_mib(fmu, n, keep, Path(tmp)) for n in (10**5, 10**6))
            print(f"{label:<22}{small:10.0f} MiB{large:8.0f} MiB{large - small:7.0f} MiB")


if __name__ == "__main__":
    main()
