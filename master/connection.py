"""Connections between component ports, declared by name (``"plant.x3" -> "fault.y_true[1]"``).
"""

from __future__ import annotations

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
    """One scalar connection from an output to an input."""

    source: Endpoint
    target: Endpoint

    def __str__(self) -> str:
        return f"{self.source} -> {self.target}"


def connect(source: str | list[str], target: str | list[str]) -> list[tuple[str, str]]:
    """Pair the two sides of a declared connection before they are resolved against ports.

    ``source`` and ``target`` are each one endpoint or a list of endpoints; lists must have the
    same length, and a single endpoint against a list fans out (``"road.w" -> [a, b]``).
    """
    srcs = source if isinstance(source, list) else [source]
    dsts = target if isinstance(target, list) else [target]
    if len(srcs) == 1 and len(dsts) > 1:
        srcs = srcs * len(dsts)
    if len(srcs) != len(dsts):
        raise ValueError(f"connection {source!r} -> {target!r} pairs {len(srcs)} sources with "
                         f"{len(dsts)} targets; expected the same number")
    return list(zip(srcs, dsts))
