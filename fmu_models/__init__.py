"""Sources of the FMUs the project ships, and the code that builds them.

Built FMUs are build outputs: :func:`cached_fmu` builds one on first use into a cache keyed by
the hash of its sources, and :func:`build_fmu` writes one to a folder of your choice.
"""

from fmu_models.build import FMU_SOURCES, build_fmu, cached_fmu

__all__ = ["FMU_SOURCES", "build_fmu", "cached_fmu"]
