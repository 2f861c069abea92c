"""The result store of a campaign: one file per finished run, the failures, the tables.

Output folder::

    DIR/campaign.json                 the campaign's manifest: its spec digest, run keys, source
                                      and state ("running", "complete", "failed" with the failed
                                      runs, or "interrupted" with the error)
    DIR/runs/<key>.json               one per finished run (inputs, summary and coverage rows),
                                      written atomically and fsynced before it counts; a resumed
                                      campaign skips these runs
    DIR/runs/<key>.json.corrupt       a run file found unreadable, set aside (and recomputed)
    DIR/summary.csv, DIR/coverage.csv the campaign's tables, sorted by run key
    DIR/failures.csv                  failed runs: their inputs and the error (retried on resume)

A folder is used by one campaign process at a time.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from collections.abc import Iterable, Sequence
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


MANIFEST = "campaign.json"
CORRUPT_SUFFIX = ".corrupt"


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
    document = {
        "key": outcome.run.key,
        "inputs": outcome.run.inputs(),
        "summary": outcome.rows.summary,
        "coverage": outcome.rows.coverage,
    }
    return write_json(run_file(out, outcome.run.key), document)


def write_json(path: Path, document: dict) -> Path:
    """Write a JSON document durably: after a crash the file is either the old one or complete.

    A temporary file is written, fsynced and renamed over ``path``; then the folder is fsynced.

    Parameters
    ----------
    path : pathlib.Path
        The target file; its folder is created if needed.
    document : dict
        The content (numpy scalars allowed).

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        with os.fdopen(handle, "w") as stream:
            json.dump(document, stream, default=_json_value)
            stream.flush()
            os.fsync(stream.fileno())
        os.chmod(temporary, 0o644)
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    folder = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(folder)
    finally:
        os.close(folder)
    return path


def run_file_problem(path: Path) -> str | None:
    """Why a run file cannot be used (unreadable, not JSON, not a run's document), or None.

    Parameters
    ----------
    path : pathlib.Path
        A file ``runs/<key>.json``.

    Returns
    -------
    str or None
        The reason, one line; None for a sound run file.
    """
    try:
        document = json.loads(path.read_text(encoding="utf-8"))
    except OSError as error:
        return f"unreadable ({error.strerror})"
    except ValueError as error:  # JSONDecodeError, UnicodeDecodeError
        return f"not JSON ({' '.join(str(error).split())})"
    if not isinstance(document, dict):
        return "not a JSON object"
    key = path.name.removesuffix(RUN_SUFFIX)
    if document.get("key") != key:
        return f"its key {document.get('key')!r} is not its file name's"
    for name in ("summary", "coverage"):
        if not isinstance(document.get(name), list):
            return f"its field {name!r} is missing or not a list"
    return None


def set_aside_corrupt(out: str | os.PathLike) -> list[tuple[Path, str]]:
    """Rename the unusable run files of ``out/runs`` to ``*.json.corrupt``.

    Their runs are then recomputed. Temporary files left by a killed campaign are removed.

    Parameters
    ----------
    out : str or os.PathLike
        The campaign's output folder.

    Returns
    -------
    list of tuple
        (new path, reason) of every file set aside.
    """
    folder = Path(out) / "runs"
    for leftover in folder.glob(f".*{RUN_SUFFIX}.*"):
        leftover.unlink(missing_ok=True)
    moved = []
    for path in sorted(folder.glob(f"*{RUN_SUFFIX}")):
        problem = run_file_problem(path)
        if problem is None:
            continue
        target = path.with_name(path.name + CORRUPT_SUFFIX)
        number = 0
        while target.exists():
            number += 1
            target = path.with_name(f"{path.name}{CORRUPT_SUFFIX}.{number}")
        os.replace(path, target)
        moved.append((target, problem))
    return moved


def spec_digest(keys: Iterable[str]) -> str:
    """The digest of a campaign's spec: of its run keys (each a digest of every input).

    Parameters
    ----------
    keys : iterable of str
        The run keys.

    Returns
    -------
    str
        First 16 hex digits of the SHA-256 of the sorted keys.
    """
    return hashlib.sha256("\n".join(sorted(keys)).encode()).hexdigest()[:16]


def read_manifest(out: str | os.PathLike) -> dict | None:
    """The manifest ``out/campaign.json``, or None when absent or unreadable.

    Parameters
    ----------
    out : str or os.PathLike
        The campaign's output folder.

    Returns
    -------
    dict or None
        Its ``digest``, ``source``, ``keys``, ``state`` …
    """
    try:
        document = json.loads((Path(out) / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(document, dict) or not isinstance(document.get("keys"), list):
        return None
    return document


def write_manifest(out: str | os.PathLike, keys: Sequence[str], source: str, **state) -> Path:
    """Write ``out/campaign.json`` durably (:func:`write_json`).

    Parameters
    ----------
    out : str or os.PathLike
        The campaign's output folder.
    keys : sequence of str
        The campaign's run keys.
    source : str
        Its campaign file.
    **state
        ``state`` and what goes with it (``failed`` keys, ``error``).

    Returns
    -------
    pathlib.Path
        The manifest.
    """
    document = {"digest": spec_digest(keys), "source": source, **state, "keys": sorted(keys)}
    return write_json(Path(out) / MANIFEST, document)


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
