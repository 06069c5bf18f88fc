"""The master against fmpy's own simulation on the same FMU, steps and output grid, two ways.

1. **Whole process against whole process**, as a user runs them: ``cosim run SYSTEM --out
   DIR`` (the trace on disk as CSV and Parquet, the meta) against ``fmpy simulate FMU
   --output-file trace.csv``, 200,000 steps of 1e-4 s, each a fresh Python process; best of
   3, interleaved.
2. **In process**, every output recorded in memory (no trace file): ``master.run`` against
   ``fmpy.simulate_fmu``, 10,000 steps of 1e-3 s, best of 3.

FMUs: ``Probe2`` and ``Probe3``, light compiled C FMUs (the test FMUs of ``tests/c_fmus``,
FMI 2 with 11 outputs and FMI 3 with 24 of every type, so that the master's own cost per step
is what is measured), and in process the shipped pythonfmu ``QuarterCar`` (whose Python model
dominates). Prints the wall times and the ratio master / fmpy.

Run: ``python benchmarks/master_vs_fmpy.py``.
"""

import subprocess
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
#: The whole-process runs: steps and step.
WHOLE_N, WHOLE_H = 200_000, 1e-4
BIN = Path(sys.executable).parent


def whole_process(fmu: str, start: dict, tmp: Path) -> tuple[float, float]:
    """Best of 3 wall times of ``cosim run`` and ``fmpy simulate`` as processes."""
    system, stop = tmp / "whole.toml", round(WHOLE_N * WHOLE_H, 9)
    values = ", ".join(f"{k} = {v!r}" for k, v in start.items())
    system.write_text(f"[experiment]\nstop_time = {stop!r}\nstep = {WHOLE_H!r}\n"
                      f"[components.m]\nfmu = {str(fmu)!r}\nparameters = {{ {values} }}\n")
    cosim = [str(BIN / "cosim"), "run", str(system), "--out", str(tmp / "out"), "--overwrite"]
    fmpy = [str(BIN / "fmpy"), "simulate", fmu, "--stop-time", repr(stop),
            "--step-size", repr(WHOLE_H), "--output-interval", repr(WHOLE_H),
            "--interface-type", "CoSimulation", "--output-file", str(tmp / "fmpy.csv"),
            "--start-values", *[str(x) for kv in start.items() for x in kv]]
    times: dict[str, list[float]] = {"cosim": [], "fmpy": []}
    for _ in range(3):
        for label, command in (("cosim", cosim), ("fmpy", fmpy)):
            t0 = time.perf_counter()
            subprocess.run(command, check=True, capture_output=True)
            times[label].append(time.perf_counter() - t0)
    return min(times["cosim"]), min(times["fmpy"])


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
        print(f"whole process: {WHOLE_N} steps of {WHOLE_H} s, the trace on disk (best of 3)")
        print(f"{'FMU':<24}{'cosim run':>10}{'fmpy simulate':>15}{'ratio':>8}")
        for label, fmu, start in cases[:2]:
            t_master, t_fmpy = whole_process(fmu, start, Path(tmp))
            print(f"{label:<24}{t_master:9.3f}s{t_fmpy:14.3f}s{t_master / t_fmpy:8.2f}")
        print(f"\nin process: {N} steps of {H} s, every output recorded in memory (best of 3)")
        print(f"{'FMU':<24}{'master':>10}{'simulate_fmu':>14}{'ratio':>8}")
        for label, fmu, start in cases:
            t_master, t_fmpy = best_of_3(fmu, start)
            print(f"{label:<24}{t_master:9.3f}s{t_fmpy:13.3f}s{t_master / t_fmpy:8.2f}")


if __name__ == "__main__":
    main()
