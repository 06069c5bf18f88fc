"""Per-sample time and accuracy of the ORFTPC controller's robust MPC over the paper's
scenario: the online MPC (method.md 5.2) solved by Clarabel (through cvxpy, and on the compiled
data) and by the warm-started interior-point method (``solver="ipm"``: stopped on the central
path, the package's selection; "ipm gap-stop": stopped anywhere below the gap, the cost of
that selection side by side), against the offline
table (5.3, Wan & Kothare) and the hybrid MPC (5.4: a reduced problem over a library of
certified solutions, the online problem at times), and their closed-loop cost.

1. Replays the true-state trajectory of the paper's scenario (one co-simulation) through each
   MPC, for each Lyapunov option. Prints the median and 95th percentile per sample, the
   iterations, the statuses, and gamma's relative distance to an accurate reference: the same
   scaled problem solved cold by the interior-point method to a 1e-10 relative gap (Clarabel
   at tight tolerances ends "almost solved" on these LMIs and reports a gamma below the
   optimum; its distance is printed too). Then the ratios, side by side.
2. Runs the scenario closed loop with the dynamic-fault observer: online with each solver,
   offline, hybrid; prints the body-acceleration RMS, the quadratic cost and the controller's
   wall time per sample; then, without and with the stroke limit (examples/paper_untuned.toml,
   examples/paper_stroke.toml, and the tuned examples/paper.toml with its soft 0.045 m),
   the online, hybrid (its full solves within the sample that asks, and in parts of two
   interior-point steps per sample) and offline MPC's RMS and per-sample time (median, p95,
   p99, max).
3. Paces the hybrid MPC as a real-time target would: the states a closed-loop run gave its
   MPC, replayed through a new controller with each sample started at its deadline
   ``t0 + k Ts``, full solves within their sample against full solves two samples ahead on
   the worker thread (``hybrid_ahead``); the latency per sample (median, p95, p99, max)
   of each of three replays beside the unpaced run's, and whether the replay's gains are
   the closed loop's to the last bit.
4. The preview MPC (5.5: the road known over the horizon) against the online MPC on the
   tuned default, closed loop: RMS and per-sample time side by side.

Run: ``python benchmarks/mpc_timing.py``.
"""

import time
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np

from orftpc_cosim.app.metrics import compute_metrics
from orftpc_cosim.app.runner import build_controller, metric_columns, run_scenario
from orftpc_cosim.app.scenario import load_scenario
from orftpc_cosim.control.hybrid import HybridMPC
from orftpc_cosim.control.ipm import InteriorPoint
from orftpc_cosim.control.offline import OfflineRobustMPC, geometric_states
from orftpc_cosim.control.online import RobustMPC
from orftpc_cosim.model.lpv import QUARTER_CAR_SX, quarter_car_lpv

warnings.filterwarnings("ignore", message="Solution may be inaccurate")
ROOT = Path(__file__).resolve().parents[1]
#: The paper's scenario without the stroke limit (the package's earlier defaults), with it at
#: 0.04 m, and the tuned default (soft at 0.045 m)
SCENARIO = ROOT / "examples" / "paper_untuned.toml"
STROKE = ROOT / "examples" / "paper_stroke.toml"
TUNED = ROOT / "examples" / "paper.toml"
STATES = [f"plant.x{i}" for i in range(1, 5)]
#: Paced replays per variant: on a shared 2-core machine one replay's tail moves by several
#: milliseconds from one run to the next (an ahead variant's p99 from 2.2 to 10.7 ms), so
#: each is printed.
PACED_REPLAYS = 3
MODES = ("clarabel cvxpy", "clarabel fast", "ipm", "ipm gap-stop", "offline", "hybrid")


def scenario(*names, path=SCENARIO):
    scn = load_scenario(path)
    scn.variants = [v for v in scn.variants if v.name in names]
    return scn


def reference_gammas(verts, Q, R, lyap, xs) -> np.ndarray:
    """gamma of each sample by the interior-point method, cold, to a 1e-10 relative gap."""
    mpc = RobustMPC(verts, Q, R, 1.0, lyapunov=lyap)
    c = mpc.program.compiled
    ipm = InteriorPoint(c.c, c.dims.nonneg, c.dims.psd, gap_rel=1e-10, dual_tol=1e-5,
                        max_iter=150, max_cond=1e10)
    out = []
    for x in xs:
        s = float(np.linalg.norm(x))
        if s < mpc.min_norm:
            out.append(np.nan)
            continue
        A, b = c.data(np.r_[x / s, s, 1.0 / s])
        r = ipm.solve(A.toarray(), b, warm=False)
        out.append(s**2 * float(c.c @ r.x) if r.status == "solved" else np.nan)
    return np.array(out)


