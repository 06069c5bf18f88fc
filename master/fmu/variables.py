"""An FMU's variables as ports, with their aliases, and the plans that read or write them.

Tools export aliases: several names that share one value reference (FMI 2: one value
reference per base type; FMI 3: ``<Alias>`` elements, which fmpy lists as extra variables).
A :class:`Plan` reads or writes a set of names with one call per accessor type in which each
value reference appears once, its ``nValues`` the sum of the variables' sizes, and gives every
name its value, aliases included.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from master.component import Port
from master.errors import ConfigurationError

#: Integer ranges of the FMI 3 integer types (FMI 2 Integer is 32 bit).
INT_RANGES = {"Int8": (-2**7, 2**7 - 1), "UInt8": (0, 2**8 - 1), "Int16": (-2**15, 2**15 - 1),
              "UInt16": (0, 2**16 - 1), "Int32": (-2**31, 2**31 - 1), "UInt32": (0, 2**32 - 1),
              "Int64": (-2**63, 2**63 - 1), "UInt64": (0, 2**64 - 1),
              "Integer": (-2**31, 2**31 - 1)}

#: FMI type name -> (carried kind, accessor suffix, integer range name), for both versions.
TYPES = {"Real": ("real", "Real", None), "Float64": ("real", "Float64", None),
         "Float32": ("real", "Float32", None), "Integer": ("integer", "Integer", "Integer"),
         "Boolean": ("boolean", "Boolean", None), "String": ("string", "String", None),
         "Binary": ("binary", "Binary", None), "Clock": ("clock", "Clock", None),
         **{t: ("integer", t, t) for t in INT_RANGES if t != "Integer"}}


@dataclass(frozen=True)
class Element:
    """One scalar element of an FMU variable.

    Attributes
    ----------
    port : Port
        Name, carried kind, unit, start.
    suffix : str
        Accessor suffix (``"Real"``, ``"Float32"``, ``"Int64"``, ...).
    vr : int
        Value reference of its variable.
    index : int
        Position inside an array variable (0 for a scalar).
    size : int
        Number of elements of its variable.
    causality, variability : str
        As declared.
    items : tuple of (str, int)
        An Enumeration's items (name, value); empty for other types.
    """

    port: Port
    suffix: str
    vr: int
    index: int
    size: int
    causality: str
    variability: str
    items: tuple = ()

    @property
    def key(self) -> tuple[str, int, int]:
        """What aliases share: ``(suffix, value reference, index)``."""
        return self.suffix, self.vr, self.index


def variable_size(variable) -> int | None:
    """Elements of an FMI 3 array variable (``None`` for a scalar)."""
    dims = getattr(variable, "dimensions", None) or []
    if not dims:
        return None
    sizes = [int(d.start) if d.start is not None else int(d.variable.start) for d in dims]
    return math.prod(sizes)


def elements_of(md, enumeration_suffix: str) -> dict[str, Element]:
    """Every element of ``md``'s variables by port name (``name`` or ``name[i]``, 1-based)."""
    out: dict[str, Element] = {}
    for v in md.modelVariables:
        if v.type == "Enumeration":
            kind, suffix = "integer", enumeration_suffix
        else:
            kind, suffix, _ = TYPES.get(v.type, (v.type.lower(), v.type, None))
        size = variable_size(v)
        names = [v.name] if size is None else [f"{v.name}[{i + 1}]" for i in range(size)]
        declared = getattr(v, "declaredType", None)
        items = tuple((it.name, int(it.value)) for it in getattr(declared, "items", None) or [])
        for i, name in enumerate(names):
            port = Port(name, kind, getattr(v, "unit", None) or "", has_start=v.start is not None,
                        unsigned=suffix == "UInt64")
            out[name] = Element(port, suffix, v.valueReference, i, size or 1, v.causality or "",
                                v.variability or "", items)
    return out


