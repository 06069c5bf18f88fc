"""Traces: one row per communication point, first column ``time``, then ``component.variable``.

The CSV follows the FMI cross-check conventions: comma separated, header names quoted,
plain float literals (shortest round-trip ``repr``), booleans as 0/1, integers exact (64-bit
included). Strings are quoted CSV fields (``"`` doubled); Binary values are hex. It is written
incrementally under a temporary name (``trace.csv.part``; Parquet ``trace.parquet.part``,
streamed by row groups), so neither keeps the run in memory, and renamed into place when the
run ends, however it ends: a run that fails at step k leaves rows 0..k, and a reader never
sees half a file under the final name. The sidecar ``<name>.meta.json`` (written the same
way) says how the run ended and the type of every column, which :func:`read_trace` uses to
read the values back exactly. Where a file cannot be written (a full disk), the run fails
with :class:`~master.errors.WriteError` naming it, what was written stays under its ``.part``
name, and the meta, when it can still be written, says which file failed and why.
"""

from __future__ import annotations

import json
import math
import os
import time as _time
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from master.component import Value
from master.errors import WriteError

if TYPE_CHECKING:
    import pandas as pd

#: Suffix of a file being written (renamed to its final name when complete).
PART = ".part"

#: Seconds between flushes of the CSV file (and at the end, a failure, an interruption).
FLUSH_EVERY = 0.5


def part(path: Path) -> Path:
    """The temporary name ``path`` is written under."""
    return path.with_name(path.name + PART)


