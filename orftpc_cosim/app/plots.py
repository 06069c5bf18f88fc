"""The figures a reader of the paper expects, from the traces of a scenario run.

- ``states.png``: per observer variant (a column each; not the true-state one, whose
  estimate is the state), every state and its estimate, and below each the estimation error
  on its own axes;
- ``fault.png``: every variant's injected sensor fault and its estimate, per sensor;
- ``control.png``: control force of every controlled variant, with the actuator limit;
- ``passive_vs_active.png``: body acceleration, suspension deflection and tire deflection.

Every line stays visible: variants whose curves coincide exactly are drawn once and named
together in one legend entry (``passive = descriptor_road_unknown``); the others differ in
colour and in line style, so that two nearly equal curves both show. Limits are in the
legend; error axes are scaled to the 99th percentile of the error (with a margin), so that a
single spike (the fault switching on) cannot flatten the rest, and say when they clip it.
"""

from __future__ import annotations

from itertools import cycle
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from orftpc_cosim.model.quarter_car import STATE_UNITS  # noqa: E402

STATE_LABELS = ("x1 tire defl. [m]", "x2 wheel vel. [m/s]", "x3 stroke [m]",
                "x4 body vel. [m/s]")
STYLES = ("-", "--", "-.", ":")


def distinct(traces: dict[str, pd.DataFrame], columns: list[str]) -> dict[str, list[str]]:
    """Variants grouped by coinciding curves: first name -> every name whose ``columns``
    equal its own sample by sample, to 1e-9 of the curve's range (one curve, one legend
    entry).

    Parameters
    ----------
    traces : dict of DataFrame
        Each variant's trace.
    columns : list of str
        The columns that make the curve.
    """
    groups: dict[str, list[str]] = {}
    for name, df in traces.items():
        data = df[columns].to_numpy(float)
        for first in groups:
            other = traces[first][columns].to_numpy(float)
            scale = 1e-9 * max(float(np.nanmax(np.abs(other))), 1e-300)
            if other.shape == data.shape and np.allclose(other, data, rtol=0.0, atol=scale):
                groups[first].append(name)
                break
        else:
            groups[name] = [name]
    return groups


def _styles():
    """(colour, line style) pairs; consecutive curves differ in both."""
    colors = [f"C{i}" for i in range(10) if i not in (3, 7)]  # red: limits; grey: passive
    return cycle((colors[i % len(colors)], STYLES[i % len(STYLES)])
                 for i in range(len(colors) * len(STYLES)))


def _limit(ax, value: float, label: str) -> None:
    ax.axhline(value, color="r", ls="--", lw=0.8, label=label)
    ax.axhline(-value, color="r", ls="--", lw=0.8)


def _is_true_state(df: pd.DataFrame, columns: dict) -> bool:
    return all(np.allclose(df[f"controller.xhat[{i + 1}]"], df[columns[f"x{i + 1}"]],
                           rtol=1e-9, atol=0.0) for i in range(4))


def _robust_ylim(ax, values: np.ndarray, floor: float = 0.0) -> bool:
    """Symmetric limits at 1.3 times the 99th percentile of ``|values|`` (at least
    ``floor``); True when they clip some value."""
    a = np.abs(values[np.isfinite(values)])
    if not a.size or a.max() == 0:
        return False
    top = min(max(1.3 * np.percentile(a, 99), floor), 1.05 * a.max())
    if top <= 0:
        return False
    ax.set_ylim(-top, top)
    return bool(a.max() > top)


def plot_all(traces: dict[str, pd.DataFrame], out: Path, umax: float, zmax: float,
             columns: dict[str, str], sensors: dict[str, list[str]] | None = None
             ) -> list[Path]:
    """Write the four figures into ``out``; return their paths.

    Parameters
    ----------
    traces : dict of DataFrame
        Each variant's trace.
    out : Path
        Folder.
    umax, zmax : float
        Actuator [N] and stroke [m] limits, drawn as lines.
    columns : dict
        Trace columns of ``u``, ``x1``..``x4``, ``body_acc`` (see
        :func:`~orftpc_cosim.app.runner.metric_columns`).
    sensors : dict, optional
        Each variant's sensors (state names), for the units of its faults.
    """
    out.mkdir(parents=True, exist_ok=True)
    sensors = sensors or {}
    style = dict(zip([n for n in traces if n != "passive"], _styles()))  # one per variant
    style["passive"] = ("0.55", "-")
    paths = []
    observed = {n: df for n, df in traces.items() if "controller.xhat[1]" in df}
    if observed:
        # a controller fed the true state has no estimate to show: x_hat is x
        estimated = {n: df for n, df in observed.items() if not _is_true_state(df, columns)}
        observed = estimated or observed
        paths.append(_states(observed, out, columns))
        paths.append(_faults(observed, out, sensors, style))
    paths.append(_control(traces, out, umax, columns, style))
    paths.append(_passive_vs_active(traces, out, zmax, columns, style))
    return paths


