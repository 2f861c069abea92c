"""Executing a campaign: in-process, on local processes, or on a Dask cluster, with incremental
results, resume, failure reports and progress.

Every executor runs the same pure :func:`workbench.campaign.spec.execute_run` on the same inputs and
the rows are always assembled from the run files sorted by run key, so the tables are identical
row for row whatever the executor and the number of workers. Output folder::

    DIR/runs/<key>.json               one per finished run (inputs, summary and coverage rows),
                                      written atomically; a resumed campaign skips these runs
    DIR/summary.csv, DIR/coverage.csv the campaign's tables, sorted by run key
    DIR/failures.csv                  failed runs: their inputs and the error (retried on resume)

Plant FMUs are built once per distinct plant by the process that plans the campaign; Dask
workers receive them as file contents (scattered once) and write them to a local folder, so
workers need no shared file system. fmpy changes the process's working directory when it loads
an FMU, so a process never runs two simulations at once (a lock guards the run); start Dask
workers with one thread each (``--nthreads 1``) to use every core.
"""

from __future__ import annotations

import hashlib
import json
import logging
import multiprocessing
import os
import tempfile
import threading
import time
import traceback
import uuid
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from workbench.campaign.spec import (
    Campaign,
    CampaignRun,
    ExecutorName,
    PlantSpec,
    RunRows,
    build_plant,
    execute_run,
)
from workbench.simulation.recording import save_frame

logger = logging.getLogger(__name__)

RUN_LOCK = threading.Lock()
FAILURE_COLUMNS = ("trajectory", "uncertainty", "differentiation", "formulation", "error")


@dataclass(frozen=True)
class RunOutcome:
    """A run's rows, or the error that stopped it."""

    run: CampaignRun
    rows: RunRows | None
    error: str = ""


@dataclass(frozen=True)
class CampaignProgress:
    """Where a campaign stands, for a progress callback.

    Attributes
    ----------
    done, total : int
        Runs finished (computed, failed or found finished on disk) and planned.
    failed : int
        Runs that failed so far.
    elapsed : float
        Seconds since the campaign started.
    remaining : float or None
        Estimated seconds left (from this session's rate; None before the first run ends).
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


def attempt_run(run: CampaignRun, plants: dict[PlantSpec, tuple]) -> RunOutcome:
    """:func:`workbench.campaign.spec.execute_run`, with any error returned instead of raised.

    One run at a time per process (fmpy's ``chdir``).
    """
    with RUN_LOCK:
        try:
            return RunOutcome(run, execute_run(run, plants))
        except Exception as error:
            logger.debug("run %s failed:\n%s", run.key, traceback.format_exc())
            return RunOutcome(run, None, f"{type(error).__name__}: {error}")


@dataclass(frozen=True)
class PlantFile:
    """A plant FMU's contents, to ship to machines without the file."""

    name: str
    data: bytes
    mapping: Any
    digest: str


_LOCAL_FILES: dict[str, Path] = {}


def _local_file(plant: PlantFile) -> Path:
    """Write a shipped FMU once per process to a local folder named by its digest."""
    if plant.digest not in _LOCAL_FILES:
        target = Path(tempfile.gettempdir()) / "workbench-campaign-fmus" / plant.digest / plant.name
        if not target.exists():
            target.parent.mkdir(parents=True, exist_ok=True)
            handle, temporary = tempfile.mkstemp(dir=target.parent, prefix=f".{plant.name}.")
            with os.fdopen(handle, "wb") as stream:
                stream.write(plant.data)
            os.replace(temporary, target)
        _LOCAL_FILES[plant.digest] = target
    return _LOCAL_FILES[plant.digest]


def attempt_shipped_run(run: CampaignRun, shipped: dict[PlantSpec, PlantFile]) -> RunOutcome:
    """:func:`attempt_run` on a worker that received the plants as :class:`PlantFile`."""
    plant = shipped[run.plant]
    return attempt_run(run, {run.plant: (_local_file(plant), plant.mapping)})


@dataclass(frozen=True)
class InProcessExecutor:
    """Run one run after the other in this process."""

    def outcomes(self, runs: Sequence[CampaignRun], plants: dict) -> Iterator[RunOutcome]:
        """Yield each run's outcome as it finishes."""
        for run in runs:
            yield attempt_run(run, plants)


@dataclass(frozen=True)
class ProcessExecutor:
    """Run on local worker processes (``concurrent.futures``, spawned, one run at a time each).

    Attributes
    ----------
    workers : int
        Number of processes (0: the number of cores).
    """

    workers: int = 0

    def outcomes(self, runs: Sequence[CampaignRun], plants: dict) -> Iterator[RunOutcome]:
        """Yield each run's outcome as it finishes (in completion order)."""
        if not runs:
            return
        workers = min(self.workers or os.cpu_count() or 1, len(runs))
        context = multiprocessing.get_context("spawn")  # no fork of a process with FMUs/threads
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=context)
        try:
            futures = {pool.submit(attempt_run, run, plants): run for run in runs}
            for future in as_completed(futures):
                try:
                    yield future.result()
                except Exception as error:  # a worker died: report the run, go on
                    yield RunOutcome(futures[future], None, f"{type(error).__name__}: {error}")
        finally:
            pool.shutdown(wait=True, cancel_futures=True)


