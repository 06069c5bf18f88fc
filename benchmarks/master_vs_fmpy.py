"""The master against fmpy's own ``simulate_fmu`` on the same FMU, steps and output grid.

Three FMUs: ``Probe2`` and ``Probe3``, light compiled C FMUs (the test FMUs of
``tests/c_fmus``, FMI 2 with 11 outputs and FMI 3 with 24 of every type, so the per-step
bookkeeping of the master is what is measured), and the shipped pythonfmu ``QuarterCar``
(whose Python model dominates). Both record every output in memory
(no trace file), best of 3. Prints the wall times and the ratio master / simulate_fmu.

Run: ``python benchmarks/master_vs_fmpy.py``.
"""

import sys
import tempfile
import time
from pathlib import Path

from fmpy import read_model_description, simulate_fmu

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from cfmu import build_c_fmu  # noqa: E402

from fmu_models import cached_fmu  # noqa: E402
from master import Settings, System, load_fmu, run  # noqa: E402

N, H = 10_000, 0.001


def best_of_3(fmu: str, start: dict) -> tuple[float, float]:
    outputs = [v.name for v in read_model_description(fmu).modelVariables
               if v.causality == "output"]
    rows = []
    for _ in range(3):
        t0 = time.perf_counter()
        simulate_fmu(fmu, stop_time=N * H, step_size=H, output_interval=H, start_values=start,
                     output=outputs, fmi_type="CoSimulation")
        t_fmpy = time.perf_counter() - t0
        t0 = time.perf_counter()
        run(System([load_fmu("m", fmu, start)]), Settings(stop_time=N * H, step=H,
                                                          progress=False))
        t_master = time.perf_counter() - t0
        rows.append((t_master, t_fmpy))
    return min(r[0] for r in rows), min(r[1] for r in rows)


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        probe2 = str(build_c_fmu("probe2", Path(tmp), ("CoSimulation",)))
        probe3 = str(build_c_fmu("probe3", Path(tmp), ("CoSimulation",)))
        cases = [("Probe2 (C, FMI 2)", probe2, {"u": 1.0}),
                 ("Probe3 (C, FMI 3)", probe3, {"u": 1.0}),
                 ("QuarterCar (pythonfmu)", str(cached_fmu("QuarterCar")),
                  {"w": 0.05, "u": 10.0})]
        print(f"{N} steps of {H} s, every output recorded in memory (best of 3)")
        print(f"{'FMU':<24}{'master':>10}{'simulate_fmu':>14}{'ratio':>8}")
        for label, fmu, start in cases:
            t_master, t_fmpy = best_of_3(fmu, start)
            print(f"{label:<24}{t_master:9.3f}s{t_fmpy:13.3f}s{t_master / t_fmpy:8.2f}")


if __name__ == "__main__":
    main()
