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

from filters.errors import ConfigError
from workbench.campaign.execute import build_plant
from workbench.campaign.executors import Executor, InProcessExecutor
from workbench.campaign.runs import CampaignRun
from workbench.campaign.spec import Campaign
from workbench.campaign.store import (
    RunOutcome,
    failure_row,
    failures_frame,
    finished_keys,
    read_manifest,
    set_aside_corrupt,
    spec_digest,
    tables,
    write_manifest,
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
    set_aside : tuple of tuple
        (new path, reason) of the run files found corrupt and renamed ``*.json.corrupt``
        (their runs recomputed).
    """

    summary: pd.DataFrame
    coverage: pd.DataFrame
    failures: pd.DataFrame
    computed: tuple[str, ...]
    skipped: tuple[str, ...]
    out: Path
    set_aside: tuple[tuple[str, str], ...] = ()


def _plants(runs: Sequence[CampaignRun]) -> tuple[dict, dict]:
    """Build every distinct plant once: ``(plants, errors)``, keyed by :class:`PlantSpec`."""
    plants, errors = {}, {}
    for spec in dict.fromkeys(run.plant for run in runs):
        try:
            plants[spec] = build_plant(spec)
        except Exception as error:
            errors[spec] = f"{type(error).__name__}: {error}"
    return plants, errors


def check_folder_campaign(
    out: Path, keys: Sequence[str], source: str, *, resume: bool = False
) -> None:
    """Refuse an output folder holding another campaign's runs, unless asked to resume in it.

    The folder's campaign is the manifest's run keys (:func:`store.read_manifest`), or for a
    folder without a manifest its run files' keys. It is this campaign's when all its keys are
    this campaign's (the same campaign, or one with fewer runs that this one extends).

    Parameters
    ----------
    out : pathlib.Path
        The output folder.
    keys : sequence of str
        This campaign's run keys.
    source : str
        This campaign's file, for the message.
    resume : bool
        Continue in a folder of another campaign: the runs both share are kept.

    Raises
    ------
    ConfigError
        Naming the folder, the other campaign's digest and source, and the ``--resume`` flag.
    """
    manifest = read_manifest(out)
    theirs = set(manifest["keys"]) if manifest is not None else finished_keys(out)
    foreign = theirs - set(keys)
    if not foreign or resume:
        return
    other = (
        f"spec {manifest.get('digest')} from {manifest.get('source')}"
        if manifest is not None
        else "run files without a campaign.json"
    )
    raise ConfigError(
        f"--out {out} holds another campaign's runs ({other}; {len(foreign)} of its "
        f"{len(theirs)} runs are not runs of {source}, spec {spec_digest(keys)}): give another "
        "--out, or pass --resume to continue in this folder (the runs both share are kept)"
    )


def run_campaign(
    campaign: Campaign | Sequence[CampaignRun],
    *,
    out: str | os.PathLike,
    executor: Executor | None = None,
    progress: Progress | None = None,
    resume: bool = False,
) -> CampaignResult:
    """Execute a campaign's unfinished runs, writing each run's rows as it finishes.

    The folder's manifest (``campaign.json``) says ``"running"`` while the runs execute, then
    ``"complete"``, ``"failed"`` (with the failed runs' keys) or, when the campaign stopped on
    an error or an interrupt, ``"interrupted"`` with the error; the finished runs are kept in
    every case. Run files found corrupt are set aside (``*.json.corrupt``) and recomputed.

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
    resume : bool
        Continue in a folder that holds another campaign's runs (:func:`check_folder_campaign`).

    Returns
    -------
    CampaignResult
        The tables, also written to ``out`` (``summary.csv``, ``coverage.csv``,
        ``failures.csv``).

    Raises
    ------
    ConfigError
        When ``out`` holds another campaign's runs (and ``resume`` is false); when the executor
        cannot start (an unreachable Dask scheduler).
    """
    runs = tuple(dict.fromkeys(campaign.runs if isinstance(campaign, Campaign) else campaign))
    source = campaign.source if isinstance(campaign, Campaign) else "the given runs"
    out = Path(out)
    keys = [run.key for run in runs]
    check_folder_campaign(out, keys, source, resume=resume)
    set_aside = set_aside_corrupt(out)
    for path, problem in set_aside:
        logger.info("run file %s set aside (%s); its run is recomputed", path, problem)
    write_manifest(out, keys, source, state="running")
    state = _State(out, runs, executor or InProcessExecutor(), progress)
    try:
        state.execute()
    except BaseException as error:
        try:
            state.close(f"{type(error).__name__}: {error}", source)
        except Exception:  # the error that stopped the campaign is the one to raise
            logger.exception("the tables of the finished runs could not be written")
        raise
    return state.close("", source, set_aside=tuple((str(p), why) for p, why in set_aside))


class _State:
    """One invocation of :func:`run_campaign`: what is pending, computed and failed."""

    def __init__(self, out: Path, runs, executor, progress):
        self.out, self.runs, self.executor, self.progress = out, runs, executor, progress
        finished = finished_keys(out)
        self.skipped = tuple(run.key for run in runs if run.key in finished)
        self.pending = [run for run in runs if run.key not in finished]
        self.started = time.perf_counter()
        self.computed: list[str] = []
        self.failures: list[dict] = []

    def report(self, last: str) -> None:
        if self.progress is None:
            return
        elapsed = time.perf_counter() - self.started
        ended = len(self.computed) + len(self.failures)
        left = len(self.pending) - ended
        remaining = elapsed / ended * left if ended else None
        done = len(self.skipped) + ended
        state = CampaignProgress(done, len(self.runs), len(self.failures), elapsed, remaining, last)
        self.progress(state)

    def record(self, outcome: RunOutcome) -> None:
        if outcome.rows is None:
            self.failures.append(failure_row(outcome))
            save_frame(failures_frame(self.failures), self.out / "failures.csv")
            logger.warning("run %s failed: %s", outcome.run.key, outcome.error)
        else:
            write_run(self.out, outcome)
            self.computed.append(outcome.run.key)
        self.report(outcome.run.key)

    def execute(self) -> None:
        self.report("")
        plants, plant_errors = _plants(self.pending)
        for run in self.pending:
            if run.plant in plant_errors:
                self.record(RunOutcome(run, None, plant_errors[run.plant]))
        buildable = [run for run in self.pending if run.plant in plants]
        for outcome in self.executor.outcomes(buildable, plants):
            self.record(outcome)

    def close(self, error: str, source: str, *, set_aside: tuple = ()) -> CampaignResult:
        """Write the tables of the finished runs, then the manifest's final state."""
        try:
            result = self._tables(set_aside)
        except BaseException as failure:
            error = error or f"{type(failure).__name__}: {failure}"
            raise
        finally:
            failed = sorted(row["run"] for row in self.failures)
            state = "interrupted" if error else ("failed" if failed else "complete")
            keys = [run.key for run in self.runs]
            write_manifest(self.out, keys, source, state=state, failed=failed, error=error)
        return result

    def _tables(self, set_aside: tuple) -> CampaignResult:
        summary, coverage = tables(self.out, self.runs)
        failure_table = failures_frame(self.failures)
        save_frame(summary, self.out / "summary.csv")
        if not coverage.empty:
            save_frame(coverage, self.out / "coverage.csv")
        save_frame(failure_table, self.out / "failures.csv")
        return CampaignResult(
            summary,
            coverage,
            failure_table.reset_index(drop=True),
            tuple(self.computed),
            self.skipped,
            self.out,
            set_aside,
        )
