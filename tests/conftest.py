"""Shared fixtures: models built once per test session, one cache of compiled code per run."""

from __future__ import annotations

import os
from pathlib import Path

if "PYTEST_XDIST_WORKER" in os.environ:
    # One BLAS thread per worker (and per child process it starts): the workers already use
    # every core, and OpenBLAS threads spinning beside another worker slow both.
    # (The workbench's own threads are left as they are: they take their samples and analyses
    # as they come, so a worker left alone at the end of the run gets both cores.)
    for variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(variable, "1")

import pytest
from hypothesis import settings
from threadpoolctl import threadpool_limits

from identification import DynamicModel, load_robot

# Property tests draw the same examples on every run and machine (a failure is reproducible, a
# pass is not luck) and have no per-example deadline (the first example may compile a model).
settings.register_profile("workbench", derandomize=True, deadline=None, database=None)
settings.load_profile("workbench")

if "PYTEST_XDIST_WORKER" in os.environ:
    _one_blas_thread = threadpool_limits(limits=1)  # the libraries loaded before this file


@pytest.fixture(scope="session", autouse=True)
def compiled_cache(tmp_path_factory):
    """One cache of compiled libraries and FMUs for the whole test run, out of the user's cache.

    With pytest-xdist (``-n``) every worker is a session of its own: they share the run's
    temporary root, and the cache's lock (:func:`identification.toolchain.cached_build`) lets
    one of them build each library while the others wait. A set ``IMPACT_WORKBENCH_CACHE`` is
    kept (a warm cache across runs).
    """
    if "IMPACT_WORKBENCH_CACHE" not in os.environ:
        root = tmp_path_factory.getbasetemp()
        if "PYTEST_XDIST_WORKER" in os.environ:
            root = root.parent
        os.environ["IMPACT_WORKBENCH_CACHE"] = str(root / "compiled")
    return Path(os.environ["IMPACT_WORKBENCH_CACHE"])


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
