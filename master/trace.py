"""Traces: one row per communication point, first column ``time``, then ``component.variable``.

The CSV follows the FMI cross-check conventions: comma separated, header names quoted,
plain float literals (shortest round-trip ``repr``), booleans as 0/1. It is written
incrementally and flushed row by row, so a run that fails at step k leaves rows 0..k on disk;
the sidecar ``<name>.meta.json`` says how the run ended.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pandas as pd

from master.component import Value


def format_value(value: Value) -> str:
    """Cross-check literal of one value: ``0``/``1`` for booleans, ``repr`` for floats."""
    if isinstance(value, bool | np.bool_):
        return "1" if value else "0"
    if isinstance(value, int | np.integer):
        return str(int(value))
    return repr(float(value))


class TraceWriter:
    """Collect rows in memory and append them to a CSV file as they come.

    Parameters
    ----------
    columns : list of str
        Column names after ``time``.
    path : path-like, optional
        CSV file to write; ``None`` keeps the trace in memory only.
    """

    def __init__(self, columns: list[str], path: str | os.PathLike | None = None):
        self.columns = list(columns)
        self.rows: list[list[Value]] = []
        self.path = Path(path) if path is not None else None
        self._file = None
        if self.path is not None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = open(self.path, "w", newline="\n")  # noqa: SIM115 - closed in close()
            self._file.write(",".join(f'"{c}"' for c in ["time", *self.columns]) + "\n")
            self._file.flush()

    def append(self, time: float, values: list[Value]) -> None:
        """Add one row (``values`` in :attr:`columns` order) and flush it to disk."""
        row = [time, *values]
        self.rows.append(row)
        if self._file is not None:
            self._file.write(",".join(format_value(v) for v in row) + "\n")
            self._file.flush()

    def frame(self) -> pd.DataFrame:
        """The trace as a DataFrame (``time`` as the first column)."""
        return pd.DataFrame(self.rows, columns=["time", *self.columns])

    def close(self, meta: dict | None = None) -> None:
        """Close the CSV and write the sidecar ``.meta.json`` (run status, algorithm, ...)."""
        if self._file is not None:
            self._file.close()
            self._file = None
            if meta is not None:
                meta_path = self.path.with_suffix(".meta.json")
                meta_path.write_text(json.dumps(meta, indent=2, default=_jsonable) + "\n")


def _jsonable(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    raise TypeError(f"cannot serialize {type(value).__name__}")


def read_trace(path: str | os.PathLike) -> pd.DataFrame:
    """Read a trace written by :class:`TraceWriter` (or any cross-check CSV, or a Parquet file).

    Raises
    ------
    ValueError
        If the file has no ``time`` first column.
    """
    path = Path(path)
    if path.suffix == ".parquet":
        df = pd.read_parquet(path)
    else:
        df = pd.read_csv(path, quotechar='"', skipinitialspace=True)
    if len(df.columns) == 0 or df.columns[0] != "time":
        raise ValueError(f"trace {str(path)!r} has no 'time' first column; got "
                         f"{list(df.columns[:3])}")
    return df


def write_parquet(df: pd.DataFrame, path: str | os.PathLike) -> bool:
    """Write ``df`` as Parquet when pyarrow is installed; return whether it was written."""
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        return False
    df.to_parquet(path, index=False)
    return True
