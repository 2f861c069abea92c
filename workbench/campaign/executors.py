"""Executors of campaign runs: in-process, on local processes, or on a Dask cluster.

Every executor runs the same pure :func:`workbench.campaign.execute.execute_run` on the same
inputs (:mod:`workbench.campaign.run` assembles the tables from the run files, so they are
identical row for row whatever the executor and the number of workers).

Plant FMUs are built once per distinct plant by the process that plans the campaign; Dask
workers receive them as file contents (scattered once) and write them to a local folder, so
workers need no shared file system. fmpy changes the process's working directory when it loads
an FMU, so a process never runs two simulations at once (a lock guards the run); start Dask
workers with one thread each (``--nthreads 1``) to use every core.
"""

from __future__ import annotations

import ctypes
import hashlib
import logging
import multiprocessing
import os
import signal
import sys
import tempfile
import threading
import time
import traceback
import uuid
from collections.abc import Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from filters.errors import ConfigError
from workbench.campaign.execute import execute_run
from workbench.campaign.runs import CampaignRun, PlantSpec
from workbench.campaign.spec import ExecutorName
from workbench.campaign.store import RunOutcome

logger = logging.getLogger(__name__)

RUN_LOCK = threading.Lock()


def attempt_run(run: CampaignRun, plants: dict[PlantSpec, tuple]) -> RunOutcome:
    """:func:`workbench.campaign.execute.execute_run`, with any error returned instead of raised.

    One run at a time per process (fmpy's ``chdir``).

    Parameters
    ----------
    run : CampaignRun
        The run's inputs.
    plants : dict
        :class:`PlantSpec` → ``(fmu_path, variable_map)``.

    Returns
    -------
    RunOutcome
        The run's rows, or its error as ``"Type: message"``.
    """
    with RUN_LOCK:
        try:
            return RunOutcome(run, execute_run(run, plants))
        except Exception as error:
            logger.debug("run %s failed:\n%s", run.key, traceback.format_exc())
            return RunOutcome(run, None, f"{type(error).__name__}: {error}")


@dataclass(frozen=True)
class PlantFile:
    """A plant FMU's contents, to ship to machines without the file.

    Parameters
    ----------
    name : str
        The FMU's file name.
    data : bytes
        Its contents.
    mapping : fmus.VariableMap or None
        Its variable map.
    digest : str
        Start of the SHA-256 of ``data``, naming the worker's local copy.
    """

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
    """:func:`attempt_run` on a worker that received the plants as :class:`PlantFile`.

    Parameters
    ----------
    run : CampaignRun
        The run's inputs.
    shipped : dict
        :class:`PlantSpec` → :class:`PlantFile`, written once per process to a local folder.

    Returns
    -------
    RunOutcome
        As :func:`attempt_run`.
    """
    plant = shipped[run.plant]
    return attempt_run(run, {run.plant: (_local_file(plant), plant.mapping)})


@dataclass(frozen=True)
class InProcessExecutor:
    """Run one run after the other in this process."""

    def outcomes(self, runs: Sequence[CampaignRun], plants: dict) -> Iterator[RunOutcome]:
        """Yield each run's outcome as it finishes.

        Parameters
        ----------
        runs : sequence of CampaignRun
            The runs to execute.
        plants : dict
            :class:`PlantSpec` → ``(fmu_path, variable_map)``.

        Yields
        ------
        RunOutcome
            One per run, in the order of ``runs``.
        """
        for run in runs:
            yield attempt_run(run, plants)


PARENT_POLL = 0.5
"""Seconds between a worker's checks that the process that started it is alive."""


def watch_parent(parent: int) -> None:
    """End this worker process when ``parent`` (the campaign's process) is gone.

    A pool worker blocks on its task queue, whose pipe it holds both ends of, so it would live
    on, reparented, after its campaign is killed. On Linux the kernel sends SIGKILL when the
    parent dies (``PR_SET_PDEATHSIG``); everywhere a daemon thread checks ``os.getppid()``
    every :data:`PARENT_POLL` s and exits the process when the parent changed.

    Parameters
    ----------
    parent : int
        Process id of the campaign's process.
    """
    _kill_with_parent()
    if os.getppid() != parent:  # the parent died before the worker got here
        os._exit(1)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(PARENT_POLL)
        os._exit(1)

    threading.Thread(target=watch, name="watch-parent", daemon=True).start()


def _kill_with_parent() -> None:
    if not sys.platform.startswith("linux"):
        return
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    except (OSError, AttributeError):  # no prctl: the watching thread suffices
        pass


PR_SET_PDEATHSIG = 1
"""``prctl`` option of Linux: the signal a process receives when its parent dies."""


