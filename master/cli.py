"""``cosim``: the generic master's command line (run a system file, an SSP or an OSP system
structure, export an SSP, compare traces and other tools' results, convert traces).

User errors print one message and exit 1 without a traceback.
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

from master.errors import MasterError
from master.interrupt import from_the_first_line, run_guarded


def _run(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from master.cosim import run
    from master.outdir import claimed, scratch
    from master.systemfile import load_system

    overrides = {k: v for k, v in (("start_time", args.start_time), ("stop_time", args.stop_time),
                                   ("step", args.step), ("algorithm", args.algorithm))
                 if v is not None}
    tmp = None  # an SSP's unpacked archive
    try:
        if Path(args.system).suffix.lower() in (".ssp", ".ssd"):
            from master.ssp import load_ssp

            if args.max_extract <= 0:
                raise ValueError(f"--max-extract {args.max_extract:g} is invalid; expected "
                                 "a size > 0 in MB")
            tmp = scratch("cosim-ssp-")
            system, settings = load_ssp(args.system, tmp, fmu_log=args.fmu_log,
                                        max_extract=int(args.max_extract * 1024**2),
                                        **overrides)
        elif Path(args.system).suffix.lower() == ".xml":
            from master.osp import load_osp

            system, settings = load_osp(args.system, fmu_log=args.fmu_log, **overrides)
        else:
            system, settings = load_system(args.system, fmu_log=args.fmu_log)
            settings = replace(settings, **overrides)
        settings = replace(settings, feedthrough=not args.no_feedthrough)
        with claimed(args.out, ["trace.csv", "trace.parquet", "trace.meta.json", "trace.mat"],
                     args.overwrite) as out:
            result = run(system, settings, out_csv=out / "trace.csv", parquet=True)
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
    print(f"{result.rows} rows, {settings.algorithm}, order {result.order}, "
          f"{result.ended}; trace: {out / 'trace.csv'}")
    for name, t in result.wall_time.items():
        print(f"  {name:<20} {t * 1e3:10.1f} ms")
    return 0


def _export(args: argparse.Namespace) -> int:
    from master.ssp_export import export_ssp

    print(f"SSP: {export_ssp(args.system, args.ssp, overwrite=args.overwrite)}")
    return 0


def _compare(args: argparse.Namespace) -> int:
    from master.compare import compare_traces, format_report

    mapping = {}
    for item in args.map or []:
        ref, eq, cand = item.partition("=")
        if not eq or not ref or not cand:
            raise ValueError(f"--map {item!r} is malformed; expected REF=CAND")
        mapping[ref] = cand
    report = compare_traces(args.reference, args.candidate, rtol=args.rtol, atol=args.atol,
                            variables=args.vars, mapping=mapping, plot_dir=args.plot)
    print(format_report(report))
    return 0 if report.passed else 1


def _convert(args: argparse.Namespace) -> int:
    from master.outdir import replaced
    from master.results import read_result, strip_prefix, write_mat

    df = read_result(args.trace)
    if args.strip_prefix:
        df = strip_prefix(df, args.strip_prefix)
    out = Path(args.out) if args.out else Path(args.trace).with_suffix(f".{args.to}")
    if out.resolve() == Path(args.trace).resolve():
        raise ValueError(f"--out {str(out)!r} is the input trace; name another file")
    with replaced(out, args.overwrite, "--out") as staged:
        if args.to == "mat":
            write_mat(df, staged)
        else:
            from master.trace import TraceWriter

            w = TraceWriter(list(df.columns[1:]), staged)
            for row in df.itertuples(index=False):
                w.append(row[0], list(row[1:]))
            w.close()
    print(f"{args.to}: {out} ({len(df.columns) - 1} signals, {len(df)} rows)")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``cosim``."""
    return from_the_first_line("cosim", lambda: _main(argv))


def _main(argv: list[str] | None) -> int:
    parser = argparse.ArgumentParser(
        prog="cosim", description="Generic FMI co-simulation master: run systems of FMUs and "
                                  "Python slaves, compare traces.",
        epilog="System files are code, like a Makefile: 'python = \"module:Class\"' imports "
               "the module and runs it. Run only system files you trust. FMUs are native code "
               "too.")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("run", help="run a system TOML file",
                       description="Run a system file; write DIR/trace.csv (and .parquet).")
    p.add_argument("system", help="system TOML file, SSP archive (.ssp), bare .ssd, or an "
                                  "Open Simulation Platform OspSystemStructure.xml")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--step", type=float, help="communication step [s] (overrides the file)")
    p.add_argument("--start-time", type=float, help="start time [s] (overrides the file)")
    p.add_argument("--stop-time", type=float, help="stop time [s] (overrides the file)")
    p.add_argument("--algorithm", choices=["jacobi", "gauss-seidel"],
                   help="master algorithm (overrides the file)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace the previous run in DIR (refused without it)")
    p.add_argument("--no-feedthrough", action="store_true",
                   help="do not resolve direct feedthrough: a plain Jacobi master, as fmpy's "
                        "simulate_ssp (to cross-check against one)")
    p.add_argument("--max-extract", type=float, default=2048.0, metavar="MB",
                   help="the most an SSP archive may unpack, in all (default 2048 MB)")
    p.add_argument("--fmu-log", action="store_true",
                   help="turn the FMUs' debug logging on and show every log line")
    p.set_defaults(func=_run)
    e = sub.add_parser("export", help="export a system TOML file as an SSP archive",
                       description="Write SYSTEM's FMUs, connections, start values and "
                                   "experiment as an SSP 1.0 archive.")
    e.add_argument("system", help="system TOML file (FMU components only)")
    e.add_argument("--ssp", required=True, metavar="FILE", help="the .ssp to write")
    e.add_argument("--overwrite", action="store_true",
                   help="replace an existing FILE (never one of the export's inputs)")
    e.set_defaults(func=_export)
    c = sub.add_parser("compare", help="compare two traces (cross-check band method)",
                       description="Compare CANDIDATE against REFERENCE signal by signal; exit "
                                   "0 when all pass, 1 when any fails.")
    c.add_argument("reference")
    c.add_argument("candidate")
    c.add_argument("--rtol", type=float, default=0.1,
                   help="band half-width relative to the signal range (default 0.1)")
    c.add_argument("--atol", type=float, default=0.0, help="extra absolute band half-width")
    c.add_argument("--vars", nargs="+", help="signals to compare (default: all of the "
                                             "reference)")
    c.add_argument("--map", action="append", metavar="REF=CAND",
                   help="compare reference signal REF with candidate signal CAND (repeatable)")
    c.add_argument("--plot", metavar="DIR", help="draw each failing signal's band into DIR")
    c.set_defaults(func=_compare)
    v = sub.add_parser("convert", help="write a trace as MATLAB .mat or plain-named CSV",
                       description="Convert TRACE (CSV, Parquet or .mat) for other tools.")
    v.add_argument("trace")
    v.add_argument("--to", required=True, choices=["mat", "csv"])
    v.add_argument("--strip-prefix", metavar="COMP",
                   help="keep only COMP's signals, named without 'COMP.'")
    v.add_argument("--out", metavar="FILE", help="output file (default: TRACE with the new "
                                                 "suffix)")
    v.add_argument("--overwrite", action="store_true", help="replace an existing FILE")
    v.set_defaults(func=_convert)
    args = parser.parse_args(argv)
    return run_guarded("cosim", lambda: args.func(args), (MasterError, OSError, ValueError),
                       "the trace up to there is kept")

if __name__ == "__main__":
    sys.exit(main())
