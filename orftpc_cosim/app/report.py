"""The report of a robustness campaign: a summary table per variant and the figures a
robustness study shows.

The reduction of a variant at a point is its body-acceleration RMS against the passive
suspension's at the same point: ``rms / rms_passive - 1`` (negative is better). Figures:
``reduction_vs_<axis>.png`` (median over the other axes, one line per variant),
``heatmap.png`` (the first two axes, one panel per variant) and ``distribution.png`` (the
reductions of every point, per variant).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from orftpc_cosim.errors import ScenarioError  # noqa: E402


def reductions(df: pd.DataFrame) -> pd.DataFrame:
    """Every non-passive row with its ``reduction`` against passive at the same point (NaN
    where passive's body-acceleration RMS is zero: no reduction is defined there).

    Parameters
    ----------
    df : DataFrame
        ``results.parquet``.
    """
    ok = df[df["error"] == ""] if "error" in df else df
    passive = ok[ok["variant"] == "passive"].set_index("key")["body_acc_rms"]
    active = ok[ok["variant"] != "passive"].copy()
    reference = passive.reindex(active["key"]).to_numpy(float)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = active["body_acc_rms"].to_numpy(float) / reference
    active["reduction"] = np.where(reference > 0, ratio - 1.0, np.nan)
    return active


def summary(df: pd.DataFrame) -> str:
    """The summary table: per variant, points, failures, median and worst reduction, the
    fraction of points worse than passive, stroke violations (median, worst) and |u| max.

    Parameters
    ----------
    df : DataFrame
        ``results.parquet``.
    """
    if "passive" not in set(df["variant"]):
        raise ScenarioError("the campaign has no 'passive' variant to compare with; add it "
                            "to its variants")
    red = reductions(df)
    lines = [f"{'variant':<28}{'points':>7}{'failed':>7}{'median':>8}{'worst':>8}"
             f"{'worse':>7}{'viol med':>9}{'viol max':>9}{'|u| max':>9}",
             "-" * 92]
    for name, rows in df.groupby("variant", sort=False):
        failed = int((rows["error"] != "").sum()) if "error" in rows else 0
        good = rows[rows["error"] == ""] if "error" in rows else rows
        viol = good["stroke_violations"] if "stroke_violations" in good else pd.Series([])
        umax = good["u_max"].max() if "u_max" in good and len(good) else float("nan")
        if name == "passive":
            cells = f"{'':>8}{'':>8}{'':>7}"
        else:
            r = red[red["variant"] == name]["reduction"].dropna()
            cells = (f"{100 * r.median():+7.0f}%{100 * r.max():+7.0f}%"
                     f"{100 * (r > 0).mean():6.0f}%" if len(r) else f"{'':>8}{'':>8}{'':>7}")
        lines.append(f"{name:<28}{len(rows):>7}{failed:>7}{cells}"
                     f"{viol.median() if len(viol) else float('nan'):9.0f}"
                     f"{viol.max() if len(viol) else float('nan'):9.0f}{umax:9.0f}")
    lines.append("median/worst: body-acceleration RMS against passive at the same point; "
                 "worse: the share of points where the variant is worse than passive")
    return "\n".join(lines)


def _axes(df: pd.DataFrame) -> list[str]:
    return [c for c in df.columns if c.startswith("axis:")]


def _file(name: str) -> str:
    return re.sub(r"[^\w.-]", "_", name.removeprefix("axis:"))


def _tick(value) -> object:
    """An axis value as a figure's tick: a table (a road, a fault: a dict once read back from
    Parquet, its absent keys ``None``) as its values (``bump 0.03 1.0 20.0 0.5``), anything
    else as it is."""
    if isinstance(value, dict):
        return " ".join(f"{v:g}" if isinstance(v, float) else str(v)
                        for v in value.values() if v is not None)
    return value


def figures(df: pd.DataFrame, out: Path) -> list[Path]:
    """Draw the figures of the module docstring into ``out``; return their paths.

    Parameters
    ----------
    df : DataFrame
        ``results.parquet``.
    out : Path
        Folder.
    """
    axes = _axes(df)
    red = reductions(df)
    red = red.assign(**{a: red[a].map(_tick) for a in axes})  # tables group by their text
    names = json.loads((out / "axes.json").read_text()) if (out / "axes.json").is_file() else {}

    def label(axis: str) -> str:
        return names.get(axis, axis.removeprefix("axis:"))

    paths = []
    for axis in axes:
        fig, ax = plt.subplots(figsize=(7, 4))
        for name, rows in red.groupby("variant", sort=False):
            m = rows.groupby(axis, sort=True)["reduction"].median()
            ax.plot([str(v) for v in m.index], 100 * m.to_numpy(), "o-", label=name)
        if max(len(str(v)) for v in red[axis]) > 8:
            ax.tick_params(axis="x", labelrotation=30, labelsize=7)
        ax.axhline(0, color="k", lw=0.6)
        ax.set_xlabel(label(axis))
        ax.set_ylabel("body-acceleration RMS against passive [%]")
        ax.set_title("Change of body-acceleration RMS against passive (median over the other "
                     "axes)", fontsize=9)
        ax.legend(fontsize=8)
        paths.append(_save(fig, out / f"reduction_vs_{_file(axis)}.png"))
    variants = list(dict.fromkeys(red["variant"]))
    if len(axes) >= 2 and variants:
        a, b = axes[:2]
        fig, panels = plt.subplots(1, len(variants), figsize=(4.5 * len(variants), 4),
                                   squeeze=False)
        for ax, name in zip(panels[0], variants):
            grid = red[red["variant"] == name].pivot_table(index=a, columns=b,
                                                            values="reduction",
                                                            aggfunc="median")
            im = ax.imshow(100 * grid.to_numpy(float), cmap="RdYlGn_r", aspect="auto",
                           vmin=-60, vmax=60)
            ax.set_xticks(range(len(grid.columns)), [str(v) for v in grid.columns])
            ax.set_yticks(range(len(grid.index)), [str(v) for v in grid.index])
            ax.set_xlabel(label(b))
            if ax is panels[0][0]:
                ax.set_ylabel(label(a))
            ax.set_title(name, fontsize=9)
            for (i, j), v in np.ndenumerate(100 * grid.to_numpy(float)):
                ax.text(j, i, f"{v:+.0f}", ha="center", va="center", fontsize=8)
        fig.colorbar(im, ax=panels[0].tolist(),
                     label="body-acceleration RMS against passive [%]")
        paths.append(_save(fig, out / "heatmap.png", tight=False))
    if variants:
        fig, ax = plt.subplots(figsize=(7, 4))
        data = [100 * red[red["variant"] == n]["reduction"].dropna().to_numpy() for n in variants]
        ax.boxplot(data, tick_labels=variants)
        ax.axhline(0, color="k", lw=0.6)
        ax.set_ylabel("body-acceleration RMS against passive [%]")
        ax.set_title("Distribution over the points")
        paths.append(_save(fig, out / "distribution.png"))
    return paths


def read_results(out: Path, command: str) -> pd.DataFrame:
    """The table ``out/results.parquet`` of a campaign folder.

    Parameters
    ----------
    out : Path
        The campaign folder.
    command : str
        The command that reads it, for the error.

    Raises
    ------
    ScenarioError
        When the folder holds no ``results.parquet``.
    """
    path = Path(out) / "results.parquet"
    if not path.is_file():
        raise ScenarioError(f"folder {str(out)!r} holds no results.parquet; expected a "
                            "campaign folder (orftpc-cosim campaign FILE --out DIR writes one)",
                            command)
    return pd.read_parquet(path)


def campaign_report(out: Path, draw: bool = True) -> str:
    """The summary of ``out/results.parquet`` (and its figures, into ``out``).

    Parameters
    ----------
    out : Path
        The campaign folder.
    draw : bool
        Also draw the figures.

    Raises
    ------
    ScenarioError
        When the folder has no ``results.parquet``, or no passive variant.
    """
    df = read_results(out, "campaign-report")
    text = summary(df)
    if draw:
        figs = figures(df, Path(out))
        text += "\nfigures: " + ", ".join(str(p) for p in figs)
    return text


def _save(fig, path: Path, tight: bool = True) -> Path:
    if tight:
        fig.tight_layout()
    # the bounding box of what is drawn: a long axis name (in words, with its unit) is never
    # cut off, with a layout tight_layout cannot handle (a colour bar over several axes)
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)
    return path
