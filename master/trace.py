"""Traces: one row per communication point, first column ``time``, then ``component.variable``.

The CSV follows the FMI cross-check conventions: comma separated, header names quoted,
plain float literals (shortest round-trip ``repr``), booleans as 0/1, integers exact (64-bit
included). Strings are quoted CSV fields (``"`` doubled); Binary values are hex. It is written
incrementally, so a run that fails at step k leaves rows 0..k on disk; the sidecar
``<name>.meta.json`` says how the run ended and the type of every column, which
:func:`read_trace` uses to read the values back exactly. Parquet is streamed by row groups
beside it; neither keeps the run in memory.
"""

from __future__ import annotations

import json
import math
import os
import time as _time
from pathlib import Path

import numpy as np
import pandas as pd

from master.component import Value

#: Seconds between flushes of the CSV file (and at the end, a failure, an interruption).
FLUSH_EVERY = 0.5


def format_value(value: Value) -> str:
    """Cross-check literal of one value: ``0``/``1`` for booleans, ``repr`` for floats,
    exact integers, quoted strings, hex for bytes."""
    if isinstance(value, bool | np.bool_):
        return "1" if value else "0"
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, str):
        return '"' + value.replace('"', '""') + '"'
    if isinstance(value, bytes):
        return value.hex()
    return repr(float(value))


#: Rows per Parquet row group (and the most rows a streamed trace holds in memory).
ROW_GROUP = 16384


def _series(values: list, kind: str) -> pd.Series:
    if kind == "uint64":
        return pd.Series(np.array(values, dtype=np.uint64))
    if kind == "integer":
        for dtype in (np.int64, np.uint64):
            try:
                return pd.Series(np.array(values, dtype=dtype))
            except OverflowError:
                continue
        return pd.Series(values, dtype=object)
    if kind == "boolean":
        return pd.Series(values, dtype=bool)
    if kind in ("string", "binary"):
        return pd.Series(values, dtype=object)
    return pd.Series(values, dtype=float)


def _frame(columns: list[str], types: list[str], rows: list[list]) -> pd.DataFrame:
    cols = list(zip(*rows)) if rows else [[] for _ in range(len(columns) + 1)]
    data = {"time": pd.Series(cols[0], dtype=float)}
    for name, kind, values in zip(columns, types, cols[1:]):
        data[name] = _series(list(values), kind)
    return pd.DataFrame(data)


def _arrow_schema(columns: list[str], types: list[str]):
    import pyarrow as pa

    arrow = {"real": pa.float64(), "integer": pa.int64(), "uint64": pa.uint64(),
             "boolean": pa.bool_(), "string": pa.string(), "binary": pa.binary()}
    return pa.schema([("time", pa.float64())] + [(c, arrow.get(t, pa.float64()))
                                                  for c, t in zip(columns, types)])


