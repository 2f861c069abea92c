"""Output folders of the commands, checked before any work starts."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from filters.errors import ConfigError


def check_out_folder(path: str | os.PathLike, *, option: str = "--out") -> Path:
    """Refuse an output folder that is a file or cannot be written, before the work starts.

    Nothing is created: the folder, or when it does not exist yet its nearest existing parent,
    must be a folder in which a file can be created (tried with a temporary file, removed at
    once, because permission bits do not tell for every user and file system).

    Parameters
    ----------
    path : str or os.PathLike
        The output folder.
    option : str
        The option that named it, for the message.

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    ConfigError
        When the path (or a parent) is a file, or no file can be created there; the message
        names the option, the path and the reason.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ConfigError(f"{option} {path}: is a file, not a folder; give a folder")
    existing = path
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise ConfigError(f"{option} {path}: {existing} is a file, not a folder")
    try:
        handle, probe = tempfile.mkstemp(dir=existing, prefix=".write-test-")
    except OSError as error:
        where = "" if existing == path else f" (its parent {existing})"
        raise ConfigError(
            f"{option} {path}: cannot write there{where}: {error.strerror}; give a writable folder"
        ) from None
    os.close(handle)
    os.unlink(probe)
    return path
