"""Shared fixtures: the shipped FMUs built once per session into a temporary cache."""

import os

import pytest


@pytest.fixture(scope="session", autouse=True)
def _fmu_cache(tmp_path_factory):
    os.environ.setdefault("ORFTPC_COSIM_CACHE", str(tmp_path_factory.mktemp("fmu-cache")))


@pytest.fixture(scope="session")
def quarter_car_fmu(_fmu_cache):
    from fmu_models import cached_fmu

    return cached_fmu("QuarterCar")


@pytest.fixture(scope="session")
def linear_quarter_car_fmu(_fmu_cache):
    from fmu_models import cached_fmu

    return cached_fmu("LinearQuarterCar")


@pytest.fixture(scope="session")
def small_fmus(tmp_path_factory):
    """The small FMUs of :mod:`small_fmus`, built once: name -> path."""
    from pythonfmu.builder import FmuBuilder
    from small_fmus import FMI2, FMI3

    d = tmp_path_factory.mktemp("small-fmus")
    out = {}
    for name, source in FMI2.items():
        (d / f"{name}.py").write_text(source)
        out[name] = FmuBuilder.build_FMU(d / f"{name}.py", dest=d)
    try:
        from pythonfmu3.builder import FmuBuilder as Fmu3Builder
    except ImportError:
        return out
    for name, source in FMI3.items():
        (d / f"{name}.py").write_text(source)
        out[name] = Fmu3Builder.build_FMU(d / f"{name}.py", dest=d)
    return out
