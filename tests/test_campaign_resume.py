"""Campaign resume and failures: an interrupted campaign computes only its missing runs, and a
failing run is reported with its inputs while the others complete.

Reference for the tables: the same campaign run uninterrupted. Tolerance: none (exact equality;
the run files keep floats bit for bit).
"""

from __future__ import annotations

import pandas as pd
import pytest

from workbench.campaign import campaign_from_mapping, finished_keys, run_campaign, run_file

STUDY = {"duration": 1.0, "trajectories": ["T1"], "differentiations": ["D1"]}
FOUR_RUNS = {"study": STUDY, "campaign": {"uncertainties": ["U1", "U2"], "seeds": [0, 1]}}


class Interrupted(Exception):
    """Stands for the user's Ctrl-C (KeyboardInterrupt), raised from the progress callback."""


@pytest.fixture(scope="module")
def campaign():
    return campaign_from_mapping(FOUR_RUNS, source="<resume test>")


@pytest.fixture(scope="module")
def complete(campaign, tmp_path_factory):
    return run_campaign(campaign, out=tmp_path_factory.mktemp("complete"))


def interrupt_after(count: int):
    def progress(state):
        if state.done >= count:
            raise Interrupted

    return progress


def test_interrupted_campaign_keeps_finished_runs_and_resumes_the_rest(
    campaign, complete, tmp_path
):
    keys = [run.key for run in campaign.runs]
    with pytest.raises(Interrupted):
        run_campaign(campaign, out=tmp_path, progress=interrupt_after(2))
    assert finished_keys(tmp_path) == set(keys[:2])
    resumed = run_campaign(campaign, out=tmp_path)
    assert resumed.skipped == tuple(keys[:2])
    assert resumed.computed == tuple(keys[2:])
    pd.testing.assert_frame_equal(resumed.summary, complete.summary, check_exact=True)


def test_deleted_run_files_are_the_only_runs_recomputed(campaign, complete, tmp_path):
    run_campaign(campaign, out=tmp_path)
    lost = [campaign.runs[1].key, campaign.runs[3].key]
    for key in lost:
        run_file(tmp_path, key).unlink()
    resumed = run_campaign(campaign, out=tmp_path)
    assert sorted(resumed.computed) == sorted(lost)
    pd.testing.assert_frame_equal(resumed.summary, complete.summary, check_exact=True)


def test_a_longer_run_list_computes_only_the_new_runs(campaign, tmp_path):
    first = run_campaign(campaign.runs[:2], out=tmp_path)
    assert len(first.computed) == 2
    again = run_campaign(campaign, out=tmp_path)
    assert again.computed == tuple(run.key for run in campaign.runs[2:])
    assert len(again.summary) == 4 * 6


def test_a_missing_robot_file_fails_its_runs_and_the_others_complete(tmp_path):
    data = {"study": STUDY, "campaign": {"robots": ["tx40", str(tmp_path / "missing.toml")]}}
    campaign = campaign_from_mapping(data, source="<failure test>")
    result = run_campaign(campaign, out=tmp_path / "out")
    assert len(result.computed) == 2  # tx40 with U1 and U2
    assert len(result.failures) == 2
    assert set(result.failures["robot"]) == {str(tmp_path / "missing.toml")}
    assert all("missing.toml" in error for error in result.failures["error"])
    written = pd.read_csv(tmp_path / "out" / "failures.csv")
    assert list(written["run"]) == list(result.failures["run"])
    assert set(written.columns) >= {"trajectory", "uncertainty", "kappa", "seed", "error"}


def test_a_run_failing_inside_the_executor_is_reported_and_retried_on_resume(tmp_path):
    """An ``estimate`` file that does not exist fails when the run reads it, not at planning."""
    study = {**STUDY, "estimate": str(tmp_path / "no-estimate.json")}
    data = {"study": study, "campaign": {"uncertainties": ["U1", "estimate"]}}
    campaign = campaign_from_mapping(data, source="<failure test>")
    result = run_campaign(campaign, out=tmp_path / "out")
    assert list(result.failures["uncertainty"]) == ["estimate"]
    assert set(result.summary["uncertainty"]) == {"U1"}
    again = run_campaign(campaign, out=tmp_path / "out")
    assert again.computed == () and len(again.failures) == 1


def test_progress_counts_runs_and_estimates_the_time_left(campaign, tmp_path):
    states = []
    run_campaign(campaign.runs[:2], out=tmp_path, progress=states.append)
    assert [(s.done, s.total) for s in states] == [(0, 2), (1, 2), (2, 2)]
    assert states[0].remaining is None
    assert states[1].remaining > 0.0 and states[2].remaining == 0.0
    assert states[-1].last == campaign.runs[1].key
