"""Running a campaign: its unfinished runs on an executor, with incremental results, resume,
failure reports and progress.

The rows are assembled from the run files (:mod:`workbench.campaign.store`) sorted by run key,
so the tables are identical row for row whatever the executor
(:mod:`workbench.campaign.executors`) and the number of workers.
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from workbench.campaign.execute import build_plant
from workbench.campaign.executors import Executor, InProcessExecutor
from workbench.campaign.runs import CampaignRun
from workbench.campaign.spec import Campaign
from workbench.campaign.store import (
    RunOutcome,
    failure_row,
    failures_frame,
    finished_keys,
    tables,
    write_run,
)
from workbench.simulation.recording import save_frame

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class CampaignProgress:
    """Where a campaign stands, for a progress callback.

    Parameters
    ----------
    done : int
        Runs finished: computed, failed or found finished on disk.
    total : int
        Runs planned.
    failed : int
        Runs that failed so far.
    elapsed : float
        Seconds since the campaign started.
    remaining : float or None
        Estimated seconds left (from this campaign run's rate; None before the first run ends).
    last : str
        Key of the last finished run.
    """

    done: int
    total: int
    failed: int
    elapsed: float
    remaining: float | None
    last: str


Progress = Callable[[CampaignProgress], None]


@dataclass(frozen=True)
class CampaignResult:
    """A campaign's tables and what this invocation did.

    Parameters
    ----------
    summary : pandas.DataFrame
        Summary rows of every finished run, sorted by run key.
    coverage : pandas.DataFrame
        Coverage rows of every finished run, sorted by run key (empty unless asked).
    failures : pandas.DataFrame
        One row per failed run: its inputs and error.
    computed : tuple of str
        Keys of the runs computed now.
    skipped : tuple of str
        Keys of the runs found finished in ``out``.
    out : pathlib.Path
        The output folder.
    """

    summary: pd.DataFrame
    coverage: pd.DataFrame
    failures: pd.DataFrame
    computed: tuple[str, ...]
    skipped: tuple[str, ...]
    out: Path


def _plants(runs: Sequence[CampaignRun]) -> tuple[dict, dict]:
    """Build every distinct plant once: ``(plants, errors)``, keyed by :class:`PlantSpec`."""
    plants, errors = {}, {}
    for spec in dict.fromkeys(run.plant for run in runs):
        try:
            plants[spec] = build_plant(spec)
        except Exception as error:
            errors[spec] = f"{type(error).__name__}: {error}"
    return plants, errors


def run_campaign(
    campaign: Campaign | Sequence[CampaignRun],
    *,
    out: str | os.PathLike,
    executor: Executor | None = None,
    progress: Progress | None = None,
) -> CampaignResult:
    """Execute a campaign's unfinished runs, writing each run's rows as it finishes.

    Parameters
    ----------
    campaign : Campaign or sequence of CampaignRun
        The runs (duplicates are run once).
    out : path
        Output folder (module docstring); runs already finished there are not recomputed.
    executor : InProcessExecutor, ProcessExecutor or DaskExecutor, optional
        Default in-process.
    progress : callable, optional
        ``progress(CampaignProgress)`` at the start and after every run.

    Returns
    -------
    CampaignResult
        The tables, also written to ``out`` (``summary.csv``, ``coverage.csv``,
        ``failures.csv``).
    """
    runs = tuple(dict.fromkeys(campaign.runs if isinstance(campaign, Campaign) else campaign))
    out = Path(out)
    executor = executor or InProcessExecutor()
    finished = finished_keys(out)
    skipped = tuple(run.key for run in runs if run.key in finished)
    pending = [run for run in runs if run.key not in finished]
    started = time.perf_counter()
    computed, failures = [], []

    def report(last: str) -> None:
        if progress is None:
            return
        elapsed = time.perf_counter() - started
        ended = len(computed) + len(failures)
        left = len(pending) - ended
        remaining = elapsed / ended * left if ended else None
        done = len(skipped) + ended
        progress(CampaignProgress(done, len(runs), len(failures), elapsed, remaining, last))

    def record(outcome: RunOutcome) -> None:
        if outcome.rows is None:
            failures.append(failure_row(outcome))
            save_frame(failures_frame(failures), out / "failures.csv")
            logger.warning("run %s failed: %s", outcome.run.key, outcome.error)
        else:
            write_run(out, outcome)
            computed.append(outcome.run.key)
        report(outcome.run.key)

    report("")
    plants, plant_errors = _plants(pending)
    for run in pending:
        if run.plant in plant_errors:
            record(RunOutcome(run, None, plant_errors[run.plant]))
    buildable = [run for run in pending if run.plant in plants]
    for outcome in executor.outcomes(buildable, plants):
        record(outcome)
    summary, coverage = tables(out, runs)
    failure_table = failures_frame(failures)
    save_frame(summary, out / "summary.csv")
    if not coverage.empty:
        save_frame(coverage, out / "coverage.csv")
    save_frame(failure_table, out / "failures.csv")
    return CampaignResult(
        summary, coverage, failure_table.reset_index(drop=True), tuple(computed), skipped, out
    )