@dataclass(frozen=True)
class DaskExecutor:
    """Run on a Dask distributed cluster: a scheduler address, a given client, or a
    ``LocalCluster`` of ``workers`` processes with one thread each (started and closed here).

    Attributes
    ----------
    scheduler : str
        Address of a running scheduler (``"tcp://host:8786"``); "" for a LocalCluster.
    workers : int
        LocalCluster workers (0: the number of cores).
    client : distributed.Client, optional
        An existing client to use (left open).
    """

    scheduler: str = ""
    workers: int = 0
    client: Any = field(default=None, compare=False)

    def _connect(self):
        from dask.distributed import Client, LocalCluster

        if self.client is not None:
            return self.client, []
        if self.scheduler:
            client = Client(self.scheduler)
            return client, [client]
        cluster = LocalCluster(
            n_workers=self.workers or os.cpu_count() or 1,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
        )
        client = Client(cluster)
        return client, [client, cluster]

    def outcomes(self, runs: Sequence[CampaignRun], plants: dict) -> Iterator[RunOutcome]:
        """Yield each run's outcome as it finishes (in completion order)."""
        if not runs:
            return
        from dask.distributed import as_completed as dask_as_completed

        client, owned = self._connect()
        futures = []
        try:
            threads = client.nthreads()
            if any(n > 1 for n in threads.values()):
                logger.warning("Dask workers with several threads run one simulation at a time")
            needed = {run.plant for run in runs}
            shipped = client.scatter([ship_plants(plants, needed)], broadcast=True)[0]
            token = uuid.uuid4().hex[:8]
            futures = [
                client.submit(attempt_shipped_run, run, shipped, key=f"{run.key}-{token}")
                for run in runs
            ]
            by_key = {future.key: run for future, run in zip(futures, runs, strict=True)}
            for future in dask_as_completed(futures):
                try:
                    yield future.result()
                except Exception as error:  # e.g. KilledWorker: report the run, go on
                    yield RunOutcome(by_key[future.key], None, f"{type(error).__name__}: {error}")
        finally:
            unfinished = [future for future in futures if not future.done()]
            if unfinished:
                client.cancel(unfinished)
            for resource in owned:
                resource.close()


Executor = InProcessExecutor | ProcessExecutor | DaskExecutor


def ship_plants(plants: dict, needed) -> dict[PlantSpec, PlantFile]:
    """The FMU files of ``needed`` plants as :class:`PlantFile` contents."""
    shipped = {}
    for spec in needed:
        path, mapping = plants[spec]
        data = Path(path).read_bytes()
        digest = hashlib.sha256(data).hexdigest()[:20]
        shipped[spec] = PlantFile(Path(path).name, data, mapping, digest)
    return shipped


