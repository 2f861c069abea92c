"""Atomic file output of the report folder: a reader never sees a half-written file.

Each file is written to a temporary file in its own folder and moved over the target with
:func:`os.replace`, which is atomic on one file system; the temporary file is removed on failure.
"""

from __future__ import annotations

import os
import re
import tempfile
from pathlib import Path

import pandas as pd

from filters.errors import ConfigError

FILE_MODE = 0o644
"""Permissions of written files: readable by all, writable by the owner."""

_SAFE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")


def check_file_stem(name: str, *, what: str = "file name") -> str:
    """Return ``name`` after checking it is a plain file stem (letters, digits, ``_ . -``).

    Parameters
    ----------
    name : str
        A figure or table name such as ``"bode"``; no folder separators.
    what : str, optional
        What the name is, quoted in the error message.

    Returns
    -------
    str

    Raises
    ------
    ConfigError
        If the name is empty, starts with a dot or holds another character.
    """
    if not isinstance(name, str) or _SAFE_NAME.fullmatch(name) is None:
        raise ConfigError(
            f"{what} {name!r}: use letters, digits, '_', '.' and '-' only, not starting with '.'"
        )
    return name


def write_bytes_atomic(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically, creating the parent folder if needed.

    Parameters
    ----------
    path : str or Path
        The target file; replaced if it exists.
    data : bytes
        The whole content.

    Returns
    -------
    Path
        ``path`` as a :class:`~pathlib.Path`.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(
        dir=target.parent, prefix=f".{target.name}.", suffix=".tmp"
    )
    try:
        with os.fdopen(handle, "wb") as stream:
            stream.write(data)
            stream.flush()
            os.fsync(stream.fileno())
        # mkstemp creates the file private (0600); a report is meant to be shared.
        os.chmod(temporary, FILE_MODE)
        os.replace(temporary, target)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return target


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` as UTF-8 to ``path`` atomically (see :func:`write_bytes_atomic`).

    Parameters
    ----------
    path : str or Path
        The target file; replaced if it exists.
    text : str
        The whole content.

    Returns
    -------
    Path
        ``path`` as a :class:`~pathlib.Path`.
    """
    return write_bytes_atomic(path, text.encode("utf-8"))


def write_table_csv(frame: pd.DataFrame, out_dir: str | Path, name: str) -> Path:
    """Write ``frame`` to ``out_dir/tables/NAME.csv`` atomically, at full float precision.

    Parameters
    ----------
    frame : DataFrame
        The table; its index is written as the first column(s) when it is named.
    out_dir : str or Path
        The report folder.
    name : str
        The table's file stem, e.g. ``"noise_gains"``.

    Returns
    -------
    Path
        The CSV file.

    Raises
    ------
    ConfigError
        If ``name`` is not a plain file stem.
    """
    stem = check_file_stem(name, what="table name")
    has_index = any(level is not None for level in frame.index.names)
    text = frame.to_csv(index=has_index, lineterminator="\n")
    return write_text_atomic(Path(out_dir) / "tables" / f"{stem}.csv", text)
