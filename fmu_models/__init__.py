"""Sources of the FMUs the project ships, and the code that builds them.

Built FMUs are build outputs: :func:`cached_fmu` builds one on first use into a cache keyed by
the hash of its sources, and :func:`build_fmu` writes one to a folder of your choice.

Names are imported on first use (the model tables without pythonfmu).
"""

from __future__ import annotations

from master.lazy import lazy_exports

#: Public name -> the module that defines it (imported on first use, PEP 562).
_WHERE = {
    "FMU_SOURCES": "fmu_models.build",
    "build_fmu": "fmu_models.build",
    "cached_fmu": "fmu_models.build",
}

__all__ = sorted(_WHERE)
__getattr__, __dir__ = lazy_exports(__name__, _WHERE)
