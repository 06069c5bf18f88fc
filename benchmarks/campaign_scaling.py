"""Campaign throughput: points per second on the process pool with 1 and 2 workers (and their
ratio), and on a Dask LocalCluster of 2 worker processes against the pool of 2.

A campaign of 16 points (fault amplitude x body mass) of a 2-second version of the paper's
scenario, passive and the dynamic-fault observer with the offline MPC. Every engine runs the
same points into a fresh folder. The pool's fork server (which imports the package once,
for every pool after it) is started before the timing, so both pool figures are steady-state
throughput; the Dask workers import the package on their first point, inside the timing.
Run: ``python benchmarks/campaign_scaling.py``.
"""

import multiprocessing
import tempfile
import time
from pathlib import Path

from orftpc_cosim.app.campaign import load_campaign, run_campaign

ROOT = Path(__file__).resolve().parents[1]
CAMPAIGN = f"""
base = "{(ROOT / 'examples' / 'paper.toml').as_posix()}"
variants = ["passive", "dynamic_fault_offline"]
[set]
"simulation.stop_time" = 2.0
[[axes]]
key = "faults.0.amplitude"
values = [0.1, 0.3, 0.5, 0.7]
[[axes]]
key = "plant.parameters.ms"
values = [850.0, 950.0, 1050.0, 1150.0]
"""


def timed(campaign, out: Path, **engine) -> float:
    t0 = time.perf_counter()
    df = run_campaign(campaign, out, progress=False, **engine)
    assert (df["error"] == "").all() and df["key"].nunique() == len(campaign.points)
    return len(campaign.points) / (time.perf_counter() - t0)


def start_fork_server() -> None:
    """Start the pool's fork server (as :func:`~orftpc_cosim.app.campaign.run_on_pool` sets
    it up) before anything is timed."""
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(["orftpc_cosim.app.runner"])
    p = ctx.Process(target=int)
    p.start()
    p.join()


def main() -> None:
    start_fork_server()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "c.toml").write_text(CAMPAIGN)
        campaign = load_campaign(tmp / "c.toml")
        rates = {"pool, 1 worker": timed(campaign, tmp / "p1", workers=1),
                 "pool, 2 workers": timed(campaign, tmp / "p2", workers=2)}
        try:
            from distributed import LocalCluster
        except ImportError:
            LocalCluster = None
        if LocalCluster is not None:
            with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                              dashboard_address=None) as cluster:
                rates["Dask LocalCluster, 2 workers"] = timed(
                    campaign, tmp / "d2", scheduler=cluster.scheduler_address)
        print(f"{len(campaign.points)} points x {len(campaign.variants)} variants")
        for name, rate in rates.items():
            print(f"  {name:<30}{rate:6.2f} points/s")
        print(f"  2 workers / 1 worker = {rates['pool, 2 workers'] / rates['pool, 1 worker']:.2f}")
        if "Dask LocalCluster, 2 workers" in rates:
            print(f"  Dask / pool (2 workers) = "
                  f"{rates['Dask LocalCluster, 2 workers'] / rates['pool, 2 workers']:.2f}")


if __name__ == "__main__":
    main()