def per_sample(mpc, xs, ref) -> dict:
    sols = [mpc.solve(x) for x in xs]
    keep = [i for i, s in enumerate(sols) if s.status != "skipped"]
    t = np.array([sols[i].solve_time for i in keep]) * 1e3
    new = [i for i in keep if sols[i].certified and np.isfinite(ref[i])]
    err = np.array([abs(sols[i].gamma - ref[i]) / ref[i] for i in new]) if new else np.nan
    return dict(median=np.median(t), p95=np.percentile(t, 95), p99=np.percentile(t, 99),
                max=np.max(t),
                iters=np.median([sols[i].iterations for i in keep]), counts=mpc.counts,
                paths=getattr(mpc, "paths", None), err_med=np.median(err),
                err_max=np.max(err))


def main() -> None:
    scn = scenario("true_state", "dynamic_fault", "dynamic_fault_offline",
                   "dynamic_fault_hybrid")
    off_settings = next(v.settings for v in scn.variants if v.name == "dynamic_fault_offline")
    Sx = np.array(QUARTER_CAR_SX)
    # the controller's own coordinates: the model normalized by Sx and umax
    m = quarter_car_lpv(scn.model_parameters, scn.Ts).normalized(Sx, [1500.0], [1.0],
                                                                  [1.0, 1.0])
    Q, R = 115.0 * np.eye(4), np.array([[15.0]])
    verts = list(zip(m.A, m.B))
    # each solver named explicitly: the scenario's own default is the ipm
    online = next(v for v in scn.variants if v.name == "dynamic_fault")
    scn.variants = [v for v in scn.variants if v.name != "dynamic_fault"]
    scn.variants += [replace(online, name=f"dynamic_fault_{solver}",
                             settings=replace(online.settings, solver=solver))
                     for solver in ("clarabel", "ipm")]
    runs = run_scenario(scn, None, SCENARIO.parent, progress=False)
    xs = runs.traces["true_state"][STATES].to_numpy() / Sx

    print(f"{len(xs)} samples of the paper's scenario, Ts = {scn.Ts * 1e3:.0f} ms; gamma "
          "against the interior-point method run cold to a 1e-10 gap")
    print(f"{'lyapunov':<21}{'mode':<16}{'median ms':>10}{'p95 ms':>9}{'p99 ms':>9}"
          f"{'max ms':>9}{'iters':>6}{'gamma err med':>15}{'max':>10}")
    med, p95, refs = {}, {}, {}
    for lyap in ("parameter-dependent", "common"):
        ref = refs[lyap] = reference_gammas(verts, Q, R, lyap, xs)
        for mode in MODES:
            states = geometric_states(np.asarray(off_settings.offline_state) / Sx,
                                      off_settings.offline_levels, off_settings.offline_ratio)
            if mode == "offline":
                mpc = OfflineRobustMPC(verts, Q, R, 1.0, states, lyapunov=lyap)
                r = per_sample(mpc, xs, np.full(len(xs), np.nan))
            elif mode == "hybrid":
                mpc = HybridMPC(RobustMPC(verts, Q, R, 1.0, lyapunov=lyap, solver="ipm"), states)
                r = per_sample(mpc, xs, ref)
            else:
                mpc = RobustMPC(verts, Q, R, 1.0, lyapunov=lyap, fast=mode != "clarabel cvxpy",
                                solver="ipm" if mode.startswith("ipm") else "clarabel",
                                ipm_options=dict(center=0.0) if mode == "ipm gap-stop" else None)
                r = per_sample(mpc, xs, ref)
            med[(lyap, mode)], p95[(lyap, mode)] = r["median"], r["p95"]
            err = ("" if mode == "offline"
                   else f"{r['err_med']:15.1e}{r['err_max']:10.1e}")
            print(f"{lyap:<21}{mode:<16}{r['median']:10.4f}{r['p95']:9.3f}{r['p99']:9.3f}"
                  f"{r['max']:9.3f}{r['iters']:6.0f}{err}")
            counts = {k: v for k, v in r["counts"].items() if v}
            print(f"{'':<37}statuses {counts}" + (
                f", gains from {r['paths']}" if mode.startswith("ipm") or mode == "hybrid"
                else "") + (f", full solves by {mpc.triggers}" if mode == "hybrid" else ""))
    for lyap in ("parameter-dependent", "common"):
        print(f"{lyap}: median clarabel fast / ipm = "
              f"{med[(lyap, 'clarabel fast')] / med[(lyap, 'ipm')]:.2f} (p95 "
              f"{p95[(lyap, 'clarabel fast')] / p95[(lyap, 'ipm')]:.2f}), clarabel cvxpy / "
              f"clarabel fast = {med[(lyap, 'clarabel cvxpy')] / med[(lyap, 'clarabel fast')]:.2f}"
              f", ipm / offline = {med[(lyap, 'ipm')] / med[(lyap, 'offline')]:.0f}, "
              f"ipm central / gap-stop = {med[(lyap, 'ipm')] / med[(lyap, 'ipm gap-stop')]:.2f}"
              f" (p95 {p95[(lyap, 'ipm')] / p95[(lyap, 'ipm gap-stop')]:.2f}), ipm / hybrid = "
              f"{med[(lyap, 'ipm')] / med[(lyap, 'hybrid')]:.1f}")
    ratio = refs["common"] / refs["parameter-dependent"]
    ratio = ratio[np.isfinite(ratio)]
    print(f"common / parameter-dependent: gamma (both accurate) median {np.median(ratio):.5f}, "
          f"max {np.max(ratio):.4f}; ipm median time "
          f"{med[('common', 'ipm')] / med[('parameter-dependent', 'ipm')]:.2f}")
    print("targets (issue #11): parameter-dependent ipm median <= 3 ms, p95 < 10 ms; common "
          "median <= 1 ms; (issue #23) hybrid median <= 0.3 ms, p99 <= 2 ms")

    print("\nclosed loop, dynamic-fault observer, road unknown (examples/paper_untuned.toml)")
    Qn, Rn = 115.0, 15.0
    wall = {}
    for name in ("dynamic_fault_clarabel", "dynamic_fault_ipm", "dynamic_fault_offline",
                 "dynamic_fault_hybrid"):
        tr = runs.traces[name]
        met = compute_metrics(tr, metric_columns(scn), scn.model_parameters.static_tire_load,
                              scn.zmax)
        xn = tr[STATES].to_numpy() / Sx
        un = tr["controller.u"].to_numpy() / 1500.0
        J = float(np.sum(Qn * np.sum(xn ** 2, axis=1) + Rn * un ** 2))
        mt = runs.metrics[name]
        wall[name] = mt["wall_time_s"]["controller"]
        print(f"{name:<24} body acc RMS {met['body_acc_rms']:.3f} m/s^2, u max "
              f"{met['u_max']:.0f} N, cost J = {J:.4g}, controller median "
              f"{mt['solve_time_median_ms']:.4f} ms, wall {wall[name]:.2f} s")
    print(f"controller wall time: online ipm / offline = "
          f"{wall['dynamic_fault_ipm'] / wall['dynamic_fault_offline']:.0f} (target <= 5), "
          f"online clarabel / online ipm = "
          f"{wall['dynamic_fault_clarabel'] / wall['dynamic_fault_ipm']:.2f}, online ipm / "
          f"hybrid = {wall['dynamic_fault_ipm'] / wall['dynamic_fault_hybrid']:.1f}")

    for path in (SCENARIO, STROKE, TUNED):
        timing_table(path)
    for path in (SCENARIO, STROKE, TUNED):
        paced_table(path)
    preview_table()