class TraceWriter:
    """Write a trace as it comes: CSV row by row, Parquet by row groups.

    Memory does not grow with the run: at most :data:`ROW_GROUP` rows are held (for the
    next Parquet row group), unless ``keep`` asks for every row (:meth:`frame`).

    Parameters
    ----------
    columns : list of str
        Column names after ``time``.
    path : path-like, optional
        CSV file to write; ``None`` keeps the trace in memory only.
    types : list of str, optional
        The kind of each column (``"real"``, ``"integer"``, ``"uint64"``, ``"boolean"``,
        ``"string"``, ``"binary"``); default all real.
    parquet : bool
        Also stream ``<path>.parquet`` (when pyarrow is installed).
    keep : bool, optional
        Keep every row for :meth:`frame`; default only when there is no ``path``.
    """

    def __init__(self, columns: list[str], path: str | os.PathLike | None = None,
                 types: list[str] | None = None, parquet: bool = False,
                 keep: bool | None = None):
        self.columns = list(columns)
        self.types = list(types) if types is not None else ["real"] * len(self.columns)
        self.path = Path(path) if path is not None else None
        self.keep = self.path is None if keep is None else keep
        self.rows: list[list[Value]] = []
        self.count = 0
        self._pending: list[list[Value]] = []
        self._file = None
        self._parquet = None
        self._flushed = _time.monotonic()
        if self.path is not None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = open(self.path, "w", newline="\n")  # noqa: SIM115 - closed in close()
            self._file.write(",".join(f'"{c}"' for c in ["time", *self.columns]) + "\n")
            self._file.flush()
            if parquet:
                try:
                    import pyarrow.parquet as pq
                except ImportError:
                    pq = None
                if pq is not None:
                    self._parquet = pq.ParquetWriter(self.path.with_suffix(".parquet"),
                                                     _arrow_schema(self.columns, self.types))

    def append(self, time: float, values: list[Value]) -> None:
        """Add one row (``values`` in :attr:`columns` order); the CSV is flushed at least
        every :data:`FLUSH_EVERY` seconds and on :meth:`close`."""
        row = [time, *values]
        self.count += 1
        if self.keep:
            self.rows.append(row)
        if self._file is not None:
            self._file.write(",".join(map(format_value, row)) + "\n")
            now = _time.monotonic()
            if now - self._flushed > FLUSH_EVERY:
                self._file.flush()
                self._flushed = now
        if self._parquet is not None:
            self._pending.append(row)
            if len(self._pending) >= ROW_GROUP:
                self._write_group()

    def _write_group(self) -> None:
        import pyarrow as pa

        if self._pending:
            df = _frame(self.columns, self.types, self._pending)
            self._parquet.write_table(pa.Table.from_pandas(df, schema=self._parquet.schema,
                                                           preserve_index=False))
            self._pending = []

    def frame(self) -> pd.DataFrame:
        """The trace as a DataFrame (``time`` first), each column of its type's dtype: the
        kept rows, or else the CSV read back."""
        if self.keep or self.path is None:
            return _frame(self.columns, self.types, self.rows)
        return read_trace(self.path)

    def close(self, meta: dict | None = None) -> None:
        """Close the files and write the sidecar ``.meta.json`` (run status, column types)."""
        if self._parquet is not None:
            try:
                self._write_group()
            finally:
                self._parquet.close()
                self._parquet = None
        if self._file is not None:
            self._file.close()
            self._file = None
            if meta is not None:
                meta = {**meta, "rows": self.count,
                        "columns": dict(zip(self.columns, self.types))}
                meta_path = self.path.with_suffix(".meta.json")
                meta_path.write_text(json.dumps(meta, indent=2, default=_jsonable) + "\n")


def _jsonable(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    raise TypeError(f"cannot serialize {type(value).__name__}")


def column_types(path: str | os.PathLike) -> dict[str, str]:
    """The column types recorded in a trace's ``.meta.json`` (empty when there is none)."""
    meta = Path(path).with_suffix(".meta.json")
    try:
        return dict(json.loads(meta.read_text()).get("columns", {}))
    except (OSError, ValueError, AttributeError):
        return {}


def read_trace(path: str | os.PathLike) -> pd.DataFrame:
    """Read a trace written by :class:`TraceWriter` (exactly, by the column types of its
    meta), any cross-check CSV, or a Parquet file.

    Raises
    ------
    ValueError
        If the file has no ``time`` first column.
    """
    path = Path(path)
    if path.suffix == ".parquet":
        df = pd.read_parquet(path)
    else:
        types = column_types(path)
        convert = {"integer": int, "uint64": int, "string": str, "binary": bytes.fromhex}
        converters = {c: convert[k] for c, k in types.items() if k in convert}
        if converters:
            reals = [c for c, k in types.items() if k in ("real", "boolean")] + ["time"]
            df = pd.read_csv(path, quotechar='"', skipinitialspace=True,
                             converters=converters, keep_default_na=False,
                             na_values={c: ["nan", "NaN", ""] for c in reals})
            for c, k in types.items():
                if k in ("integer", "uint64") and c in df:
                    df[c] = _series(df[c].tolist(), k)
        else:
            df = pd.read_csv(path, quotechar='"', skipinitialspace=True)
    if len(df.columns) == 0 or df.columns[0] != "time":
        raise ValueError(f"trace {str(path)!r} has no 'time' first column; got "
                         f"{list(df.columns[:3])}")
    return df
