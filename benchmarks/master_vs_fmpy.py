"""Plant FMU stepped 10,000 times by the master vs by fmpy's own simulate_fmu, same FMU.

Prints both wall times and their ratio. Run: ``python benchmarks/master_vs_fmpy.py``.
"""

import time

from fmpy import simulate_fmu

from fmu_models import cached_fmu
from master import Settings, System, load_fmu, run

N, H = 10_000, 0.001


def main() -> None:
    fmu = str(cached_fmu("QuarterCar"))
    start = {"w": 0.05, "u": 10.0}
    rows = []
    for _ in range(3):
        t0 = time.perf_counter()
        simulate_fmu(fmu, stop_time=N * H, step_size=H, output_interval=H, start_values=start)
        t_fmpy = time.perf_counter() - t0
        t0 = time.perf_counter()
        run(System([load_fmu("plant", fmu, start)]), Settings(stop_time=N * H, step=H,
                                                               progress=False))
        t_master = time.perf_counter() - t0
        rows.append((t_master, t_fmpy))
    t_master, t_fmpy = min(r[0] for r in rows), min(r[1] for r in rows)
    print(f"{N} steps of {H} s (best of 3)")
    print(f"  master        {t_master:8.3f} s  ({1e6 * t_master / N:6.1f} us/step)")
    print(f"  simulate_fmu  {t_fmpy:8.3f} s  ({1e6 * t_fmpy / N:6.1f} us/step)")
    print(f"  ratio master / simulate_fmu = {t_master / t_fmpy:.2f}")


if __name__ == "__main__":
    main()