def timing_table(path: Path) -> None:
    """The online, hybrid (full solves within their sample, and in parts of two steps per
    sample) and offline MPC closed loop on the scenario at ``path``: RMS, peak deflection,
    per-sample time."""
    print(f"\nclosed loop, {path.relative_to(ROOT)}: per-sample time [ms]; the hybrid's "
          "full solves that gave their sample's gain")
    scn = scenario("dynamic_fault", "dynamic_fault_hybrid", "dynamic_fault_offline", path=path)
    hybrid = next(v for v in scn.variants if v.name == "dynamic_fault_hybrid")
    scn.variants.append(replace(hybrid, name="dynamic_fault_hybrid_parts",
                                settings=replace(hybrid.settings, hybrid_iterations=2)))
    runs = run_scenario(scn, None, path.parent, progress=False)
    print(f"{'variant':<28}{'acc RMS':>9}{'defl max':>10}{'median':>9}{'p95':>9}{'p99':>9}"
          f"{'max':>9}  full solves")
    for name, mt in runs.metrics.items():
        paths = mt.get("mpc_solver_paths", {})
        print(f"{name:<28}{mt['body_acc_rms']:9.3f}{mt['susp_defl_max']:10.4f}"
              + "".join(f"{mt[f'solve_time_{q}_ms']:9.3f}" for q in ("median", "p95", "p99",
                                                                      "max"))
              + (f"  {sum(v for k, v in paths.items() if k != 'reduced')}"
                 if "hybrid" in name else ""))
    print("target (issue #23): hybrid median <= 0.3 ms, p99 <= 2 ms, body-acceleration RMS "
          "within 2% of the online MPC's; with the stroke limit, the online MPC's p99 <= 10 ms")



