"""Compare two traces signal by signal with the cross-check band method.

For each signal, fmpy's :func:`fmpy.util.validate_signal` builds a band around the reference
(resampled to a uniform grid, widened by a running min/max over ``dx`` samples and by ``rtol``
times the reference's range) and counts the candidate's samples outside it. ``atol`` adds an
absolute half-width: a sample within ``atol`` of the interpolated reference always passes.
Results of other tools are read by :func:`master.results.read_result` (CSV, Parquet, ``.mat``)
and their signals matched by name, component suffix or an explicit map (:func:`match_signal`).
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from fmpy.util import validate_signal

from master.errors import ConfigurationError
from master.results import read_result


@dataclass
class SignalResult:
    """Outcome for one signal."""

    name: str
    passed: bool
    outside: int = 0
    samples: int = 0
    max_abs_diff: float = float("nan")
    note: str = ""
    candidate: str = ""
    """The candidate's signal it was compared with."""
    rule: str = ""
    """How it was matched: ``"name"``, ``"suffix"`` (the unique name after a component
    prefix) or ``"map"`` (``--map``)."""


@dataclass
class Report:
    """Outcome of :func:`compare_traces`."""

    signals: list[SignalResult] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)
    figures: list[str] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        """Whether every signal passed and nothing was missing."""
        return not self.problems and all(s.passed for s in self.signals)


def match_signal(name: str, candidates: list[str], mapping: dict[str, str]) -> tuple[str, str]:
    """The candidate signal for reference signal ``name`` and the rule that found it.

    Rules, in order: the same name; ``mapping``; the unique candidate whose name after its
    component prefix is ``name`` (``x0`` ~ ``m.x0``), or the other way round. Returns
    ``("", why)`` when none matches.
    """
    if name in mapping:
        target = mapping[name]
        return (target, "map") if target in candidates else ("", f"--map names {target!r}, "
                                                                 "which the candidate lacks")
    if name in candidates:
        return name, "name"
    hits = [c for c in candidates if c.partition(".")[2] == name]
    if not hits and "." in name and name.partition(".")[2] in candidates:
        hits = [name.partition(".")[2]]
    if len(hits) == 1:
        return hits[0], "suffix"
    if len(hits) > 1:
        return "", f"matches several candidate signals {hits}; choose with --map {name}=..."
    return "", "missing in the candidate"


def compare_traces(reference: str | os.PathLike, candidate: str | os.PathLike,
                   rtol: float = 0.1, atol: float = 0.0,
                   variables: list[str] | None = None, mapping: dict[str, str] | None = None,
                   plot_dir: str | os.PathLike | None = None) -> Report:
    """Compare ``candidate`` against ``reference`` (trace CSV, Parquet, Modelica ``.mat``).

    Signals are matched by :func:`match_signal`. Missing signals and non-overlapping time
    ranges are reported in the result, not raised. Non-numeric signals (strings, binaries)
    must be equal sample by sample. With ``plot_dir``, each failing signal is drawn there:
    the reference band and the candidate.

    Raises
    ------
    ConfigurationError
        If a file does not exist, or ``mapping`` names a signal that the reference (its key)
        or the candidate (its value) does not have.
    """
    for role, path in (("reference", reference), ("candidate", candidate)):
        if not Path(path).is_file():
            raise ConfigurationError(f"{role} {str(path)!r} does not exist; expected a trace "
                                     "(CSV, Parquet) or a .mat result")
    ref, cand = read_result(reference), read_result(candidate)
    report = Report()
    mapping = dict(mapping or {})
    absent = [n for n in mapping if n not in ref.columns[1:]]
    if absent:
        raise ConfigurationError([f"--map {n}=...: {n!r} is not a signal of the reference "
                                  f"{str(reference)!r}" for n in absent])
    absent = [f"{n}={c}" for n, c in mapping.items() if c not in cand.columns[1:]]
    if absent:
        raise ConfigurationError([f"--map {m}: {m.split('=', 1)[1]!r} is not a signal of the "
                                  f"candidate {str(candidate)!r}" for m in absent])
    names = variables or [c for c in ref.columns[1:]]
    tr, tc = ref["time"].to_numpy(float), cand["time"].to_numpy(float)
    if tc[-1] < tr[0] or tc[0] > tr[-1]:
        report.problems.append(f"time ranges do not overlap: reference [{tr[0]:g}, {tr[-1]:g}], "
                               f"candidate [{tc[0]:g}, {tc[-1]:g}]")
        return report
    if tc[0] > tr[0] or tc[-1] < tr[-1]:
        report.problems.append(f"candidate covers [{tc[0]:g}, {tc[-1]:g}] of the reference's "
                               f"[{tr[0]:g}, {tr[-1]:g}]")
    candidates = list(cand.columns[1:])
    for name in names:
        if name not in ref.columns:
            report.problems.append(f"signal {name!r} is missing in the reference")
            continue
        other, rule = match_signal(name, candidates, mapping)
        if not other:
            report.problems.append(f"signal {name!r} {rule}")
            report.signals.append(SignalResult(name, False, note=rule))
            continue
        if ref[name].dtype == object or cand[other].dtype == object:
            same = list(ref[name]) == list(cand[other])
            report.signals.append(SignalResult(name, same, 0 if same else 1, len(cand),
                                               0.0 if same else float("nan"),
                                               "compared exactly", other, rule))
            continue
        yr, yc = ref[name].to_numpy(float), cand[other].to_numpy(float)
        band = None
        if len(tr) < 2:
            diff = np.abs(yc - yr[0])
            out = diff > atol
        else:
            t_band, lower, upper, out = validate_signal(tc, yc, tr.copy(), yr, dy=rtol)
            band = (t_band, lower, upper)
            diff = np.abs(yc - np.interp(tc, tr, yr))
            out = out & (diff > atol)
        result = SignalResult(name, not bool(out.any()), int(out.sum()), len(yc),
                              float(np.max(diff)) if len(diff) else 0.0, "", other, rule)
        report.signals.append(result)
        if plot_dir is not None and not result.passed and band is not None:
            report.figures.append(_plot(Path(plot_dir), result, band, tc, yc, out))
    return report


def _plot(folder: Path, result: SignalResult, band, tc, yc, out) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    t_band, lower, upper = band
    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.fill_between(t_band, lower, upper, color="tab:blue", alpha=0.25, label="reference band")
    ax.plot(tc, yc, color="tab:red", lw=1, label=f"candidate {result.candidate}")
    ax.plot(tc[out], yc[out], "x", color="black", ms=4, label="outside")
    ax.set_xlabel("time [s]")
    ax.set_title(f"{result.name}: {result.outside} of {result.samples} samples outside")
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    path = folder / (re.sub(r"[^\w.-]", "_", result.name) + ".png")
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return str(path)


def format_report(report: Report) -> str:
    """One line per signal (with the candidate signal and the rule that matched it), then
    the problems and the verdict."""
    lines = [f"{'signal':<32}{'result':>7}{'outside':>10}{'max |diff|':>12}  matched"]
    for s in report.signals:
        how = f"{s.candidate} ({s.rule})" if s.candidate else ""
        lines.append(f"{s.name:<32}{'pass' if s.passed else 'FAIL':>7}"
                     f"{f'{s.outside}/{s.samples}':>10}{s.max_abs_diff:12.4g}  {how}"
                     f"{'  ' + s.note if s.note else ''}")
    lines += [f"problem: {p}" for p in report.problems]
    lines += [f"figure: {f}" for f in report.figures]
    lines.append("PASSED" if report.passed else "FAILED")
    return "\n".join(lines)
