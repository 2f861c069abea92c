"""Campaign executors: in-process, local processes and a Dask LocalCluster give the same rows.

Reference: the in-process executor on the same campaign. Tolerance: none (row-for-row, bit-for-bit
equality of the tables, ``check_exact=True``): every run is a pure function of its inputs and
seed, computed on one BLAS thread, and the rows are sorted by run key.
"""

from __future__ import annotations

import pandas as pd
import pytest

from workbench.campaign import campaign_from_file
from workbench.executors import DaskExecutor, InProcessExecutor, ProcessExecutor, run_campaign

SMALL = """
[study]
duration = 1.0
trajectories = ["T1"]
differentiations = ["D1"]
monte_carlo_draws = 20
[campaign]
uncertainties = ["U1", "U2"]
seeds = {start = 0, count = 2}
coverage = true
"""


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    path = tmp_path_factory.mktemp("campaign") / "campaign.toml"
    path.write_text(SMALL)
    return campaign_from_file(path)


@pytest.fixture(scope="module")
def reference(campaign, tmp_path_factory):
    return run_campaign(
        campaign, out=tmp_path_factory.mktemp("in-process"), executor=InProcessExecutor()
    )


def assert_same_tables(result, reference):
    """Row-for-row, exact equality of the summary and coverage tables."""
    pd.testing.assert_frame_equal(result.summary, reference.summary, check_exact=True)
    pd.testing.assert_frame_equal(result.coverage, reference.coverage, check_exact=True)


def test_in_process_campaign_has_every_run_and_axis(campaign, reference):
    assert len(campaign.runs) == 4
    assert reference.failures.empty
    assert len(reference.summary) == 4 * 6 and len(reference.coverage) == 4 * 6
    assert list(reference.summary["run"]) == sorted(reference.summary["run"])
    assert set(reference.summary["seed"]) == {0, 1}
    assert (reference.out / "summary.csv").exists() and (reference.out / "coverage.csv").exists()


def test_seeds_change_the_draw_and_nothing_else(reference):
    """Different seeds give different χ* draws (so different envelopes)."""
    summary = reference.summary
    by_seed = summary[summary["uncertainty"] == "U1"].groupby("seed")["env_p_max"].sum()
    assert by_seed[0] != by_seed[1]


def test_local_processes_give_the_same_rows(campaign, reference, tmp_path):
    result = run_campaign(campaign, out=tmp_path, executor=ProcessExecutor(workers=2))
    assert result.failures.empty
    assert_same_tables(result, reference)


def test_dask_local_cluster_gives_the_same_rows(campaign, reference, tmp_path):
    """Through a scheduler address, as on a real cluster (the FMU shipped as file contents)."""
    from dask.distributed import LocalCluster

    cluster = LocalCluster(
        processes=True, n_workers=2, threads_per_worker=1, dashboard_address=None
    )
    try:
        executor = DaskExecutor(scheduler=cluster.scheduler_address)
        result = run_campaign(campaign, out=tmp_path, executor=executor)
    finally:
        cluster.close()
    assert result.failures.empty
    assert_same_tables(result, reference)
