"""The figures a reader of the paper expects, from the traces of a scenario run.

- ``states.png``: true states against their estimates, per observer variant;
- ``fault.png``: injected sensor fault against its estimate;
- ``control.png``: control force of every controlled variant, with the actuator limit;
- ``passive_vs_active.png``: body acceleration, suspension deflection and tire deflection.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

_STATE_LABELS = ("x1 tire defl. [m]", "x2 wheel vel. [m/s]", "x3 stroke [m]", "x4 body vel. [m/s]")


def plot_all(traces: dict[str, pd.DataFrame], out: Path, umax: float, zmax: float,
             columns: dict[str, str]) -> list[Path]:
    """Write the four figures into ``out``; return their paths."""
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    observed = {n: df for n, df in traces.items() if "controller.xhat[1]" in df}
    if observed:
        fig, axes = plt.subplots(4, 1, figsize=(9, 9), sharex=True)
        for i, ax in enumerate(axes):
            first = next(iter(observed.values()))
            ax.plot(first["time"], first[f"plant.x{i + 1}"], "k", lw=2, label="true")
            for n, df in observed.items():
                ax.plot(df["time"], df[f"controller.xhat[{i + 1}]"], lw=1, label=f"{n}")
            ax.set_ylabel(_STATE_LABELS[i])
        axes[0].legend(fontsize=7, ncol=2)
        axes[-1].set_xlabel("time [s]")
        fig.suptitle("States and their estimates (true trace of the first variant)")
        paths.append(_save(fig, out / "states.png"))
        fig, ax = plt.subplots(figsize=(9, 4))
        for n, df in observed.items():
            if "fault.f[1]" in df and "controller.fhat[1]" in df:
                ax.plot(df["time"], df["fault.f[1]"], "k", lw=2)
                ax.plot(df["time"], df["controller.fhat[1]"], lw=1, label=f"{n} estimate")
        ax.set_xlabel("time [s]")
        ax.set_ylabel("fault on sensor 1")
        ax.set_title("Injected fault (black) and its estimate")
        ax.legend(fontsize=7)
        paths.append(_save(fig, out / "fault.png"))
    fig, ax = plt.subplots(figsize=(9, 4))
    for n, df in traces.items():
        ax.plot(df["time"], df[columns["u"]], lw=1, label=n)
    for s in (1, -1):
        ax.axhline(s * umax, color="r", ls="--", lw=0.8)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("u [N]")
    ax.set_title("Control force (dashed: actuator limit)")
    ax.legend(fontsize=7)
    paths.append(_save(fig, out / "control.png"))
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    for n, df in traces.items():
        for ax, key in zip(axes, ("body_acc", "x3", "x1")):
            ax.plot(df["time"], df[columns[key]], lw=2 if n == "passive" else 1, label=n)
    for s in (1, -1):
        axes[1].axhline(s * zmax, color="r", ls="--", lw=0.8)
    for ax, lab in zip(axes, ("body acc. [m/s^2]", "susp. defl. [m]", "tire defl. [m]")):
        ax.set_ylabel(lab)
    axes[0].legend(fontsize=7, ncol=2)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle("Passive vs active")
    paths.append(_save(fig, out / "passive_vs_active.png"))
    return paths


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
