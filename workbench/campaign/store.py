"""The result store of a campaign: one file per finished run, the failures, the tables.

Output folder::

    DIR/runs/<key>.json               one per finished run (inputs, summary and coverage rows),
                                      written atomically; a resumed campaign skips these runs
    DIR/summary.csv, DIR/coverage.csv the campaign's tables, sorted by run key
    DIR/failures.csv                  failed runs: their inputs and the error (retried on resume)
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from workbench.campaign.runs import CampaignRun, RunRows

FAILURE_COLUMNS = ("trajectory", "uncertainty", "differentiation", "formulation", "error")


@dataclass(frozen=True)
class RunOutcome:
    """A run's rows, or the error that stopped it.

    Parameters
    ----------
    run : CampaignRun
        The run.
    rows : RunRows or None
        Its rows; None when it failed.
    error : str
        ``"Type: message"`` of the failure, "" on success.
    """

    run: CampaignRun
    rows: RunRows | None
    error: str = ""


RUN_SUFFIX = ".json"


def run_file(out: str | os.PathLike, key: str) -> Path:
    """``out/runs/<key>.json``: a finished run's inputs and rows.

    Parameters
    ----------
    out : str or os.PathLike
        The campaign's output folder.
    key : str
        The run's key.

    Returns
    -------
    pathlib.Path
        The run file (it may not exist yet).
    """
    return Path(out) / "runs" / f"{key}{RUN_SUFFIX}"


def finished_keys(out: str | os.PathLike) -> set[str]:
    """Keys of the runs whose results are in ``out/runs``.

    Parameters
    ----------
    out : str or os.PathLike
        The campaign's output folder.

    Returns
    -------
    set of str
        The finished runs' keys (empty for a new folder).
    """
    return {p.name.removesuffix(RUN_SUFFIX) for p in (Path(out) / "runs").glob(f"*{RUN_SUFFIX}")}


def _json_value(value):
    if hasattr(value, "item"):  # numpy scalars
        return value.item()
    raise TypeError(f"{type(value).__name__} is not JSON serializable")


def write_run(out: str | os.PathLike, outcome: RunOutcome) -> Path:
    """Write a finished run's rows atomically (temporary file, then rename).

    Floats are written with ``repr``, so they read back bit for bit.

    Parameters
    ----------
    out : str or os.PathLike
        The campaign's output folder.
    outcome : RunOutcome
        A successful run's outcome.

    Returns
    -------
    pathlib.Path
        The run file (:func:`run_file`).
    """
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
    """The rows of a finished run (:func:`write_run`).

    Parameters
    ----------
    out : str or os.PathLike
        The campaign's output folder.
    key : str
        The run's key.

    Returns
    -------
    RunRows
        Its summary and coverage rows.
    """
    document = json.loads(run_file(out, key).read_text())
    return RunRows(document["summary"], document["coverage"])


def failure_row(outcome: RunOutcome) -> dict:
    """The row of a failed run in ``failures.csv``.

    Parameters
    ----------
    outcome : RunOutcome
        The failed run's outcome.

    Returns
    -------
    dict
        The run's inputs, its labels and the error.
    """
    run = outcome.run
    return run.inputs() | {
        "trajectory": run.trajectory,
        "uncertainty": run.uncertainty_name,
        "differentiation": run.differentiation,
        "formulation": run.formulation,
        "error": outcome.error,
    }


def failures_frame(rows: list[dict]) -> pd.DataFrame:
    """The failures table, sorted by run key.

    Parameters
    ----------
    rows : list of dict
        Rows of :func:`failure_row`.

    Returns
    -------
    pandas.DataFrame
        The rows with the columns of ``failures.csv`` (empty rows give the header only).
    """
    columns = ["run", "robot", "fmu", "kappa", "k", "seed", *FAILURE_COLUMNS]
    return pd.DataFrame(rows, columns=columns).sort_values("run", kind="stable")


def tables(out: Path, runs: Sequence[CampaignRun]) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The summary and coverage tables of the finished ``runs``, sorted by run key.

    Parameters
    ----------
    out : pathlib.Path
        The campaign's output folder.
    runs : sequence of CampaignRun
        The campaign's runs; those without a run file are left out.

    Returns
    -------
    tuple of pandas.DataFrame
        (summary, coverage).
    """
    finished = finished_keys(out)
    rows = [read_run(out, key) for key in sorted(run.key for run in runs if run.key in finished)]
    summary = [row for run in rows for row in run.summary]
    coverage = [row for run in rows for row in run.coverage]
    return pd.DataFrame(summary), pd.DataFrame(coverage)