def write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` under its temporary name and rename it into place: a
    reader sees the previous file or the whole new one, never half.

    Parameters
    ----------
    path : path-like
        The file.
    text : str
        Its content.

    Raises
    ------
    WriteError
        Naming the file and the reason (the temporary file is removed).
    """
    path = Path(path)
    try:
        part(path).write_text(text)
        os.replace(part(path), path)
    except OSError as e:
        part(path).unlink(missing_ok=True)
        raise WriteError(f"{str(path)!r} cannot be written: {e.strerror or e}") from None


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


#: The literals of the two booleans (:func:`format_value`).
_BOOLEAN = {True: "1", False: "0"}


def _literals(column: tuple) -> list[str]:
    """The :func:`format_value` literals of one column of a block: where every value is of
    one plain type (``float``, ``int``, ``bool``, ``str``: one C-level pass finds out), the
    formatter :func:`format_value` takes for that type, mapped over the column at once;
    otherwise value by value."""
    kinds = set(map(type, column))
    if len(kinds) == 1:
        kind = kinds.pop()
        if kind is float:
            return list(map(float.__repr__, column))
        if kind is int:
            return list(map(int.__repr__, column))
        if kind is bool:
            return list(map(_BOOLEAN.__getitem__, column))
        if kind is str:
            return ['"' + v.replace('"', '""') + '"' for v in column]
    return list(map(format_value, column))


def format_block(rows: list[list[Value]]) -> str:
    """CSV lines of :func:`format_value` literals for a block of rows, formatted column by
    column (:func:`_literals`), so the bytes are those of formatting value by value.

    Parameters
    ----------
    rows : list of list
        Rows of equal length: the time and the values.
    """
    if not rows:
        return ""
    columns = [_literals(column) for column in zip(*rows)]
    return "\n".join(map(",".join, zip(*columns))) + "\n"


#: Rows per Parquet row group (and the most rows a streamed trace holds in memory).
ROW_GROUP = 16384
#: Rows the CSV formats at once (:func:`format_block`), unless :data:`FLUSH_EVERY` passes.
BLOCK = 4096


def _array(values, kind: str):
    """A column's values as the array of its kind: ``uint64``, ``int64`` (``uint64`` or
    Python integers where they do not fit), ``bool``, ``float``; a list of strings or
    bytes."""
    if kind == "uint64":
        return np.array(values, dtype=np.uint64)
    if kind == "integer":
        for dtype in (np.int64, np.uint64):
            try:
                return np.array(values, dtype=dtype)
            except OverflowError:
                continue
        return np.array(values, dtype=object)
    if kind == "boolean":
        return np.array(values, dtype=bool)
    if kind in ("string", "binary"):
        return list(values)
    return np.array(values, dtype=float)


def _frame(columns: list[str], types: list[str], rows: list[list]) -> pd.DataFrame:
    import pandas as pd  # only where a trace becomes a frame: a run writes without it

    cols = list(zip(*rows)) if rows else [[] for _ in range(len(columns) + 1)]
    data = {"time": pd.Series(cols[0], dtype=float)}
    for name, kind, values in zip(columns, types, cols[1:]):
        data[name] = pd.Series(_array(values, kind),
                               dtype=object if kind in ("string", "binary") else None)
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
        self._block: list[list[Value]] = []  # rows the CSV has not formatted yet
        self._file = None
        self._parquet = None
        self._flushed = _time.monotonic()
        #: Why writing failed (the file and the reason), ``None`` while it has not.
        self.failed: str | None = None
        if self.path is not None:
            self.parquet_path = self.path.with_suffix(".parquet") if parquet else None
            with self._writing(self.path):
                self.path.parent.mkdir(parents=True, exist_ok=True)
                self._file = open(part(self.path), "w", newline="\n")  # noqa: SIM115
                self._file.write(",".join(f'"{c}"' for c in ["time", *self.columns]) + "\n")
                self._file.flush()
            if parquet:
                try:
                    import pyarrow.parquet as pq
                except ImportError:
                    pq = None
                if pq is not None:
                    with self._writing(self.parquet_path):
                        self._parquet = pq.ParquetWriter(
                            part(self.parquet_path), _arrow_schema(self.columns, self.types))

    @contextmanager
    def _writing(self, target: Path):
        """Turn an ``OSError`` while writing ``target`` into a :class:`WriteError` naming it,
        after closing the files: the rows written so far stay in the CSV's ``.part``; the
        Parquet ``.part``, which lacks its last row groups (and, on a full disk, its footer),
        is removed."""
        try:
            yield
        except OSError as e:
            kept = part(self.path)
            self.failed = (f"{str(target)!r} cannot be written: {e.strerror or e}; " + (
                f"the rows written so far are in {str(kept)!r}" if kept.exists() else
                "no row was written"))
            self._abandon()
            if self.parquet_path is not None:
                part(self.parquet_path).unlink(missing_ok=True)
            raise WriteError(self.failed) from None

    def _abandon(self) -> None:
        """Close the files after a failed write, ignoring further errors."""
        for f in (self._file, self._parquet):
            try:
                if f is not None:
                    f.close()
            except (OSError, ValueError):
                pass
        self._file = self._parquet = None

    def append(self, time: float, values: list[Value]) -> None:
        """Add one row (``values`` in :attr:`columns` order); the CSV formats its rows by
        blocks of :data:`BLOCK` and is written and flushed at least every
        :data:`FLUSH_EVERY` seconds and on :meth:`close`."""
        row = [time, *values]
        self.count += 1
        if self.keep:
            self.rows.append(row)
        if self._file is not None:
            self._block.append(row)
            if len(self._block) >= BLOCK or _time.monotonic() - self._flushed > FLUSH_EVERY:
                self._write_block()
        if self._parquet is not None:
            self._pending.append(row)
            if len(self._pending) >= ROW_GROUP:
                with self._writing(self.parquet_path):
                    self._write_group()

    def _write_block(self) -> None:
        """Format the block's rows into the CSV and flush it when :data:`FLUSH_EVERY` has
        passed."""
        with self._writing(self.path):
            self._file.write(format_block(self._block))
            self._block = []
            now = _time.monotonic()
            if now - self._flushed > FLUSH_EVERY:
                self._file.flush()
                self._flushed = now

    def _write_group(self) -> None:
        import pyarrow as pa

        if self._pending:
            schema = self._parquet.schema
            cols = list(zip(*self._pending))
            arrays = [pa.array(_array(values, kind), type=field.type)
                      for values, kind, field in zip(cols, ["real", *self.types], schema)]
            self._parquet.write_table(pa.Table.from_arrays(arrays, schema=schema))
            self._pending = []

    def frame(self) -> pd.DataFrame:
        """The trace as a DataFrame (``time`` first), each column of its type's dtype: the
        kept rows, or else the CSV read back."""
        if self.keep or self.path is None:
            return _frame(self.columns, self.types, self.rows)
        return read_trace(part(self.path) if self.failed else self.path)

    def close(self, meta: dict | None = None) -> None:
        """Close the files, rename them into place and write the sidecar ``.meta.json`` (run
        status, column types, and ``write_error`` where a file could not be written: then the
        trace stays under its ``.part`` name, which the meta's ``trace`` names).

        Raises
        ------
        WriteError
            When closing a file fails (its rows stay under the ``.part`` name), or the meta
            cannot be written.
        """
        if self.path is None:
            return
        error = None
        if self.failed is None:
            try:
                if self._parquet is not None:
                    with self._writing(self.parquet_path):
                        self._write_group()
                        self._parquet.close()
                        self._parquet = None
                if self._file is not None:
                    self._write_block()
                    with self._writing(self.path):
                        self._file.close()
                        self._file = None
                    os.replace(part(self.path), self.path)
                    if self.parquet_path is not None and part(self.parquet_path).exists():
                        os.replace(part(self.parquet_path), self.parquet_path)
            except WriteError as e:
                error = e
        self._abandon()
        if meta is not None:
            meta = {**meta, "rows": self.count,
                    "columns": dict(zip(self.columns, self.types)),
                    "trace": (part(self.path) if self.failed else self.path).name}
            if self.failed:
                meta["write_error"] = self.failed
                if meta.get("completed"):  # the run did, its trace did not
                    meta.update(completed=False, ended=f"failed writing the trace: "
                                f"{self.failed}")
            write_text(self.path.with_suffix(".meta.json"),
                       json.dumps(meta, indent=2, default=_jsonable) + "\n")
        if error is not None:
            raise error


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
    import pandas as pd  # the readers: a run writes without it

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
                    df[c] = pd.Series(_array(df[c].tolist(), k), index=df.index)
        else:
            df = pd.read_csv(path, quotechar='"', skipinitialspace=True)
    if len(df.columns) == 0 or df.columns[0] != "time":
        raise ValueError(f"trace {str(path)!r} has no 'time' first column; got "
                         f"{list(df.columns[:3])}")
    return df
