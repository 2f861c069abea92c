"""Shared fixtures: models are built once per test session; compiled code goes to a temp cache."""

from __future__ import annotations

import os

import pytest
from hypothesis import settings

from identification import DynamicModel, load_robot

# Property tests draw the same examples on every run and machine (a failure is reproducible, a
# pass is not luck) and have no per-example deadline (the first example may compile a model).
settings.register_profile("workbench", derandomize=True, deadline=None, database=None)
settings.load_profile("workbench")


@pytest.fixture(scope="session", autouse=True)
def compiled_cache(tmp_path_factory):
    """Keep compiled libraries of the test run out of the user's cache (unless one is set)."""
    if "IMPACT_WORKBENCH_CACHE" not in os.environ:
        os.environ["IMPACT_WORKBENCH_CACHE"] = str(tmp_path_factory.mktemp("compiled"))
    return os.environ["IMPACT_WORKBENCH_CACHE"]


@pytest.fixture(scope="session")
def tx40_model(compiled_cache):
    """The rigid model of the catalog TX40."""
    return DynamicModel(load_robot("tx40"))


@pytest.fixture(scope="session")
def puma_model(compiled_cache):
    """The rigid model of the catalog Puma 560."""
    return DynamicModel(load_robot("puma560"))


@pytest.fixture(scope="session")
def elastic_model(compiled_cache):
    """The elastic-joint model of the catalog TX40 with harmonic-drive-like stiffnesses."""
    return DynamicModel(load_robot("tx40-elastic"), elastic=True)
