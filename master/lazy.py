"""Names a package exports, imported on first use (PEP 562): the one helper every package of
the distribution uses, so that importing a package costs nothing until a name is used (an
FMU that loads a pickled slave imports only what that slave needs)."""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable


def lazy_exports(package: str, where: dict[str, str]) -> tuple[Callable, Callable]:
    """Module-level ``__getattr__`` and ``__dir__`` for ``package``: a name of ``where`` is
    imported from its module on first use and then kept in the package's namespace.

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    where : dict
        Public name -> the module that defines it.
    """
    namespace = vars(sys.modules[package])

    def attribute(name: str):
        if name in where:
            value = getattr(importlib.import_module(where[name]), name)
            namespace[name] = value
            return value
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def listing() -> list[str]:
        return sorted(set(namespace) | set(where))

    return attribute, listing
