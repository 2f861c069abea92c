"""Campaign executors: in-process, local processes and a Dask LocalCluster give the same rows.

Reference: the in-process executor on the same campaign. Tolerance: none (row-for-row, bit-for-bit
equality of the tables, ``check_exact=True``): every run is a pure function of its inputs and
seed, computed on one BLAS thread, and the rows are sorted by run key.
"""

from __future__ import annotations

import pandas as pd
import pytest

from workbench.campaign import campaign_from_file, run_campaign
from workbench.campaign.executors import DaskExecutor, InProcessExecutor, ProcessExecutor
from workbench.study.config import CollisionScenario

# one pytest-xdist worker runs this module: its module fixtures are costly to build twice
pytestmark = pytest.mark.xdist_group("test_campaign_executors")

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
observer_gains = [30.0]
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
    assert len(reference.summary) == 4 * 2 * 6 and len(reference.coverage) == 4 * 2 * 6
    assert set(reference.summary["detector"]) == {"direct-D1", "observer-K30"}
    assert set(reference.coverage["detector"]) == {"direct-D1", "observer-K30"}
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


@pytest.mark.slow  # an end-to-end study (or cluster) of its own: 11–14 s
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


def test_campaign_rows_are_the_study_rows(reference):
    """The campaign's seed-0 runs against run_study with the same inputs (T1, U1 and U2, D1,
    1 s, the observer at K_O = 30): the same summary and coverage numbers for both detectors,
    to the last bit (both compute on one BLAS thread)."""
    from workbench.study.config import StudyConfig
    from workbench.study.run import run_study

    config = StudyConfig(
        trajectories=("T1",), uncertainties=("U1", "U2"), differentiations=("D1",),
        duration=1.0, monte_carlo_draws=20, observer_gains=(30.0,), observer_speeds=(),
        observer_kappas=(),
        collision=CollisionScenario(first=0.3, spacing=0.1, duration=0.05),
    )  # fmt: skip
    study = run_study(config)
    keys = ["detector", "uncertainty", "axis"]
    for table, numbers in (
        ("summary", ["env_p_max", "env_d_max", "dtau_p_max", "dtau_d_max", "eps_max"]),
        ("coverage", ["outside_p_rate", "outside_p_rate_true_states", "outside_d_rate"]),
    ):
        ours = getattr(reference, table)
        ours = ours[ours["seed"] == 0].sort_values(keys)[keys + numbers].reset_index(drop=True)
        theirs = getattr(study, table).sort_values(keys)[keys + numbers].reset_index(drop=True)
        pd.testing.assert_frame_equal(ours, theirs, check_exact=True)
