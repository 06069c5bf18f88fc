"""Typed get/set callables over fmpy's ctypes bindings of the FMI accessors.

fmpy's ``getReal(vrs)`` builds its ctypes arrays on every call. In a co-simulation loop the same
value references are read at every communication point, so the arrays and every other
argument are built once here, as ctypes instances, and the function of the library fmpy
loaded is called with them (:func:`bound`); its status is checked as fmpy's wrapper does,
raising fmpy's ``FMICallException``.
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable

from fmpy.fmi1 import FMICallException

from master.errors import StepError
from master.fmu.variables import INT_RANGES

#: ctypes element type per accessor suffix (FMI 2 Integer and Boolean are C ints; FMI 3 and
#: FMI 1.0 Booleans are one byte, :func:`accessor` reads them as C bool).
CTYPES = {"Real": ctypes.c_double, "Integer": ctypes.c_int, "Boolean": ctypes.c_int,
          "String": ctypes.c_char_p, "Float64": ctypes.c_double, "Float32": ctypes.c_float,
          "Int8": ctypes.c_int8, "UInt8": ctypes.c_uint8, "Int16": ctypes.c_int16,
          "UInt16": ctypes.c_uint16, "Int32": ctypes.c_int32, "UInt32": ctypes.c_uint32,
          "Int64": ctypes.c_int64, "UInt64": ctypes.c_uint64, "Clock": ctypes.c_bool}


def accessor(fmu, prefix: str, suffix: str, vrs: list[int], n: int, *, write: bool = False,
             n_values: bool = False, label: str = "", symbol: str | None = None) -> Callable:
    """A reader ``read() -> list`` or a writer ``write(values, slots)`` for one accessor.

    Parameters
    ----------
    fmu : fmpy FMU object
        Instantiated; its ``<prefix>Get<suffix>`` / ``Set`` functions are called.
    prefix : str
        ``"fmi1"``, ``"fmi2"`` or ``"fmi3"``.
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
    symbol : str, optional
        The prefix of the library's function names where it is not ``prefix`` (FMI 1.0's
        ``<modelIdentifier>_fmi``).
    """
    vr = (ctypes.c_uint * len(vrs))(*vrs)
    nvr = ctypes.c_size_t(len(vrs))
    comp = ctypes.c_void_p(fmu.component)
    name = f"{symbol or prefix}{'Set' if write else 'Get'}{suffix}"
    extra = (ctypes.c_size_t(n),) if n_values else ()
    if suffix == "Binary":
        return _binary(fmu, name, (comp, vr, nvr), n, write=write)
    # FMI 3 and FMI 1.0 Booleans are one byte (C bool, char); FMI 2's a C int
    ctype = ctypes.c_bool if suffix == "Boolean" and prefix != "fmi2" else CTYPES[suffix]
    buf = (ctype * n)()
    call = bound(fmu, name, comp, vr, nvr, buf, *extra)
    if not write:
        if ctype is ctypes.c_char_p:
            def read_strings() -> list:
                call()
                return [b.decode("utf-8", "replace") if b is not None else "" for b in buf]
            return read_strings
        if suffix in ("Boolean", "Clock"):
            def read_booleans() -> list:
                call()
                return [bool(b) for b in buf]
            return read_booleans

        def read() -> list:
            call()
            return buf[:]
        return read
    lo, hi = INT_RANGES.get(suffix, (None, None))
    if ctype is ctypes.c_char_p:
        keep: list[bytes] = []

        def write_strings(values, slots) -> None:
            keep[:] = [str(v).encode("utf-8") for v in values]
            for s, b in zip(slots, keep):
                buf[s] = b
            call()
        return write_strings
    if lo is not None:
        def write_integers(values, slots) -> None:
            for s, v in zip(slots, values):
                if not lo <= v <= hi:
                    raise StepError(f"{label}: value {v} is outside the range of {suffix} "
                                    f"[{lo}, {hi}]", label, float("nan"))
                buf[s] = v
            call()
        return write_integers

    def write_values(values, slots) -> None:
        for s, v in zip(slots, values):
            buf[s] = v
        call()
    return write_values


def bound(fmu, name: str, *args) -> Callable[[], int]:
    """``call()``: FMI function ``name`` of ``fmu``'s library applied to ``args`` (ctypes
    instances of the exact parameter types, built once), with the status check of fmpy's
    wrapper (a status above warning raises ``FMICallException``).

    The function is taken from the library fmpy loaded, without fmpy's argument types: the
    arguments are already of those types, and ctypes' per-call conversion of them was most
    of the cost of a call. Where the library handle is not there, fmpy's wrapper is used.
    """
    library = getattr(fmu, "dll", None)
    if library is None:
        wrapped = getattr(fmu, name)
        return lambda: wrapped(*args)
    raw = library[name]  # a fresh function object: fmpy's own keeps its argtypes
    raw.restype = ctypes.c_int

    def call() -> int:
        status = raw(*args)
        if status > 1:
            raise FMICallException(function=name, status=status)
        return status
    return call


def _binary(fmu, name: str, refs: tuple, n: int, *, write: bool = False) -> Callable:
    comp, vr, nvr = refs
    ptrs = (ctypes.POINTER(ctypes.c_uint8) * n)()
    sizes = (ctypes.c_size_t * n)()
    call = bound(fmu, name, comp, vr, nvr, sizes, ptrs, ctypes.c_size_t(n))
    if not write:
        def read() -> list:
            call()
            return [ctypes.string_at(p, s) if p else b"" for p, s in zip(ptrs, sizes)]
        return read
    keep: list = [None] * n

    def write_values(values, slots) -> None:
        for s, v in zip(slots, values):
            data = bytes(v)
            keep[s] = (ctypes.c_uint8 * max(1, len(data))).from_buffer_copy(data or b"\0")
            ptrs[s] = ctypes.cast(keep[s], ctypes.POINTER(ctypes.c_uint8))
            sizes[s] = len(data)
        call()
    return write_values
