"""Compare two traces signal by signal with the cross-check band method.

For each signal, fmpy's :func:`fmpy.util.validate_signal` builds a band around the reference
(resampled to a uniform grid, widened by a running min/max over ``dx`` samples and by ``rtol``
times the reference's range) and counts the candidate's samples outside it. ``atol`` adds an
absolute half-width: a sample within ``atol`` of the interpolated reference always passes.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np
from fmpy.util import validate_signal

from master.trace import read_trace


@dataclass
class SignalResult:
    """Outcome for one signal."""

    name: str
    passed: bool
    outside: int = 0
    samples: int = 0
    max_abs_diff: float = float("nan")
    note: str = ""


@dataclass
class Report:
    """Outcome of :func:`compare_traces`."""

    signals: list[SignalResult] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        """Whether every signal passed and nothing was missing."""
        return not self.problems and all(s.passed for s in self.signals)


def compare_traces(reference: str | os.PathLike, candidate: str | os.PathLike,
                   rtol: float = 0.1, atol: float = 0.0,
                   variables: list[str] | None = None) -> Report:
    """Compare ``candidate`` against ``reference`` (CSV or Parquet traces).

    Missing signals and non-overlapping time ranges are reported in the result, not raised.
    """
    ref, cand = read_trace(reference), read_trace(candidate)
    report = Report()
    names = variables or [c for c in ref.columns[1:]]
    tr, tc = ref["time"].to_numpy(float), cand["time"].to_numpy(float)
    if tc[-1] < tr[0] or tc[0] > tr[-1]:
        report.problems.append(f"time ranges do not overlap: reference [{tr[0]:g}, {tr[-1]:g}], "
                               f"candidate [{tc[0]:g}, {tc[-1]:g}]")
        return report
    if tc[0] > tr[0] or tc[-1] < tr[-1]:
        report.problems.append(f"candidate covers [{tc[0]:g}, {tc[-1]:g}] of the reference's "
                               f"[{tr[0]:g}, {tr[-1]:g}]")
    for name in names:
        if name not in ref.columns:
            report.problems.append(f"signal {name!r} is missing in the reference")
            continue
        if name not in cand.columns:
            report.problems.append(f"signal {name!r} is missing in the candidate")
            report.signals.append(SignalResult(name, False, note="missing in candidate"))
            continue
        yr, yc = ref[name].to_numpy(float), cand[name].to_numpy(float)
        if len(tr) < 2:
            diff = np.abs(yc - yr[0])
            out = diff > atol
        else:
            _, _, _, out = validate_signal(tc, yc, tr.copy(), yr, dy=rtol)
            diff = np.abs(yc - np.interp(tc, tr, yr))
            out = out & (diff > atol)
        report.signals.append(SignalResult(name, not bool(out.any()), int(out.sum()), len(yc),
                                           float(np.max(diff)) if len(diff) else 0.0))
    return report


def format_report(report: Report) -> str:
    """One line per signal, then the problems and the verdict."""
    lines = [f"{'signal':<40}{'result':>8}{'outside':>10}{'max |diff|':>14}"]
    for s in report.signals:
        lines.append(f"{s.name:<40}{'pass' if s.passed else 'FAIL':>8}"
                     f"{f'{s.outside}/{s.samples}':>10}{s.max_abs_diff:14.4g}  {s.note}")
    lines += [f"problem: {p}" for p in report.problems]
    lines.append("PASSED" if report.passed else "FAILED")
    return "\n".join(lines)