def _states(observed: dict, out: Path, columns: dict) -> Path:
    n = len(observed)
    fig, axes = plt.subplots(8, n, figsize=(3.6 * n + 1.2, 15), sharex=True, squeeze=False)
    for j, (name, df) in enumerate(observed.items()):
        t = df["time"]
        axes[0, j].set_title(name, fontsize=9)
        for i in range(4):
            true = df[columns[f"x{i + 1}"]].to_numpy(float)
            est = df[f"controller.xhat[{i + 1}]"].to_numpy(float)
            ax, err_ax = axes[2 * i, j], axes[2 * i + 1, j]
            ax.plot(t, true, color="k", lw=1.6, label="true")
            ax.plot(t, est, color="C1", lw=1.0, ls="--", label="estimate")
            err_ax.plot(t, est - true, color="C3", lw=0.9, label="estimate - true")
            err_ax.axhline(0.0, color="k", lw=0.5)
            for a, clipped in ((ax, _robust_ylim(ax, np.r_[true, est],
                                                 1.1 * np.abs(true).max())),
                               (err_ax, _robust_ylim(err_ax, est - true))):
                if clipped:
                    a.text(0.01, 0.95, "spikes clipped (99th-percentile scale)", fontsize=6,
                           transform=a.transAxes, va="top")
            if j == 0:
                ax.set_ylabel(STATE_LABELS[i], fontsize=8)
                err_ax.set_ylabel(f"error {STATE_LABELS[i].split(' ', 1)[1]}", fontsize=8)
            if j == 0 and i == 0:
                ax.legend(fontsize=7, loc="upper right")
                err_ax.legend(fontsize=7, loc="upper right")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle("States and their estimates (dashed), and the estimation error below each")
    return _save(fig, out / "states.png")


def _faults(observed: dict, out: Path, sensors: dict, style: dict) -> Path:
    count = max(sum(1 for c in df if c.startswith("fault.f[")) for df in observed.values())
    fig, axes = plt.subplots(max(count, 1), 1, figsize=(12, 3.2 * max(count, 1)),
                             sharex=True, squeeze=False)
    for k, ax in enumerate(axes[:, 0]):
        injected = {n: df for n, df in observed.items() if f"fault.f[{k + 1}]" in df}
        groups = distinct(injected, [f"fault.f[{k + 1}]"])
        for first, names in groups.items():
            which = "every variant" if len(groups) == 1 else " = ".join(names)
            ax.plot(injected[first]["time"], injected[first][f"fault.f[{k + 1}]"], color="k",
                    lw=2.2, alpha=0.35, label=f"injected ({which})")
        for name, df in injected.items():
            if f"controller.fhat[{k + 1}]" in df:
                color, ls = style[name]
                ax.plot(df["time"], df[f"controller.fhat[{k + 1}]"], color=color, ls=ls,
                        lw=1.1, label=f"{name}: estimate")
        units = {STATE_UNITS.get(sensors.get(n, [None] * (k + 1))[k], "?")
                 for n in injected if len(sensors.get(n, [])) > k}
        which = {sensors[n][k] for n in injected if len(sensors.get(n, [])) > k}
        unit = units.pop() if len(units) == 1 else "sensor units"
        ax.set_ylabel(f"fault on sensor {k + 1} ({', '.join(sorted(which)) or '?'}) [{unit}]")
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle("Injected sensor fault (thick grey) and each observer's estimate")
    return _save(fig, out / "fault.png")


def _control(traces: dict, out: Path, umax: float, columns: dict, style: dict) -> Path:
    fig, ax = plt.subplots(figsize=(9, 4))
    for first, names in distinct(traces, [columns["u"]]).items():
        color, ls = style[first]
        df = traces[first]
        ax.plot(df["time"], df[columns["u"]], color=color, ls=ls, lw=1.1,
                label=" = ".join(names))
    _limit(ax, umax, f"actuator limit ±{umax:g} N")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("control force u [N]")
    ax.set_title("Control force")
    ax.legend(fontsize=7, ncol=2)
    return _save(fig, out / "control.png")


def _passive_vs_active(traces: dict, out: Path, zmax: float, columns: dict,
                       style: dict) -> Path:
    keys = ("body_acc", "x3", "x1")
    fig, axes = plt.subplots(3, 1, figsize=(9, 9), sharex=True)
    for first, names in distinct(traces, [columns[k] for k in keys]).items():
        df = traces[first]
        (color, ls), lw = style[first], 2.6 if "passive" in names else 1.2
        for ax, key in zip(axes, keys):
            ax.plot(df["time"], df[columns[key]], color=color, ls=ls, lw=lw,
                    label=" = ".join(names))
    _limit(axes[1], zmax, f"stroke limit ±{zmax:g} m")
    for ax, lab in zip(axes, ("body acceleration [m/s²]", "suspension deflection x3 [m]",
                              "tire deflection x1 [m]")):
        ax.set_ylabel(lab)
    axes[0].legend(fontsize=7, ncol=2)
    axes[1].legend(handles=[h for h in axes[1].get_legend_handles_labels()[0]
                            if h.get_label().startswith("stroke limit")], fontsize=7,
                   loc="lower right")
    axes[-1].set_xlabel("time [s]")
    fig.suptitle("Passive against active: the Table 2 signals")
    return _save(fig, out / "passive_vs_active.png")


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
