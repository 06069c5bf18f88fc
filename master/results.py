"""Results of other tools, read and written: cross-check CSV, Parquet, and ``.mat`` files.

Two ``.mat`` layouts are read:

- the Modelica result format that Dymola and OpenModelica write (``Aclass``, ``name``,
  ``dataInfo``, ``data_1`` for parameters, ``data_2`` for time-varying variables; ``name``
  stored transposed when ``Aclass`` says ``binTrans``; a negative ``dataInfo`` index is a
  negated alias);
- the MATLAB layout :func:`write_mat` writes: one struct per signal with ``time`` and
  ``data``, and a cell array ``names`` with the signals' original names (MATLAB variable
  names cannot hold ``.`` or ``[``).
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
import pandas as pd

from master.trace import read_trace


def _strings(matrix, transposed: bool) -> list[str]:
    """The strings of a MATLAB char matrix (one per row, or per column when transposed);
    ``loadmat`` returns its rows as strings."""
    rows = [str(r) for r in np.asarray(matrix).ravel()]
    width = max((len(r) for r in rows), default=0)
    grid = np.array([list(r.ljust(width)) for r in rows]).reshape(len(rows), width)
    if transposed:
        grid = grid.T
    return ["".join(r).rstrip().rstrip("\x00") for r in grid]


def read_modelica_mat(data: dict) -> pd.DataFrame:
    """The DataFrame (``time`` first) of a Modelica result file loaded by ``loadmat``."""
    aclass = _strings(data["Aclass"], transposed=False)
    transposed = len(aclass) > 3 and aclass[3].startswith("binTrans")
    names = _strings(data["name"], transposed)
    info = np.asarray(data["dataInfo"])
    info = info.T if transposed else info
    d1 = np.asarray(data.get("data_1", np.zeros((1, 0))))
    d2 = np.asarray(data["data_2"])
    d1 = d1.T if transposed else d1
    d2 = d2.T if transposed else d2
    time = d2[:, 0]
    columns = {"time": time}
    for name, row in zip(names, info):
        which, index = int(row[0]), int(row[1])
        if which == 0 or name == "time":
            continue
        source = d1 if which == 1 else d2
        values = np.sign(index) * source[:, abs(index) - 1]
        columns[name] = np.full(len(time), values[0]) if which == 1 else values
    return pd.DataFrame(columns)


def read_result(path: str | os.PathLike) -> pd.DataFrame:
    """A result as a DataFrame with ``time`` first: trace CSV, Parquet or ``.mat``.

    Raises
    ------
    ValueError
        If the file has no time column or is a ``.mat`` of neither layout.
    """
    path = Path(path)
    if path.suffix.lower() != ".mat":
        return read_trace(path)
    from scipy.io import loadmat

    data = loadmat(str(path), squeeze_me=False)
    if "Aclass" in data:
        return read_modelica_mat(data)
    if "names" in data:
        names = [str(np.asarray(n).ravel()[0]) for n in np.asarray(data["names"]).ravel()]
        keys = [_identifier(n) for n in names]
        first = data[keys[0]][0, 0]
        out = {"time": np.asarray(first["time"]).ravel()}
        for n, k in zip(names, keys):
            out[n] = np.asarray(data[k][0, 0]["data"]).ravel()
        return pd.DataFrame(out)
    raise ValueError(f"result file {str(path)!r} is neither a Modelica result (Aclass, name, "
                     "dataInfo, data_2) nor a file written by 'cosim convert'")


def _identifier(name: str) -> str:
    ident = re.sub(r"\W", "_", name)
    return ident if re.match(r"[A-Za-z]", ident) else f"s_{ident}"


def strip_prefix(df: pd.DataFrame, component: str) -> pd.DataFrame:
    """Keep ``time`` and the columns of ``component``, renamed without ``component.``.

    Raises
    ------
    ValueError
        If no column belongs to ``component``.
    """
    cols = [c for c in df.columns[1:] if c.startswith(f"{component}.")]
    if not cols:
        comps = sorted({c.partition(".")[0] for c in df.columns[1:]})
        raise ValueError(f"the trace has no signal of component {component!r}; its "
                         f"components are {comps}")
    return df[["time", *cols]].rename(columns={c: c[len(component) + 1:] for c in cols})


def write_mat(df: pd.DataFrame, path: str | os.PathLike) -> None:
    """Write ``df`` as a MATLAB ``.mat``: one struct per signal (``time``, ``data``) and the
    original names in ``names``. Integers stay exact (int64/uint64); strings and binaries
    are left out."""
    from scipy.io import savemat

    t = df["time"].to_numpy(float)
    out, names = {}, []
    for c in df.columns[1:]:
        # strings and binaries (object, or pandas' string dtype) have no numeric form
        if not (pd.api.types.is_numeric_dtype(df[c]) or pd.api.types.is_bool_dtype(df[c])):
            continue
        ident = _identifier(c)
        if ident in out:
            raise ValueError(f"signals {c!r} and another both become MATLAB name {ident!r}")
        data = df[c].to_numpy()
        # integers keep their 64-bit type (MATLAB has int64 and uint64); booleans as uint8
        out[ident] = {"time": t, "data": data.astype(np.uint8) if data.dtype == bool
                      else data if data.dtype.kind in "iu" else data.astype(float)}
        names.append(c)
    out["names"] = np.array(names, dtype=object)
    savemat(str(path), out)
