"""The tuning of a campaign: the Pareto front of its points against passive, and the tuning
that is better than passive on all of the paper's Table 2 metrics.

At each point (``key``) the change of a metric of a variant is ``m / m_passive - 1``
(negative is better) for the six metrics of Table 2 (method.md 6): body acceleration,
suspension deflection and tire deflection, each its peak and its RMS. A row is on the front
when no other row is at least as good on every objective (:data:`OBJECTIVES`: body
acceleration RMS, peak deflection, peak body acceleration) and better on one. The chosen
tuning is the row better than passive on all six by at least a margin (every change below
``-margin``, 1% unless told: a row better by a hair is better only on this point) with the
largest body-acceleration RMS reduction; there may be none. ``pareto.png`` draws the points, the
front and the choice. :func:`held_out_report` tells how tunings hold on points they were not
tuned on: per variant and metric, the share of points where it beats passive and its median
change.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from orftpc_cosim.app.report import read_results  # noqa: E402
from orftpc_cosim.errors import ScenarioError  # noqa: E402

#: Table 2's metrics (method.md 6): result column -> the words of a table.
TABLE2 = {"body_acc_max": "body acc max", "body_acc_rms": "body acc RMS",
          "susp_defl_max": "deflection max", "susp_defl_rms": "deflection RMS",
          "tire_defl_max": "tire max", "tire_defl_rms": "tire RMS"}
#: The objectives of the front, all minimized.
OBJECTIVES = ("body_acc_rms", "susp_defl_max", "body_acc_max")


def changes(df: pd.DataFrame) -> pd.DataFrame:
    """Every non-passive row that did not fail, with ``change:<metric>`` against passive at
    the same point for the six :data:`TABLE2` metrics (NaN where passive's is zero).

    Parameters
    ----------
    df : DataFrame
        ``results.parquet``.

    Raises
    ------
    ScenarioError
        When the campaign has no passive variant or lacks a Table 2 metric.
    """
    ok = df[df["error"] == ""] if "error" in df else df
    if "passive" not in set(ok["variant"]):
        raise ScenarioError("the campaign has no 'passive' variant that ran; add it to its "
                            "variants", "campaign-report --pareto")
    missing = [m for m in TABLE2 if m not in ok]
    if missing:
        raise ScenarioError(f"results.parquet lacks {', '.join(missing)}; expected the "
                            "metrics of a scenario campaign", "campaign-report --pareto")
    passive = ok[ok["variant"] == "passive"].set_index("key")
    active = ok[ok["variant"] != "passive"].copy()
    for m in TABLE2:
        reference = passive[m].reindex(active["key"]).to_numpy(float)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = active[m].to_numpy(float) / reference
        active[f"change:{m}"] = np.where(reference > 0, ratio - 1.0, np.nan)
    return active.reset_index(drop=True)


def on_front(values: np.ndarray) -> np.ndarray:
    """Which rows of ``values`` (rows: points, columns: objectives, minimized) no other row
    dominates (at least as good on every objective, better on one); a row with a NaN is
    never on it.

    Parameters
    ----------
    values : ndarray, shape (n, k)
        The objectives.
    """
    values = np.asarray(values, float)
    finite = np.all(np.isfinite(values), axis=1)
    front = finite.copy()
    for i in np.flatnonzero(finite):
        others = values[finite]
        dominated = np.all(others <= values[i], axis=1) & np.any(others < values[i], axis=1)
        front[i] = not dominated.any()
    return front


def chosen(ch: pd.DataFrame, margin: float = 0.01) -> int | None:
    """The index of the row better than passive on all six metrics by at least ``margin``
    (every change ``< -margin``) with the largest body-acceleration RMS reduction; ``None``
    when no row is.

    Parameters
    ----------
    ch : DataFrame
        :func:`changes`.
    margin : float
        The least reduction on every metric, a fraction (0.01: 1%).
    """
    cols = [f"change:{m}" for m in TABLE2]
    better = ch[(ch[cols] < -margin).all(axis=1)]
    return None if better.empty else int(better["change:body_acc_rms"].idxmin())


def _value(v) -> str:
    """An axis value as the campaign file writes it (a list for an array)."""
    return repr(np.asarray(v).tolist()) if np.ndim(v) else repr(np.asarray(v).item())


def _describe(row: pd.Series, axes: list[str]) -> str:
    settings = ", ".join(f"{a.removeprefix('axis:')} = {_value(row[a])}" for a in axes)
    cells = "  ".join(f"{TABLE2[m]} {100 * row[f'change:{m}']:+.1f}%" for m in TABLE2)
    return f"{row['variant']} at {settings or 'the base'}: {cells}"


def pareto_report(out: Path, draw: bool = True, margin: float = 1.0) -> str:
    """The front of ``out/results.parquet``, the chosen tuning, and ``pareto.png``.

    Parameters
    ----------
    out : Path
        The campaign folder.
    draw : bool
        Also draw ``pareto.png``.
    margin : float
        The chosen tuning's least reduction against passive on every metric [%].

    Raises
    ------
    ScenarioError
        As :func:`changes`, for a folder without ``results.parquet``, and for a margin
        outside [0, 100).
    """
    if not 0.0 <= margin < 100.0:
        raise ScenarioError(f"--margin must be a percentage in [0, 100), got {margin:g}",
                            "campaign-report")
    df = read_results(out, "campaign-report --pareto")
    ch = changes(df)
    failed = df.loc[df["error"] != "", "key"].nunique() if "error" in df else 0
    axes = [c for c in ch.columns if c.startswith("axis:")]
    front = on_front(ch[[f"change:{m}" for m in OBJECTIVES]].to_numpy(float))
    pick = chosen(ch, margin / 100.0)
    lines = [f"Pareto front of {int(front.sum())} of {len(ch)} rows (objectives: "
             f"{', '.join(TABLE2[m] for m in OBJECTIVES)}; change against passive at the "
             "same point" + (f"; {failed} point(s) failed and are left out, see "
                             "campaign-report" if failed else "") + "):"]
    order = ch[front].sort_values("change:body_acc_rms").index
    lines += [f"  {_describe(ch.loc[i], axes)}" for i in order]
    lines.append(f"chosen (better than passive by at least {margin:g}% on all six, the largest "
                 "RMS reduction): " + (_describe(ch.loc[pick], axes) if pick is not None else
                                       "none: no row is"))
    if draw:
        lines.append(f"figure: {_figure(ch, front, pick, Path(out))}")
    return "\n".join(lines)


def held_out_report(out: Path) -> str:
    """Per variant of ``out/results.parquet`` and per Table 2 metric: the share of points where
    it beats passive (its change below zero) and its median change against passive.

    Parameters
    ----------
    out : Path
        The campaign folder.

    Raises
    ------
    ScenarioError
        As :func:`changes`, and for a folder without ``results.parquet``.
    """
    df = read_results(out, "campaign-report --held-out")
    ch = changes(df)
    failed = df.loc[df["error"] != "", "key"].nunique() if "error" in df else 0
    width = max(len(v) for v in ch["variant"]) + 2 if len(ch) else 10
    lines = [f"{'variant':<{width}}{'points':>7}" + "".join(f"{TABLE2[m]:>16}" for m in TABLE2),
             "-" * (width + 7 + 16 * len(TABLE2))]
    for name, rows in ch.groupby("variant", sort=False):
        cells = []
        for m in TABLE2:
            c = rows[f"change:{m}"].dropna()
            cells.append(f"{100 * (c < 0).mean():4.0f}% {100 * c.median():+6.0f}%"
                         if len(c) else "")
        lines.append(f"{name:<{width}}{len(rows):>7}" + "".join(f"{c:>16}" for c in cells))
    lines.append("each metric: the share of points where the variant beats passive at the same "
                 "point, and its median change against passive"
                 + (f"; {failed} point(s) failed and are left out" if failed else ""))
    return "\n".join(lines)


def _figure(ch: pd.DataFrame, front: np.ndarray, pick: int | None, out: Path) -> Path:
    fig, panels = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    rms = 100 * ch["change:body_acc_rms"].to_numpy(float)
    for ax, m in zip(panels, OBJECTIVES[1:]):
        x = 100 * ch[f"change:{m}"].to_numpy(float)
        ax.scatter(x[~front], rms[~front], s=14, c="0.6", label="points")
        ax.scatter(x[front], rms[front], s=24, c="C0", label="Pareto front")
        if pick is not None:
            ax.scatter(x[pick], rms[pick], s=140, marker="*", c="C3",
                       label="chosen: better on all six")
        ax.axhline(0, color="k", lw=0.6)
        ax.axvline(0, color="k", lw=0.6)
        ax.set_xlabel(f"{TABLE2[m]} against passive [%]")
    panels[0].set_ylabel("body acc RMS against passive [%]")
    panels[0].legend(fontsize=8)
    fig.suptitle("Tuning: every point of the campaign against passive at the same point",
                 fontsize=10)
    fig.tight_layout()
    path = out / "pareto.png"
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)
    return path