def executor_from_name(name: ExecutorName, *, scheduler: str = "", workers: int = 0) -> Executor:
    """``"local"`` → in-process, ``"processes"``, ``"dask"`` (a scheduler, or a LocalCluster)."""
    if name == "processes":
        return ProcessExecutor(workers)
    if name == "dask":
        return DaskExecutor(scheduler, workers)
    return InProcessExecutor()


@dataclass(frozen=True)
class CampaignResult:
    """A campaign's tables and what this invocation did.

    Attributes
    ----------
    summary, coverage : pandas.DataFrame
        Rows of every finished run, sorted by run key (coverage empty unless asked).
    failures : pandas.DataFrame
        One row per failed run: its inputs and error.
    computed, skipped : tuple of str
        Keys of the runs computed now, and of those found finished in ``out``.
    out : pathlib.Path
    """

    summary: pd.DataFrame
    coverage: pd.DataFrame
    failures: pd.DataFrame
    computed: tuple[str, ...]
    skipped: tuple[str, ...]
    out: Path


RUN_SUFFIX = ".json"


def run_file(out: str | os.PathLike, key: str) -> Path:
    """``out/runs/<key>.json``: a finished run's inputs and rows."""
    return Path(out) / "runs" / f"{key}{RUN_SUFFIX}"


def finished_keys(out: str | os.PathLike) -> set[str]:
    """Keys of the runs whose results are in ``out/runs``."""
    return {p.name.removesuffix(RUN_SUFFIX) for p in (Path(out) / "runs").glob(f"*{RUN_SUFFIX}")}


def _json_value(value):
    if hasattr(value, "item"):  # numpy scalars
        return value.item()
    raise TypeError(f"{type(value).__name__} is not JSON serializable")


def write_run(out: str | os.PathLike, outcome: RunOutcome) -> Path:
    """Write a finished run's rows atomically (temporary file, then rename). Floats are written
    with ``repr``, so they read back bit for bit."""
    path = run_file(out, outcome.run.key)
    path.parent.mkdir(parents=True, exist_ok=True)
    document = {
        "key": outcome.run.key,
        "inputs": outcome.run.inputs(),
        "summary": outcome.rows.summary,
        "coverage": outcome.rows.coverage,
    }
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        with os.fdopen(handle, "w") as stream:
            json.dump(document, stream, default=_json_value)
        os.chmod(temporary, 0o644)
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return path


def read_run(out: str | os.PathLike, key: str) -> RunRows:
    """The rows of a finished run (:func:`write_run`)."""
    document = json.loads(run_file(out, key).read_text())
    return RunRows(document["summary"], document["coverage"])


def _failure_row(outcome: RunOutcome) -> dict:
    run = outcome.run
    return run.inputs() | {
        "trajectory": run.trajectory,
        "uncertainty": run.uncertainty_name,
        "differentiation": run.differentiation,
        "formulation": run.formulation,
        "error": outcome.error,
    }


def _failures_frame(rows: list[dict]) -> pd.DataFrame:
    columns = ["run", "robot", "fmu", "kappa", "k", "seed", *FAILURE_COLUMNS]
    return pd.DataFrame(rows, columns=columns).sort_values("run", kind="stable")


def _tables(out: Path, runs: Sequence[CampaignRun]) -> tuple[pd.DataFrame, pd.DataFrame]:
    finished = finished_keys(out)
    rows = [read_run(out, key) for key in sorted(run.key for run in runs if run.key in finished)]
    summary = [row for run in rows for row in run.summary]
    coverage = [row for run in rows for row in run.coverage]
    return pd.DataFrame(summary), pd.DataFrame(coverage)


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
            failures.append(_failure_row(outcome))
            save_frame(_failures_frame(failures), out / "failures.csv")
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
    summary, coverage = _tables(out, runs)
    failure_table = _failures_frame(failures)
    save_frame(summary, out / "summary.csv")
    if not coverage.empty:
        save_frame(coverage, out / "coverage.csv")
    save_frame(failure_table, out / "failures.csv")
    return CampaignResult(
        summary, coverage, failure_table.reset_index(drop=True), tuple(computed), skipped, out
    )
