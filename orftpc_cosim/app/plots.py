"""The figures a reader of the paper expects, from the traces of a scenario run.

- ``states.png``: the estimation error of every observer variant, each against its own true
  states;
- ``fault.png``: every variant's injected sensor fault and its estimate;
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
    """Write the four figures into ``out``; return their paths.

    Parameters
    ----------
    traces : dict of DataFrame
        Each variant's trace.
    out : Path
        Folder.
    umax, zmax : float
        Actuator and stroke limits, drawn as lines.
    columns : dict
        Trace columns of ``u``, ``x1``..``x4``, ``body_acc`` (see
        :func:`~orftpc_cosim.app.runner.metric_columns`).
    """
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    observed = {n: df for n, df in traces.items() if "controller.xhat[1]" in df}
    if observed:
        fig, axes = plt.subplots(4, 1, figsize=(9, 9), sharex=True)
        for i, ax in enumerate(axes):
            for n, df in observed.items():
                error = df[f"controller.xhat[{i + 1}]"] - df[columns[f"x{i + 1}"]]
                ax.plot(df["time"], error, lw=1, label=n)
            ax.axhline(0.0, color="k", lw=0.6)
            ax.set_ylabel(f"error {_STATE_LABELS[i]}")
        axes[0].legend(fontsize=7, ncol=2)
        axes[-1].set_xlabel("time [s]")
        fig.suptitle("Estimation error x_hat - x, each variant against its own true states")
        paths.append(_save(fig, out / "states.png"))
        fig, ax = plt.subplots(figsize=(9, 4))
        for n, df in observed.items():
            if "fault.f[1]" in df and "controller.fhat[1]" in df:
                line, = ax.plot(df["time"], df["controller.fhat[1]"], lw=1,
                                label=f"{n}: estimate")
                ax.plot(df["time"], df["fault.f[1]"], ls="--", lw=1.5, color=line.get_color(),
                        label=f"{n}: injected")
        ax.set_xlabel("time [s]")
        ax.set_ylabel("fault on sensor 1")
        ax.set_title("Each variant's injected fault (dashed) and its estimate (solid)")
        ax.legend(fontsize=7, ncol=2)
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
