"""Output folders that are either complete and of one run, or clearly marked failed.

A command that fills a folder (a report, a study's tables) writes into a hidden staging folder
beside the target (``.NAME.partial-PID``) and, when everything is written, adds
``manifest.json`` (kind, run id, configuration hash, status, every file with its size and
SHA-256) and moves the staging folder into place with :func:`os.replace`. A reader therefore
sees the old complete folder or the new complete one, never a mix of two runs. A run that fails
keeps what it wrote in ``NAME.failed/`` with a manifest of status ``"failed"`` and the error;
a killed run leaves only its staging folder, removed by the next run into the same target.

A target that is a file, or a non-empty folder without a workbench manifest (a folder of the
user's), is refused before any work: it is never replaced.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import logging
import os
import shutil
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path

from filters.errors import OutputError
from reports.files import write_text_atomic

MANIFEST = "manifest.json"
"""The name of the manifest file of an output folder."""

_PARTIAL = ".partial-"
_log = logging.getLogger(__name__)


def check_writable_folder(target: str | Path, *, option: str = "--out") -> Path:
    """Refuse an output folder that is a file or where no file can be created, before any work.

    Nothing is left behind: the folder, or when it does not exist yet its nearest existing
    parent, must be a folder in which a file can be created (tried with a temporary file,
    removed at once: permission bits do not tell for every user and file system).

    Parameters
    ----------
    target : str or Path
        The output folder.
    option : str
        The option that named it, for the message.

    Returns
    -------
    Path
        ``target`` as a :class:`~pathlib.Path`.

    Raises
    ------
    OutputError
        The path or a parent is a file, or no file can be created there; the message names the
        option, the path and the reason.
    """
    path = Path(target)
    if path.exists() and not path.is_dir():
        raise OutputError(f"{option} {path}: is a file, not a folder; choose a folder")
    existing = path
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise OutputError(f"{option} {path}: {existing} is a file, not a folder")
    try:
        handle, probe = tempfile.mkstemp(dir=existing, prefix=".write-test-")
    except OSError as error:
        where = "" if existing == path else f" (its parent {existing})"
        raise OutputError(
            f"{option} {path}: cannot write there{where} ({error.strerror}); {path} was left "
            "as it was"
        ) from None
    os.close(handle)
    os.unlink(probe)
    return path


def check_output_folder(target: str | Path) -> Path:
    """Refuse an output location that a run could not or must not replace.

    Parameters
    ----------
    target : str or Path
        The output folder asked for (``--out``).

    Returns
    -------
    Path
        The target, absolute.

    Raises
    ------
    OutputError
        The target is refused by :func:`check_writable_folder`, is a non-empty folder
        without a workbench ``manifest.json`` (a folder of the user's, never replaced), or lies
        inside another run's folder.
    """
    check_writable_folder(target)
    folder = Path(target).absolute()
    for parent in folder.parents:
        if (parent / MANIFEST).is_file():
            raise OutputError(
                f"--out {target}: inside {parent}, the folder of another workbench run (it "
                "is replaced whole by its next run): choose a folder outside it"
            )
    if folder.is_dir() and any(folder.iterdir()) and not (folder / MANIFEST).is_file():
        raise OutputError(
            f"--out {target}: the folder holds files of its own and no {MANIFEST} of a "
            "workbench run; it is never replaced: choose a new or empty folder"
        )
    try:
        folder.parent.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise _output_error(target, error) from error
    return folder


def folder_manifest(folder: Path, *, kind: str, run_id: str, config_hash: str) -> dict:
    """The manifest of a folder's files: each with its size and SHA-256.

    Parameters
    ----------
    folder : Path
        The folder, listed recursively (the manifest itself left out).
    kind : str
        What wrote it, e.g. ``"study report"``.
    run_id : str
        The run's identifier.
    config_hash : str
        SHA-256 of the configuration text the run read.

    Returns
    -------
    dict
        ``kind``, ``run_id``, ``config_sha256``, ``files`` (path → size, sha256).
    """
    files = {}
    for path in sorted(p for p in folder.rglob("*") if p.is_file() and p.name != MANIFEST):
        data = path.read_bytes()
        files[path.relative_to(folder).as_posix()] = {
            "bytes": len(data),
            "sha256": hashlib.sha256(data).hexdigest(),
        }
    return {"kind": kind, "run_id": run_id, "config_sha256": config_hash, "files": files}


def config_sha256(text: str) -> str:
    """SHA-256 of a configuration text, as recorded in a manifest.

    Parameters
    ----------
    text : str
        The configuration the run read.

    Returns
    -------
    str
        Hexadecimal digest.
    """
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


_PUBLISHING_CHECKS: list[Callable[[], None]] = []
"""Checks run before a staged folder is moved into place (:func:`add_publishing_check`)."""


def add_publishing_check(check: Callable[[], None]) -> None:
    """Call ``check()`` before any staged folder is moved into place, until it is removed.

    An exception ``check`` raises fails the folder as one of the writing block would (it is kept
    as ``NAME.failed/``). For a signal whose exception was raised where Python only reports it
    and goes on (in a finalizer or a weak-reference callback): the command line adds a check
    that raises the signal's exception, so an interrupted run is never published as complete.

    Parameters
    ----------
    check : callable
        ``check()``, raising to refuse the publication.
    """
    _PUBLISHING_CHECKS.append(check)


def remove_publishing_check(check: Callable[[], None]) -> None:
    """Remove a check of :func:`add_publishing_check` (nothing if it is not there).

    Parameters
    ----------
    check : callable
        The check added.
    """
    if check in _PUBLISHING_CHECKS:
        _PUBLISHING_CHECKS.remove(check)


@contextlib.contextmanager
def staged_output_folder(target: str | Path, *, kind: str, config_text: str) -> Iterator[Path]:
    """Give a staging folder to write into; move it to ``target`` when the block ends well.

    Parameters
    ----------
    target : str or Path
        The output folder (``--out``), checked by :func:`check_output_folder`.
    kind : str
        What is written, recorded in the manifest.
    config_text : str
        The configuration of the run; its hash is recorded in the manifest.

    Yields
    ------
    Path
        The staging folder; the block writes every output there.

    Raises
    ------
    OutputError
        The target is refused (:func:`check_output_folder`), or the disk is full or not
        writable while writing: the message names the target; nothing of it was changed and
        the staging folder is removed. Any other error leaves ``NAME.failed/``.
    """
    folder = check_output_folder(target)
    _remove_stale_staging(folder)
    staging = folder.parent / f".{folder.name}{_PARTIAL}{os.getpid()}"
    shutil.rmtree(staging, ignore_errors=True)
    try:
        staging.mkdir()
    except OSError as error:
        raise _output_error(target, error) from error
    run_id = f"{time.strftime('%Y%m%dT%H%M%SZ', time.gmtime())}-{os.getpid()}"
    identity = {"kind": kind, "run_id": run_id, "config_hash": config_sha256(config_text)}
    try:
        yield staging
        for check in list(_PUBLISHING_CHECKS):
            check()
        _finish(staging, folder, identity)
    except OSError as error:
        # A full or read-only disk: keeping a part would only fill it more.
        shutil.rmtree(staging, ignore_errors=True)
        if isinstance(error, OutputError):
            raise
        raise _output_error(target, error) from error
    except BaseException as error:
        _keep_failed(staging, folder, identity, error)
        raise


def _finish(staging: Path, folder: Path, identity: dict) -> None:
    """Write the manifest of a complete run and move the staging folder into place."""
    manifest = folder_manifest(staging, **identity) | {"status": "complete"}
    write_text_atomic(staging / MANIFEST, json.dumps(manifest, indent=1) + "\n")
    _replace_folder(staging, folder)


def _replace_folder(source: Path, folder: Path) -> None:
    """Move ``source`` to ``folder``, replacing a previous run's folder as one rename."""
    if folder.exists():
        retired = folder.parent / f".{folder.name}.retired-{os.getpid()}"
        shutil.rmtree(retired, ignore_errors=True)
        os.replace(folder, retired)
        os.replace(source, folder)
        shutil.rmtree(retired, ignore_errors=True)
    else:
        os.replace(source, folder)


def _keep_failed(staging: Path, folder: Path, identity: dict, error: BaseException) -> None:
    """Keep a failed run's files in ``NAME.failed/`` with a manifest saying so; best effort."""
    failed = folder.parent / f"{folder.name}.failed"
    try:
        if not any(staging.iterdir()):
            shutil.rmtree(staging)
            return
        manifest = folder_manifest(staging, **identity) | {
            "status": "failed",
            "error": f"{type(error).__name__}: {error}",
        }
        write_text_atomic(staging / MANIFEST, json.dumps(manifest, indent=1) + "\n")
        _replace_folder(staging, failed)
        _log.warning("the run failed: what it wrote is kept in %s (not in %s)", failed, folder)
    except OSError:
        shutil.rmtree(staging, ignore_errors=True)


def _remove_stale_staging(folder: Path) -> None:
    """Remove staging folders of runs into ``folder`` whose process is gone (killed runs)."""
    for stale in folder.parent.glob(f".{folder.name}{_PARTIAL}*"):
        pid = stale.name.rpartition(_PARTIAL)[2]
        if not pid.isdigit() or not _process_alive(int(pid)):
            shutil.rmtree(stale, ignore_errors=True)


def _process_alive(pid: int) -> bool:
    """Whether a process of this id runs (signal 0 probes without sending)."""
    if pid == os.getpid():
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _output_error(target: str | Path, error: OSError) -> OutputError:
    """An :class:`OutputError` naming the target for an operating-system error while writing."""
    if error.errno == errno.ENOSPC:
        why = "no space left on the device"
    elif error.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        why = "permission denied"
    else:
        why = error.strerror or str(error)
    return OutputError(
        f"--out {target}: writing {error.filename or 'the outputs'} failed ({why}); "
        f"{target} was left as it was"
    )
