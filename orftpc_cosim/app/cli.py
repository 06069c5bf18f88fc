"""``orftpc-cosim``: run scenarios and campaigns, export a variant, build the shipped FMUs.

User errors (a bad scenario, a missing FMU, a failing component) print one message and exit 1
without a traceback; a run that fails keeps its trace up to the failure.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import warnings
from pathlib import Path

from master.errors import MasterError
from master.interrupt import from_the_first_line, run_guarded
from orftpc_cosim.errors import OrftpcError, SettingError

#: What ``run`` writes into its folder (and ``--overwrite`` replaces), with what ``cosim
#: convert`` derives from its trace there.
RUN_OUTPUTS = ["trace.csv", "trace.meta.json", "metrics.json", "variants", "*.png",
               "trace.mat"]


def _run(args: argparse.Namespace) -> int:
    from master.outdir import claimed
    from orftpc_cosim.app.runner import run_scenario, select_variants
    from orftpc_cosim.app.scenario import load_scenario

    scn = load_scenario(args.scenario)
    selected = select_variants(scn, args.variant)  # a typo is refused before any folder
    with claimed(args.out, RUN_OUTPUTS, args.overwrite) as out:
        print(f"scenario {args.scenario}: {len(selected)} variant(s), Ts = {scn.Ts} s, "
              f"{scn.stop_time} s, {scn.algorithm}; writing to {out}/")
        res = run_scenario(scn, out, Path(args.scenario).resolve().parent,
                           progress=None if not args.quiet else False, variants=args.variant)
        _report(args, scn, res, out)
    return 0


def _report(args: argparse.Namespace, scn, res, out: Path) -> None:
    from orftpc_cosim.app.metrics import table2
    from orftpc_cosim.app.plots import plot_all
    from orftpc_cosim.app.runner import metric_columns

    print(table2(res.metrics))
    for name, m in res.metrics.items():
        if "mpc_status_counts" in m:
            print(f"{name}: MPC {m['mpc_status_counts']}, solve time median "
                  f"{m['solve_time_median_ms']:.3g} ms, p95 {m['solve_time_p95_ms']:.3g} ms, "
                  f"p99 {m['solve_time_p99_ms']:.3g} ms, max {m['solve_time_max_ms']:.3g} ms")
    if not args.no_figures:
        umax = max(v.settings.umax for v in scn.variants)
        figs = plot_all(res.traces, out, umax, scn.zmax, metric_columns(scn),
                        {v.name: v.sensors for v in scn.variants})
        print("figures: " + ", ".join(str(p) for p in figs))
    print(f"trace: {out / 'trace.csv'}\nmetrics: {out / 'metrics.json'}")


#: What ``campaign`` writes into its folder (kept: a rerun continues the campaign).
CAMPAIGN_OUTPUTS = ["results.parquet", "points", "runs.log", "traces", "*.png", "axes.json"]


def _campaign(args: argparse.Namespace) -> int:
    from master.outdir import claimed
    from orftpc_cosim.app.campaign import done_keys, load_campaign, run_campaign, tasks_of
    from orftpc_cosim.app.report import campaign_report

    if args.workers is not None and args.workers < 1:
        raise SettingError(f"--workers {args.workers} is invalid; expected >= 1")
    if args.max_points < 1:
        raise SettingError(f"--max-points {args.max_points} is invalid; expected >= 1")
    campaign = load_campaign(args.campaign, args.max_points)
    with claimed(args.out, CAMPAIGN_OUTPUTS, args.overwrite, resume=not args.overwrite) as out:
        keys = {t.key for t in tasks_of(campaign, out)}
        other = done_keys(out) - keys
        if other:
            raise SettingError(f"--out {str(out)!r} holds {len(other)} point(s) of another "
                             "campaign (or of this one before an edit); pass --overwrite to "
                             "replace them, or choose another folder")
        done = len(keys & done_keys(out))
        engine = f"Dask scheduler {args.scheduler}" if args.scheduler else \
            f"{args.workers or os.cpu_count()} worker process(es)"
        print(f"campaign {args.campaign}: {len(keys)} points x {len(campaign.variants)} "
              f"variants, {done} done before, on {engine}; writing to {out}/")
        df = run_campaign(campaign, out, args.workers, args.scheduler, args.traces,
                          progress=False if args.quiet else None)
        failed = int(df["key"][df["error"] != ""].nunique()) if len(df) else 0
        print(f"{df['key'].nunique() if len(df) else 0} points, {failed} failed; results: "
              f"{out / 'results.parquet'}")
        print(campaign_report(out, draw=not args.no_figures))
    return 0


def _campaign_report(args: argparse.Namespace) -> int:
    if args.held_out:
        from orftpc_cosim.app.pareto import held_out_report

        print(held_out_report(Path(args.dir)))
        return 0
    if args.pareto:
        from orftpc_cosim.app.pareto import pareto_report

        print(pareto_report(Path(args.dir), draw=not args.no_figures, margin=args.margin))
        return 0
    from orftpc_cosim.app.report import campaign_report

    print(campaign_report(Path(args.dir), draw=not args.no_figures))
    return 0


def _build(args: argparse.Namespace) -> int:
    from fmu_models import FMU_SOURCES, build_fmu

    for name in args.fmu or sorted(FMU_SOURCES):
        print(build_fmu(name, args.out))
    return 0


def _export(args: argparse.Namespace) -> int:
    from orftpc_cosim.app.export import export_variant
    from orftpc_cosim.app.scenario import load_scenario

    scn = load_scenario(args.scenario)
    out = export_variant(scn, Path(args.scenario).resolve().parent, args.variant, args.out,
                         fmi=args.fmi, overwrite=args.overwrite)
    from fmpy import read_model_description

    for f in sorted(out.iterdir()):
        if f.suffix == ".fmu":  # the plant keeps its own FMI version whatever --fmi says
            print(f"{f}  (FMI {read_model_description(str(f)).fmiVersion})")
        elif not f.name.startswith("."):
            print(f)
    print(f"check it: cosim run {out}/system.ssp --out OUT, then cosim compare against "
          f"orftpc-cosim run {args.scenario} --variant {args.variant}")
    return 0


def _show(args: argparse.Namespace) -> int:
    try:
        data = json.loads(Path(args.metrics).read_text())["variants"]
    except (ValueError, KeyError, TypeError):
        raise SettingError(f"{args.metrics!r} is not a metrics.json of orftpc-cosim run (no "
                         "'variants' table)") from None
    from orftpc_cosim.app.metrics import table2

    print(table2(data))
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``orftpc-cosim``.

    Parameters
    ----------
    argv : list of str, optional
        Arguments; default ``sys.argv[1:]``.
    """
    return from_the_first_line("orftpc-cosim", lambda: _main(argv))


