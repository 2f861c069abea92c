"""``workbench campaign CONFIG [--executor local|processes|dask] [--scheduler ADDRESS]
[--workers N] [--out DIR] [--resume] [--dry-run]``: many independent study runs, resumable."""

from __future__ import annotations

import argparse
import logging
import sys

from workbench.interrupts import Terminated, described, exit_status
from workbench.progress import ProgressBar


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``campaign`` sub-command.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The sub-command collection of the ``workbench`` parser.
    """
    parser = subparsers.add_parser(
        "campaign",
        help="run a campaign of independent study runs (in-process, processes or Dask)",
        description="Cross the [campaign] axes of CONFIG (robots or FMUs, trajectories, "
        "U-configurations, filters, κ, k, seeds) into runs, execute the unfinished ones and "
        "write one result file per run (DIR/runs/), summary.csv, coverage.csv and "
        "failures.csv. Rerunning resumes: finished runs are not recomputed. A DIR holding "
        "another campaign's runs is refused unless --resume is given.",
    )
    parser.add_argument("config", help="campaign file (TOML, [study] and [campaign] tables)")
    parser.add_argument(
        "--executor",
        choices=("local", "processes", "dask"),
        help="where runs execute (default: the config's, else local = in-process)",
    )
    parser.add_argument("--scheduler", help="Dask scheduler address (default: a LocalCluster)")
    parser.add_argument("--workers", type=int, help="processes or LocalCluster workers")
    parser.add_argument(
        "--out", default="campaign-out", help="output folder (default campaign-out)"
    )
    parser.add_argument(
        "--resume",
        action="store_true",
        help="continue in an --out folder that holds another campaign's runs (other spec): "
        "the runs both share are kept, the rest computed",
    )
    parser.add_argument("--dry-run", action="store_true", help="list the runs and stop")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(handler=run)


def quiet_dask_logs(*, verbose: bool) -> None:
    """Keep Dask's INFO chatter (cluster start, cancelled keys, closed comms) off the terminal.

    Its warnings still show. Dask sets its loggers' levels when imported, hence the import.

    Parameters
    ----------
    verbose : bool
        ``-v`` was given: leave Dask's levels as they are.
    """
    import distributed  # noqa: F401

    if not verbose:
        logging.getLogger("distributed").setLevel(logging.WARNING)


def _duration(seconds: float | None) -> str:
    if seconds is None:
        return "?"
    minutes, seconds = divmod(round(seconds), 60)
    hours, minutes = divmod(minutes, 60)
    return f"{hours}h{minutes:02d}m" if hours else f"{minutes}m{seconds:02d}s"


def dry_run(campaign, out) -> int:
    """Print the runs, one per line, with whether ``out`` has them finished.

    Parameters
    ----------
    campaign : Campaign
        The campaign read from its file.
    out : str or os.PathLike
        The output folder.

    Returns
    -------
    int
        Exit status 0.
    """
    from workbench.campaign.store import finished_keys, run_file, run_file_problem

    finished = finished_keys(out)
    corrupt = {key for key in finished if run_file_problem(run_file(out, key)) is not None}
    finished -= corrupt
    for run in campaign.runs:
        state = "done" if run.key in finished else "todo"
        note = (
            " (its run file is corrupt: to be set aside and recomputed)"
            if run.key in corrupt
            else ""
        )
        print(f"{state}  {run.key}{note}")
    todo = sum(run.key not in finished for run in campaign.runs)
    print(f"{len(campaign.runs)} runs, {todo} to compute ({campaign.source})")
    gains = campaign.runs[0].settings.observer_gains if campaign.runs else ()
    if gains:
        observed = sum(run.observe for run in campaign.runs)
        print(
            f"each of {observed} runs also runs the momentum observer with K_O = "
            + ", ".join(f"{g:g}" for g in gains)
            + " 1/s on its data"
        )
    return 0


def run(args: argparse.Namespace) -> int:
    """Run (or list) the campaign; exit status 1 when a run failed.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        Exit status: 0, 1 when a run failed, 130 when interrupted (Ctrl-C), 143 on SIGTERM.

    Raises
    ------
    ConfigError
        A bad campaign file (the key named), ``--workers`` below 1, ``--out`` a file or not
        writable or holding another campaign's runs without ``--resume``, an unreachable Dask
        scheduler.
    """
    from filters.errors import ConfigError
    from workbench.campaign.executors import DaskExecutor, executor_from_name
    from workbench.campaign.run import run_campaign
    from workbench.campaign.spec import campaign_from_file

    if args.workers is not None and args.workers < 1:
        raise ConfigError(
            f"--workers {args.workers}: must be ≥ 1 (leave it out for campaign.workers, "
            "whose 0 means one per core)"
        )
    campaign = campaign_from_file(args.config)
    if args.dry_run:
        return dry_run(campaign, args.out)
    check_campaign_folder(args.out)
    executor = executor_from_name(
        args.executor or campaign.executor,
        scheduler=campaign.scheduler if args.scheduler is None else args.scheduler,
        workers=campaign.workers if args.workers is None else args.workers,
        connect_timeout=campaign.connect_timeout,
    )
    if isinstance(executor, DaskExecutor):
        quiet_dask_logs(verbose=args.verbose)
    bar = ProgressBar(quiet=args.quiet)

    def progress(state):
        stage = f"{state.done}/{state.total} runs, {state.failed} failed, ETA "
        bar(stage + _duration(state.remaining), state.done, state.total)

    interrupt = None
    try:
        result = run_campaign(
            campaign, out=args.out, executor=executor, progress=progress, resume=args.resume
        )
    except (KeyboardInterrupt, Terminated) as error:
        interrupt = error
    finally:
        bar.close()
    if interrupt is not None:
        print(
            f"{described(interrupt)}: the finished runs are kept in {args.out}/runs/; rerun "
            "the same command to resume",
            file=sys.stderr,
        )
        return exit_status(interrupt)
    for path, reason in result.set_aside:
        print(f"set aside corrupt run file {path} ({reason}); its run was recomputed")
    print(
        f"{len(result.computed)} runs computed, {len(result.skipped)} already done, "
        f"{len(result.failures)} failed; results in {result.out}/ (summary.csv, runs/)"
    )
    for row in result.failures.itertuples():
        print(f"failed: {row.run}: {row.error}")
    return 1 if len(result.failures) else 0


def check_campaign_folder(out: str) -> None:
    """Refuse a campaign ``--out`` that is not writable, a user's folder, or inside a run's.

    Parameters
    ----------
    out : str
        The campaign folder: new, empty, or a campaign's (``campaign.json`` or ``runs/``),
        which is resumed.

    Raises
    ------
    OutputError
        Naming the folder and why.
    """
    from filters.errors import OutputError
    from reports.folders import MANIFEST as RUN_MANIFEST
    from reports.folders import check_writable_folder
    from workbench.campaign.store import MANIFEST

    folder = check_writable_folder(out).absolute()
    for parent in (folder, *folder.parents):
        if (parent / RUN_MANIFEST).is_file():
            raise OutputError(
                f"--out {out}: {parent} is the folder of a workbench run ({RUN_MANIFEST}), "
                "replaced whole by its next run: give the campaign a folder of its own"
            )
    ours = (folder / MANIFEST).is_file() or (folder / "runs").is_dir()
    if folder.is_dir() and any(folder.iterdir()) and not ours:
        raise OutputError(
            f"--out {out}: the folder holds files of its own and is not a campaign's (no "
            f"{MANIFEST}, no runs/): choose a new or empty folder"
        )
