"""Connections between component ports, declared by name (``"plant.x3" -> "fault.y_true[1]"``),
each with what it does to the value on its way (:mod:`master.transform`; nothing by default).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True)
class Endpoint:
    """``component.variable``; the component name is everything before the first dot."""

    component: str
    variable: str

    @classmethod
    def parse(cls, text: str) -> Endpoint:
        """Parse ``"component.variable"``; raises ValueError naming the text when malformed."""
        head, dot, tail = str(text).partition(".")
        if not dot or not head or not tail:
            raise ValueError(f"connection endpoint {text!r} is malformed; expected "
                             "'component.variable'")
        return cls(head, tail)

    def __str__(self) -> str:
        return f"{self.component}.{self.variable}"


@dataclass(frozen=True)
class Connection:
    """One scalar connection from an output to an input; ``transform`` maps the output's
    value to the input's (a unit conversion, a transformation, or both; ``None``: the value
    itself)."""

    source: Endpoint
    target: Endpoint
    transform: Callable | None = None

    def __str__(self) -> str:
        return f"{self.source} -> {self.target}"