def check_workers(workers: int, *, key: str = "workers") -> int:
    """Refuse a number of workers that is not an integer ≥ 0 (0: one per core).

    Parameters
    ----------
    workers : int
        The number asked for.
    key : str
        Its key or option, for the message.

    Returns
    -------
    int
        ``workers``.

    Raises
    ------
    ConfigError
        Naming the key and the value.
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 0:
        raise ConfigError(f"{key} = {workers!r}: must be an integer ≥ 0 (0: one per core)")
    return workers


@dataclass(frozen=True)
class ProcessExecutor:
    """Run on local worker processes (``concurrent.futures``, spawned, one run at a time each).

    Each worker ends when the campaign's process is gone (:func:`watch_parent`), also when it
    is killed with SIGKILL.

    Parameters
    ----------
    workers : int
        Number of processes (0: the number of cores).

    Raises
    ------
    ConfigError
        When ``workers`` is negative or not an integer.
    """

    workers: int = 0

    def __post_init__(self):
        check_workers(self.workers)

    def outcomes(self, runs: Sequence[CampaignRun], plants: dict) -> Iterator[RunOutcome]:
        """Yield each run's outcome as it finishes (in completion order).

        Parameters
        ----------
        runs : sequence of CampaignRun
            The runs to execute.
        plants : dict
            :class:`PlantSpec` → ``(fmu_path, variable_map)``.

        Yields
        ------
        RunOutcome
            One per run; a run whose worker died carries the error.
        """
        if not runs:
            return
        workers = min(self.workers or os.cpu_count() or 1, len(runs))
        context = multiprocessing.get_context("spawn")  # no fork of a process with FMUs/threads
        pool = ProcessPoolExecutor(
            max_workers=workers,
            mp_context=context,
            initializer=watch_parent,
            initargs=(os.getpid(),),
        )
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
    """Run on a Dask distributed cluster.

    The cluster is a scheduler address, a given client, or a ``LocalCluster`` of ``workers``
    processes with one thread each (started and closed here).

    Parameters
    ----------
    scheduler : str
        Address of a running scheduler (``"tcp://host:8786"``); "" for a LocalCluster.
    workers : int
        LocalCluster workers (0: the number of cores).
    client : distributed.Client, optional
        An existing client to use (left open).
    connect_timeout : float
        Seconds to reach the scheduler before giving up.

    Raises
    ------
    ConfigError
        When ``workers`` is negative; when the scheduler cannot be reached within
        ``connect_timeout`` (raised as the runs start, naming the address).
    """

    scheduler: str = ""
    workers: int = 0
    client: Any = field(default=None, compare=False)
    connect_timeout: float = 10.0

    def __post_init__(self):
        check_workers(self.workers)

    def _connect(self):
        from dask.distributed import Client, LocalCluster

        if self.client is not None:
            return self.client, []
        if self.scheduler:
            return (client := self._client_of_scheduler(Client)), [client]
        cluster = LocalCluster(
            n_workers=self.workers or os.cpu_count() or 1,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
        )
        client = Client(cluster)
        return client, [client, cluster]

    def _client_of_scheduler(self, client_class):
        """A client of the scheduler at :attr:`scheduler`, or a :class:`ConfigError` naming it."""
        try:
            return client_class(self.scheduler, timeout=self.connect_timeout)
        except (OSError, TimeoutError, ValueError, TypeError) as error:
            reason = " ".join(str(error).split()) or type(error).__name__
            raise ConfigError(
                f"cannot reach the Dask scheduler at {self.scheduler!r} within "
                f"{self.connect_timeout:g} s ({reason}); start it (dask scheduler) or give "
                "another campaign.scheduler / --scheduler"
            ) from None

    def outcomes(self, runs: Sequence[CampaignRun], plants: dict) -> Iterator[RunOutcome]:
        """Yield each run's outcome as it finishes (in completion order).

        Parameters
        ----------
        runs : sequence of CampaignRun
            The runs to execute.
        plants : dict
            :class:`PlantSpec` → ``(fmu_path, variable_map)``.

        Yields
        ------
        RunOutcome
            One per run; a run whose worker died carries the error.

        Raises
        ------
        ConfigError
            When the scheduler cannot be reached.
        """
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
    """The FMU files of ``needed`` plants as :class:`PlantFile` contents.

    Parameters
    ----------
    plants : dict
        :class:`PlantSpec` → ``(fmu_path, variable_map)``.
    needed : iterable of PlantSpec
        The plants the runs use.

    Returns
    -------
    dict
        :class:`PlantSpec` → :class:`PlantFile`.
    """
    shipped = {}
    for spec in needed:
        path, mapping = plants[spec]
        data = Path(path).read_bytes()
        digest = hashlib.sha256(data).hexdigest()[:20]
        shipped[spec] = PlantFile(Path(path).name, data, mapping, digest)
    return shipped


def executor_from_name(
    name: ExecutorName, *, scheduler: str = "", workers: int = 0, connect_timeout: float = 10.0
) -> Executor:
    """The executor of a name: ``"local"`` in-process, ``"processes"``, ``"dask"``.

    Parameters
    ----------
    name : {"local", "processes", "dask"}
        Which executor.
    scheduler : str
        Dask scheduler address; "" for a LocalCluster (``"dask"`` only).
    workers : int
        Number of processes or LocalCluster workers, 0 for the number of cores.
    connect_timeout : float
        Seconds to reach the Dask scheduler (``"dask"`` with a ``scheduler`` only).

    Returns
    -------
    InProcessExecutor or ProcessExecutor or DaskExecutor
        The executor.

    Raises
    ------
    ConfigError
        When ``workers`` is negative.
    """
    check_workers(workers)
    if name == "processes":
        return ProcessExecutor(workers)
    if name == "dask":
        return DaskExecutor(scheduler, workers, connect_timeout=connect_timeout)
    return InProcessExecutor()
