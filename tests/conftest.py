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