@dataclass
class Plan:
    """How to read or write ``names``: per accessor, the unique value references, ``nValues``,
    and where each name's value sits in the flat value list.

    Attributes
    ----------
    groups : list of (suffix, vrs, n_values, slots)
        ``slots[i]`` is the position in the accessor's flat values of ``names_of_group[i]``.
    members : list of list of str
        Names of each group, in slot order.
    """

    groups: list[tuple[str, list[int], int, list[int]]]
    members: list[list[str]]


def make_plan(elements: dict[str, Element], names: list[str], whole: bool = False) -> Plan:
    """Plan for ``names``; with ``whole``, every array variable must be named completely
    (a write sets whole arrays)."""
    by_suffix: dict[str, dict[int, int]] = {}
    member: dict[str, list[str]] = {}
    for n in names:
        el = elements[n]
        by_suffix.setdefault(el.suffix, {}).setdefault(el.vr, el.size)
        member.setdefault(el.suffix, []).append(n)
    groups, members = [], []
    for suffix, sizes in by_suffix.items():
        offset, start = 0, {}
        for vr, size in sizes.items():
            start[vr] = offset
            offset += size
        slots = [start[elements[n].vr] + elements[n].index for n in member[suffix]]
        if whole:
            for vr, size in sizes.items():
                have = {elements[n].index for n in member[suffix] if elements[n].vr == vr}
                if len(have) != size:
                    raise ConfigurationError(
                        f"array variable with value reference {vr} must be set whole "
                        f"({size} elements), got {len(have)}")
        groups.append((suffix, list(sizes), offset, slots))
        members.append(member[suffix])
    return Plan(groups, members)


def alias_conflicts(elements: dict[str, Element], names, what: str, label: str) -> list[str]:
    """Problems for ``names`` that set one variable twice through its aliases."""
    seen: dict[tuple, str] = {}
    problems = []
    for n in names:
        key = elements[n].key
        if key in seen:
            problems.append(f"{what} {seen[key]!r} and {n!r} of {label} are aliases of one "
                            f"variable (value reference {key[1]}); give only one")
        else:
            seen[key] = n
    return problems


def check_value(element: Element, value, label: str) -> tuple[object, str | None]:
    """``value`` converted for ``element``'s type, or a problem naming what was expected.

    Types are not coerced: a Real takes an int or a float, not NaN (no model computes with
    it; ``inf`` is kept, a bound such as an unlimited actuator), an integer an int in its
    range (an Enumeration also one of its item names), a Boolean ``true``/``false``, a String
    a string without NUL (C strings end there), a Binary a hex string or bytes.
    """
    name, kind = element.port.name, element.port.type
    given = f"{type(value).__name__} {value!r}"

    def bad(expected: str):
        return None, f"{label}: variable {name!r} expects {expected}; got {given}"

    if kind == "real":
        if isinstance(value, bool) or not isinstance(value, int | float):
            return bad(f"a number ({element.suffix})")
        if value != value:
            return bad(f"a number, not NaN ({element.suffix})")
        return float(value), None
    if kind == "integer" and element.items and isinstance(value, str):
        names = dict(element.items)
        if value in names:
            return names[value], None
        return bad(f"one of the items {sorted(names)} or an integer")
    if kind == "integer":
        lo, hi = INT_RANGES.get(element.suffix, INT_RANGES["Int64"])
        if isinstance(value, bool) or not isinstance(value, int):
            return bad(f"an integer ({element.suffix})")
        if not lo <= value <= hi:
            return bad(f"an integer in [{lo}, {hi}] ({element.suffix})")
        return int(value), None
    if kind == "boolean":
        if not isinstance(value, bool):
            return bad("true or false (Boolean)")
        return value, None
    if kind == "string":
        if not isinstance(value, str):
            return bad("a string (String)")
        if "\0" in value:
            return bad("a string without NUL characters (String)")
        return value, None
    if kind == "binary":
        if isinstance(value, bytes):
            return value, None
        if isinstance(value, str):
            try:
                return bytes.fromhex(value), None
            except ValueError:
                pass
        return bad("a hex string (Binary)")
    return bad(f"nothing: its type {kind} cannot be set")