def paced_table(path: Path) -> None:
    """The hybrid MPC's latency per sample with the samples at their period (the module
    docstring's item 3), its full solves within their sample and ahead."""
    scn = scenario("dynamic_fault", "dynamic_fault_hybrid", path=path)
    hybrid = next(v for v in scn.variants if v.name == "dynamic_fault_hybrid")
    scn.variants.append(replace(hybrid, name="dynamic_fault_hybrid_ahead",
                                settings=replace(hybrid.settings, hybrid_ahead=True)))
    seen: dict[int, list] = {}
    solve = HybridMPC.solve

    def recording(self, x):
        sol = solve(self, x)
        seen.setdefault(id(self), []).append((np.array(x, float), sol.F.copy()))
        return sol

    HybridMPC.solve = recording
    try:
        runs = run_scenario(scn, None, path.parent, progress=False)
    finally:
        HybridMPC.solve = solve
    print(f"\npaced replay, {path.relative_to(ROOT)}: latency per sample [ms] with each "
          f"sample at its deadline (Ts = {scn.Ts * 1e3:.0f} ms), unpaced: the closed loop's")
    print(f"{'variant':<32}{'acc RMS':>9}{'median':>9}{'p95':>9}{'p99':>9}{'max':>9}"
          f"{'unpaced p99':>13}  gains equal")
    online = runs.metrics["dynamic_fault"]
    print(f"{'dynamic_fault':<32}{online['body_acc_rms']:9.3f}" + " " * 36
          + f"{online['solve_time_p99_ms']:13.3f}")
    for v, samples in zip(scn.variants[1:], seen.values()):
        for replay in range(PACED_REPLAYS):
            mpc = build_controller(scn, v).controller.mpc
            latency, same = [], True
            start = time.perf_counter() + scn.Ts
            for k, (x, F) in enumerate(samples):
                time.sleep(max(0.0, start + k * scn.Ts - time.perf_counter()))
                t = time.perf_counter()
                sol = mpc.solve(x)
                if sol.status != "skipped":
                    latency.append(time.perf_counter() - t)
                same = same and np.array_equal(sol.F, F)
            mpc.wait()
            t = np.array(latency) * 1e3
            mt = runs.metrics[v.name]
            print(f"{v.name + f' ({replay + 1})':<32}{mt['body_acc_rms']:9.3f}"
                  + "".join(f"{q:9.3f}" for q in (np.median(t), *np.percentile(t, [95, 99]),
                                                  t.max()))
                  + f"{mt['solve_time_p99_ms']:13.3f}  {'yes' if same else 'NO'}")
    print("target (issue #23): hybrid median <= 0.3 ms, p99 <= 2 ms, body-acceleration RMS "
          "within 2% of the online MPC's")


def preview_table() -> None:
    """The preview MPC (method.md 5.5, the road known 0.5 s ahead) beside the online MPC with
    the road unknown, closed loop on the tuned default: RMS and per-sample time."""
    print(f"\nclosed loop, {TUNED.relative_to(ROOT)}: the road previewed in the MPC against "
          "the online MPC; per-sample time [ms]")
    runs = run_scenario(scenario("dynamic_fault", "dynamic_fault_preview_mpc", path=TUNED),
                        None, TUNED.parent, progress=False)
    print(f"{'variant':<28}{'acc RMS':>9}{'median':>9}{'p95':>9}{'p99':>9}{'max':>9}")
    for name, mt in runs.metrics.items():
        print(f"{name:<28}{mt['body_acc_rms']:9.3f}"
              + "".join(f"{mt[f'solve_time_{q}_ms']:9.3f}" for q in ("median", "p95", "p99",
                                                                      "max")))
    a, b = runs.metrics["dynamic_fault_preview_mpc"], runs.metrics["dynamic_fault"]
    ratio = a["solve_time_median_ms"] / b["solve_time_median_ms"]
    print(f"preview / online: median time {ratio:.2f}, body acc RMS "
          f"{a['body_acc_rms'] / b['body_acc_rms']:.2f}")


if __name__ == "__main__":
    main()
