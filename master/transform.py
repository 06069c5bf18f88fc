"""What a connection does to a value on its way (SSP 1.0, ``SystemStructureCommon``): the four
transformations and the conversion between the connectors' units.

- :class:`Linear`: ``target = factor * source + offset`` (``ssc:LinearTransformation``,
  real connections);
- :class:`Mapping`: a table of source values to target values
  (``ssc:BooleanMappingTransformation``, ``ssc:IntegerMappingTransformation``; an
  ``ssc:EnumerationMappingTransformation`` maps item names, and becomes the table of their
  values once both variables' enumerations are known, :meth:`Mapping.of_names`);
- :class:`Unit` and :func:`conversion`: a unit as a factor and an offset over the SI base
  units (``ssc:Unit``, FMI ``UnitDefinitions``), ``SI = factor * value + offset``; between two
  units of the same base unit the conversion is linear.

SSP applies the unit conversion first and the transformation to the converted value
(``LinearTransformation``'s documentation in the schema; :mod:`master.ssp` composes them). SSP
1.0 does not say what a mapping does with a value its table lacks; here it fails the run,
naming the connection and the value, rather than passing a value of the wrong meaning on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from master.errors import ConfigurationError

#: The SI base units of ``ssc:BaseUnit`` and FMI's ``BaseUnit``, in their order.
BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


class UnmappedValueError(ValueError):
    """A value that a mapping's table has no entry for (the message is the value)."""


@dataclass(frozen=True)
class Linear:
    """``target = factor * source + offset`` on a real connection.

    Attributes
    ----------
    factor, offset : float
        Finite; ``factor`` not zero.
    """

    factor: float = 1.0
    offset: float = 0.0
    #: The connections it applies to: the carried kinds of both ends.
    kinds = ("real",)

    def __post_init__(self):
        if not (math.isfinite(self.factor) and math.isfinite(self.offset)) \
                or self.factor == 0:
            raise ConfigurationError(f"a linear transformation needs a finite factor other "
                                     f"than 0 and a finite offset; got factor {self.factor!r}, "
                                     f"offset {self.offset!r}")

    def __call__(self, value: float) -> float:
        """The transformed value."""
        return self.factor * value + self.offset

    def then(self, after: Linear) -> Linear:
        """This transformation followed by ``after``: ``after(self(v))``.

        Parameters
        ----------
        after : Linear
            The transformation applied second.
        """
        return Linear(after.factor * self.factor, after.factor * self.offset + after.offset)


@dataclass(frozen=True)
class Mapping:
    """A table of source values to target values on a boolean or integer connection.

    Attributes
    ----------
    kind : {"boolean", "integer"}
        The carried kind of both ends.
    table : dict
        Source value -> target value; a source value appears once.
    """

    kind: str
    table: dict = field(default_factory=dict)

    @property
    def kinds(self) -> tuple[str]:
        """The connections it applies to: the carried kinds of both ends."""
        return (self.kind,)

    def __call__(self, value):
        """The mapped value.

        Raises
        ------
        UnmappedValueError
            For a value the table has no entry for.
        """
        try:
            return self.table[value]
        except (KeyError, TypeError):
            raise UnmappedValueError(f"{value!r} has no entry in the mapping (its sources: "
                                f"{', '.join(map(repr, self.table))})") from None

    @classmethod
    def of_names(cls, names: dict[str, str], source_items: tuple, target_items: tuple,
                 where: str) -> Mapping:
        """The integer table of an enumeration mapping by item names, ``names`` (source
        name -> target name), given the items ``(name, value)`` of both enumerations.

        Parameters
        ----------
        names : dict
            Source item name -> target item name.
        source_items, target_items : tuple of (str, int)
            The enumerations' items.
        where : str
            The connection, for messages.

        Raises
        ------
        ConfigurationError
            Naming every item name that is not an item of its enumeration.
        """
        src, dst = dict(source_items), dict(target_items)
        problems = [f"{where}: enumeration mapping source {n!r} is not an item of the output's "
                    f"enumeration ({', '.join(src) or 'none'})" for n in names if n not in src]
        problems += [f"{where}: enumeration mapping target {n!r} is not an item of the input's "
                     f"enumeration ({', '.join(dst) or 'none'})" for n in names.values()
                     if n not in dst]
        if problems:
            raise ConfigurationError(problems)
        return cls("integer", {src[s]: dst[t] for s, t in names.items()})


@dataclass(frozen=True)
class NamedMapping:
    """An enumeration mapping by item names (``ssc:EnumerationMappingTransformation``), which
    becomes a :class:`Mapping` of values once the connection's variables are known.

    Attributes
    ----------
    names : dict
        Source item name -> target item name.
    """

    names: dict
    #: The connections it applies to (an enumeration is carried as an integer).
    kinds = ("integer",)

    def resolved(self, source, output: str, target, input_: str, where: str) -> Mapping:
        """The :class:`Mapping` of values between ``source.output`` and ``target.input_``,
        components whose ``elements`` give their variables' enumeration items.

        Parameters
        ----------
        source, target : Component
            The components.
        output, input_ : str
            Their variables.
        where : str
            The connection, for messages.

        Raises
        ------
        ConfigurationError
            When either variable is not an enumeration, or a name is not one of its items.
        """
        items = [getattr(getattr(c, "elements", {}).get(v), "items", ())
                 for c, v in ((source, output), (target, input_))]
        if not all(items):
            raise ConfigurationError(f"{where}: an enumeration mapping needs enumeration "
                                     "variables at both ends")
        return Mapping.of_names(self.names, items[0], items[1], where)


