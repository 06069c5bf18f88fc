"""Typed get/set callables over fmpy's ctypes bindings of the FMI accessors.

fmpy's ``getReal(vrs)`` builds its ctypes arrays on every call. In a co-simulation loop the same
value references are read at every communication point, so the arrays are built once here
and the ctypes function fmpy loaded (with fmpy's argument types) is called with them; its
status is checked here as fmpy's wrapper would, raising fmpy's ``FMICallException``.
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable

from fmpy.fmi1 import FMICallException

from master.errors import StepError
from master.fmu.variables import INT_RANGES

#: ctypes element type per accessor suffix (FMI 2 Integer and Boolean are C ints; FMI 3
#: Boolean is a C bool).
CTYPES = {"Real": ctypes.c_double, "Integer": ctypes.c_int, "Boolean": ctypes.c_int,
          "String": ctypes.c_char_p, "Float64": ctypes.c_double, "Float32": ctypes.c_float,
          "Int8": ctypes.c_int8, "UInt8": ctypes.c_uint8, "Int16": ctypes.c_int16,
          "UInt16": ctypes.c_uint16, "Int32": ctypes.c_int32, "UInt32": ctypes.c_uint32,
          "Int64": ctypes.c_int64, "UInt64": ctypes.c_uint64, "Clock": ctypes.c_bool}


def accessor(fmu, prefix: str, suffix: str, vrs: list[int], n: int, write: bool,
             n_values: bool, label: str) -> Callable:
    """A reader ``read() -> list`` or a writer ``write(values, slots)`` for one accessor.

    Parameters
    ----------
    fmu : fmpy FMU object
        Instantiated; its ``<prefix>Get<suffix>`` / ``Set`` functions are called.
    prefix : str
        ``"fmi2"`` or ``"fmi3"``.
    suffix : str
        Accessor type (``"Real"``, ``"Int64"``, ``"Binary"``, ...).
    vrs : list of int
        Unique value references.
    n : int
        Number of values (the sum of the variables' sizes).
    write : bool
        Build a writer instead of a reader.
    n_values : bool
        Whether the function takes ``nValues`` (FMI 3).
    label : str
        Names the component in range errors.
    """
    vr = (ctypes.c_uint * len(vrs))(*vrs)
    nvr = len(vrs)
    comp = fmu.component
    fn = checked(fmu, f"{prefix}{'Set' if write else 'Get'}{suffix}")
    if suffix == "Binary":
        return _binary(fn, comp, vr, nvr, n, write)
    ctype = ctypes.c_bool if (prefix, suffix) == ("fmi3", "Boolean") else CTYPES[suffix]
    buf = (ctype * n)()
    extra = (n,) if n_values else ()
    if not write:
        if ctype is ctypes.c_char_p:
            def read_strings() -> list:
                fn(comp, vr, nvr, buf, *extra)
                return [b.decode("utf-8", "replace") if b is not None else "" for b in buf]
            return read_strings
        if suffix in ("Boolean", "Clock"):
            def read_booleans() -> list:
                fn(comp, vr, nvr, buf, *extra)
                return [bool(b) for b in buf]
            return read_booleans

        def read() -> list:
            fn(comp, vr, nvr, buf, *extra)
            return buf[:]
        return read
    lo, hi = INT_RANGES.get(suffix, (None, None))
    if ctype is ctypes.c_char_p:
        keep: list[bytes] = []

        def write_strings(values, slots) -> None:
            keep[:] = [str(v).encode("utf-8") for v in values]
            for s, b in zip(slots, keep):
                buf[s] = b
            fn(comp, vr, nvr, buf, *extra)
        return write_strings
    if lo is not None:
        def write_integers(values, slots) -> None:
            for s, v in zip(slots, values):
                if not lo <= v <= hi:
                    raise StepError(f"{label}: value {v} is outside the range of {suffix} "
                                    f"[{lo}, {hi}]", label, float("nan"))
                buf[s] = v
            fn(comp, vr, nvr, buf, *extra)
        return write_integers

    def write_values(values, slots) -> None:
        for s, v in zip(slots, values):
            buf[s] = v
        fn(comp, vr, nvr, buf, *extra)
    return write_values


def checked(fmu, name: str) -> Callable:
    """fmpy's loaded function ``name`` with the status check of fmpy's own wrapper (a status
    above warning raises ``FMICallException``); fmpy's wrapper where its table is absent."""
    raw = getattr(fmu, "_functions", {}).get(name)
    if raw is None:
        return getattr(fmu, name)

    def call(*args):
        status = raw(*args)
        if status > 1:
            raise FMICallException(function=name, status=status)
        return status
    return call


def _binary(fn, comp, vr, nvr: int, n: int, write: bool) -> Callable:
    ptrs = (ctypes.POINTER(ctypes.c_uint8) * n)()
    sizes = (ctypes.c_size_t * n)()
    if not write:
        def read() -> list:
            fn(comp, vr, nvr, sizes, ptrs, n)
            return [ctypes.string_at(p, s) if p else b"" for p, s in zip(ptrs, sizes)]
        return read
    keep: list = [None] * n

    def write_values(values, slots) -> None:
        for s, v in zip(slots, values):
            data = bytes(v)
            keep[s] = (ctypes.c_uint8 * max(1, len(data))).from_buffer_copy(data or b"\0")
            ptrs[s] = ctypes.cast(keep[s], ctypes.POINTER(ctypes.c_uint8))
            sizes[s] = len(data)
        fn(comp, vr, nvr, sizes, ptrs, n)
    return write_values