def _main(argv: list[str] | None) -> int:
    parser = argparse.ArgumentParser(
        prog="orftpc-cosim",
        description="FMU-based co-simulation of observer-based robust fault-tolerant "
                    "predictive control (ORFTPC) of a quarter-car suspension.",
        epilog="Scenario files are code, like a Makefile: a [plant] fmu runs that FMU's native "
               "code. Run only scenarios and FMUs you trust.")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("run", help="run a scenario file: traces, metrics.json, figures",
                       description="Run every variant of a scenario on the same road and "
                                   "faults; write DIR/trace.csv, DIR/metrics.json, figures.")
    p.add_argument("scenario", help="scenario TOML file (see examples/paper.toml)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--variant", action="append", help="run only this variant (repeatable)")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--overwrite", action="store_true",
                   help="replace the previous run in DIR (refused without it)")
    p.set_defaults(func=_run, kept="the traces up to there are kept, no metrics.json")
    c = sub.add_parser("campaign", help="run a robustness campaign (sweeps of scenarios)",
                       description="Run every point of a campaign file (base scenario, sweep "
                                   "axes, variants) on a process pool or a Dask cluster; write "
                                   "DIR/results.parquet. Rerunning runs only missing points.")
    c.add_argument("campaign", help="campaign TOML file (see examples/robustness.toml)")
    c.add_argument("--out", required=True, metavar="DIR", help="campaign folder")
    c.add_argument("--workers", type=int, help="worker processes (default: the cores)")
    c.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on this dask.distributed scheduler (tcp://HOST:PORT)")
    c.add_argument("--traces", action="store_true", help="keep every point's traces")
    c.add_argument("--no-figures", action="store_true", help="skip the figures")
    c.add_argument("--quiet", action="store_true", help="no progress bar")
    c.add_argument("--max-points", type=int, default=10_000, metavar="N",
                   help="refuse a campaign of more points (default 10000)")
    c.add_argument("--overwrite", action="store_true",
                   help="replace another campaign's results in DIR (the same campaign resumes "
                        "without it)")
    c.set_defaults(func=_campaign, kept="the finished points are kept in DIR/points; run the "
                                        "same command again to resume with the missing ones")
    r = sub.add_parser("campaign-report", help="summary and figures of a campaign folder",
                       description="Print the summary table of DIR/results.parquet and draw "
                                   "its figures into DIR.")
    r.add_argument("dir", help="campaign folder")
    r.add_argument("--no-figures", action="store_true", help="skip the figures")
    r.add_argument("--pareto", action="store_true",
                   help="the Pareto front of a tuning campaign against passive (body acc RMS, "
                        "peak deflection, peak body acc) and the tuning better than passive "
                        "on all six Table 2 metrics (draws DIR/pareto.png)")
    r.add_argument("--margin", type=float, default=1.0, metavar="PCT",
                   help="with --pareto: the chosen tuning beats passive by at least PCT%% on "
                        "every metric (default 1)")
    r.add_argument("--held-out", action="store_true",
                   help="per variant and Table 2 metric, the share of points where it beats "
                        "passive and its median change (a validation campaign)")
    r.set_defaults(func=_campaign_report, kept="nothing was changed")
    b = sub.add_parser("build-fmus", help="build the shipped plant FMUs",
                       description="Build QuarterCar.fmu (and LinearQuarterCar.fmu) into DIR.")
    b.add_argument("--out", required=True, metavar="DIR", help="output folder")
    b.add_argument("--fmu", action="append", help="only this FMU (repeatable)")
    b.set_defaults(func=_build, kept="the FMUs built before it are kept")
    e = sub.add_parser("export", help="a variant's road, plant, faults and controller as FMUs "
                       "and the loop as an SSP",
                       description="Write one variant's closed loop as FMUs (road, plant, "
                                   "fault block, controller, designed here) and DIR/system.ssp "
                                   "with DIR/system.toml, for other masters and tools.")
    e.add_argument("scenario", help="scenario TOML file")
    e.add_argument("--variant", required=True, help="the variant to export")
    e.add_argument("--out", required=True, metavar="DIR", help="output folder")
    e.add_argument("--fmi", type=int, choices=(2, 3), default=2, help="FMI version (default 2)")
    e.add_argument("--overwrite", action="store_true", help="replace a previous export in DIR")
    e.set_defaults(func=_export, kept="the export is incomplete: run it again with --overwrite")
    s = sub.add_parser("table", help="print the Table 2-style table of a metrics.json",
                       description="Print the metrics table of a previous run.")
    s.add_argument("metrics", help="metrics.json of a run")
    s.set_defaults(func=_show, kept="nothing was changed")
    args = parser.parse_args(argv)
    warnings.filterwarnings("ignore", message="Solution may be inaccurate")
    return run_guarded("orftpc-cosim", lambda: args.func(args),
                       (OrftpcError, MasterError, OSError, ValueError), args.kept)

if __name__ == "__main__":
    sys.exit(main())