@dataclass(frozen=True)
class Unit:
    """A unit over the SI base units: ``SI = factor * value + offset``.

    Attributes
    ----------
    name : str
        Its name (``"km/h"``).
    exponents : tuple of int
        Exponents of :data:`BASE_UNITS`.
    factor, offset : float
        To the base unit.
    """

    name: str
    exponents: tuple
    factor: float = 1.0
    offset: float = 0.0

    @classmethod
    def of(cls, name: str, base) -> Unit:
        """The unit of an ``ssc:BaseUnit`` or an FMI ``BaseUnit`` (attributes named after the
        base units, ``factor``, ``offset``, as fmpy reads both).

        Parameters
        ----------
        name : str
            The unit's name.
        base : object
            Its base unit.
        """
        return cls(name, tuple(int(getattr(base, b, 0) or 0) for b in BASE_UNITS),
                   float(getattr(base, "factor", 1.0)), float(getattr(base, "offset", 0.0)))

    def __str__(self) -> str:
        si = "*".join(f"{b}^{e}" if e != 1 else b for b, e in zip(BASE_UNITS, self.exponents)
                      if e) or "1"
        return f"{self.name!r} ({si})"


def conversion(source: Unit, target: Unit, where: str) -> Linear:
    """The linear map from values in ``source`` to values in ``target``:
    ``t = (f_s v + o_s - o_t) / f_t``.

    Parameters
    ----------
    source, target : Unit
        The output's and the input's unit.
    where : str
        The connection, for the message.

    Raises
    ------
    ConfigurationError
        When the units have different base units (naming both).
    """
    if source.exponents != target.exponents:
        raise ConfigurationError(f"{where}: unit {source} cannot be converted to {target}; "
                                 "expected units of the same base unit")
    return Linear(source.factor / target.factor, (source.offset - target.offset) / target.factor)


#: The transformations of a system file's ``[[connections]]`` ``transformation`` table, by
#: ``kind``, with the SSP element each is written as.
KINDS = {"linear": "LinearTransformation", "boolean": "BooleanMappingTransformation",
         "integer": "IntegerMappingTransformation",
         "enumeration": "EnumerationMappingTransformation"}


def from_table(spec, where: str):
    """The transformation of a system file's table: ``{kind = "linear", factor = F, offset =
    O}``, or ``{kind = "boolean" | "integer" | "enumeration", map = [[source, target], ...]}``
    (enumeration items by name).

    Parameters
    ----------
    spec : dict
        The table.
    where : str
        Where it is, for messages.

    Raises
    ------
    ConfigurationError
        Naming the key that is wrong, what was expected and what was given.
    """
    if not isinstance(spec, dict) or spec.get("kind") not in KINDS:
        got = spec.get("kind") if isinstance(spec, dict) else spec
        raise ConfigurationError(f"{where}: kind = {got!r}; expected one of {list(KINDS)}")
    kind = spec["kind"]
    allowed = {"kind", "factor", "offset"} if kind == "linear" else {"kind", "map"}
    unknown = sorted(set(spec) - allowed)
    if unknown:
        raise ConfigurationError(f"{where}: unknown key {unknown[0]!r} for kind {kind!r}; "
                                 f"expected {sorted(allowed - {'kind'})}")
    if kind == "linear":
        values = {k: spec.get(k, d) for k, d in (("factor", 1.0), ("offset", 0.0))}
        for k, v in values.items():
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise ConfigurationError(f"{where}: {k} = {v!r}; expected a number")
        return Linear(float(values["factor"]), float(values["offset"]))
    want = {"boolean": bool, "integer": int, "enumeration": str}[kind]
    pairs = spec.get("map")
    if not isinstance(pairs, list) or not pairs or not all(
            isinstance(p, list) and len(p) == 2 and all(
                isinstance(v, want) and (want is bool or not isinstance(v, bool)) for v in p)
            for p in pairs):
        raise ConfigurationError(f"{where}: map = {pairs!r}; expected a non-empty list of "
                                 f"[source, target] pairs of {want.__name__} values")
    sources = [s for s, _ in pairs]
    repeated = sorted({repr(s) for s in sources if sources.count(s) > 1})
    if repeated:
        raise ConfigurationError(f"{where}: map has the source {repeated[0]} twice; expected "
                                 "each source once")
    table = dict(map(tuple, pairs))
    return NamedMapping(table) if kind == "enumeration" else Mapping(kind, table)
