"""A recorded log read in chunks, with the checks of ``identify --data``'s reader.

The columns are design.md's (:mod:`workbench.identify.data`): ``t`` in seconds and per axis
``q_meas{j}`` (or ``q{j}``), ``tau_m{j}`` and, elastic, ``theta_meas{j}`` (or ``theta{j}``).
Each chunk goes through the identify reader's own checks — missing columns (all listed), text
or empty cells, NaN or Inf, ``t`` not strictly increasing, not uniform, not in seconds — with
the rows counted from the file's start, and the sampling time must be the detector's. Only the
columns used are read, a chunk at a time: memory follows the chunk, not the log.
"""

from __future__ import annotations

import csv
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from filters.errors import ConfigError
from workbench.identify.data import (
    UNIFORM_TOLERANCE,
    DataFileError,
    _check_time,
    _columns,
    _numeric,
    _where,
    check_header,
)

DEFAULT_CHUNK = 50_000
"""Rows per chunk: a few MB of columns, and long enough for the compiled model's batch calls."""


@dataclass(frozen=True)
class LogChunk:
    """One chunk of a log.

    Parameters
    ----------
    start : int
        Row of the file of its first sample (from 0 after the header).
    timepts : numpy.ndarray
        (N,) times (s).
    q_meas : numpy.ndarray
        (N, n) joint encoders (rad).
    tau_m : numpy.ndarray
        (N, n) motor torques (N·m).
    theta_meas : numpy.ndarray or None
        (N, n) motor encoders (rad), elastic models.
    """

    start: int
    timepts: np.ndarray
    q_meas: np.ndarray
    tau_m: np.ndarray
    theta_meas: np.ndarray | None


def _header(path: Path) -> list[str]:
    if path.suffix == ".parquet":
        try:
            names = pq.ParquetFile(path).schema_arrow.names
        except OSError as error:
            raise ConfigError(f"{path}: cannot read the log ({error})") from None
        except ValueError as error:
            reason = " ".join(str(error).split())
            raise DataFileError(f"{path}: not a readable data file ({reason})") from None
    else:
        try:
            with path.open(encoding="utf-8", newline="") as handle:
                names = next(csv.reader(handle), [])
        except UnicodeDecodeError as error:
            raise DataFileError(
                f"{path}: not UTF-8 text: byte 0x{error.object[error.start]:02x} in the header; "
                "save the file as UTF-8"
            ) from None
    check_header(path, names)
    return names


def _frames(path: Path, used: list[str], chunk: int) -> Iterator[pd.DataFrame]:
    if path.suffix == ".parquet":
        yield from _parquet_frames(pq.ParquetFile(path), used, chunk)
        return
    try:
        reader = pd.read_csv(path, usecols=used, chunksize=chunk, encoding="utf-8")
        yield from reader
    except UnicodeDecodeError as error:
        raise DataFileError(f"{path}: not UTF-8 text ({error.reason}); save it as UTF-8") from None
    except pd.errors.ParserError as error:
        reason = " ".join(str(error).split())
        raise DataFileError(f"{path}: not a table of comma-separated values ({reason})") from None


def _parquet_frames(file: pq.ParquetFile, used: list[str], chunk: int) -> Iterator[pd.DataFrame]:
    """``chunk`` rows at a time, one row group's batches after another.

    One batch iterator per row group: a single iterator over the whole file keeps buffers of the
    row groups it has passed (its allocation grows with the log, not the chunk).
    """
    pending, rows = [], 0
    for group in range(file.metadata.num_row_groups):
        for batch in file.iter_batches(batch_size=chunk, row_groups=[group], columns=used):
            pending.append(batch)
            rows += batch.num_rows
            while rows >= chunk:
                table = pa.Table.from_batches(pending)
                yield table.slice(0, chunk).to_pandas()
                rest = table.slice(chunk)
                pending, rows = rest.to_batches(), rest.num_rows
    if rows:
        yield pa.Table.from_batches(pending).to_pandas()


def read_log_chunks(
    path: str | Path, *, n: int, elastic: bool, ts: float, chunk: int = DEFAULT_CHUNK
) -> Iterator[LogChunk]:
    """The log's samples, chunk by chunk, each checked (module docstring).

    Parameters
    ----------
    path : str or pathlib.Path
        A ``.csv`` (UTF-8) or ``.parquet`` file.
    n : int
        Number of axes.
    elastic : bool
        Also the motor encoders.
    ts : float
        The detector's sampling time (s): the log's must be it.
    chunk : int
        Rows per chunk.

    Yields
    ------
    LogChunk
        The next rows.

    Raises
    ------
    ConfigError
        A file that cannot be read or whose suffix is neither .csv nor .parquet.
    DataFileError
        As ``identify --data``'s reader, naming the file, the column and the row; also a
        sampling time other than ``ts``.
    """
    path = Path(path)
    if path.suffix not in (".csv", ".parquet"):
        raise ConfigError(f"{path}: logs must be .csv or .parquet")
    if not path.is_file():
        raise ConfigError(f"{path}: cannot read the log (no such file)")
    columns = _columns(pd.DataFrame(columns=_header(path)), path, n=n, elastic=elastic)
    used = ["t"] + [name for names in columns.values() for name in names]
    start, last = 0, None
    for frame in _frames(path, used, chunk):
        if len(frame) == 0:
            continue
        values = _numeric(frame, used, path, offset=start)
        _check_chunk_time(values[:, 0], last, start, path, ts)
        blocks = np.split(values[:, 1:], np.cumsum([len(v) for v in columns.values()])[:-1], 1)
        yield LogChunk(start, values[:, 0], blocks[0], blocks[1], blocks[2] if elastic else None)
        start, last = start + len(frame), values[-1, 0]
    if start == 0:
        raise DataFileError(f"{path}: no data rows after the header")
    if start < 2:
        raise DataFileError(f"{path}: column t: 1 row; at least 2 samples are needed")


def _check_chunk_time(t: np.ndarray, last: float | None, start: int, path: Path, ts: float):
    """The identify reader's time checks across the chunk boundary, then the step against ts."""
    joined = t if last is None else np.concatenate([[last], t])
    if joined.size < 2:
        return
    _check_time(joined, path, offset=start - (0 if last is None else 1))
    steps = np.diff(joined)
    off = np.flatnonzero(np.abs(steps - ts) > UNIFORM_TOLERANCE * ts)
    if off.size:
        k = int(off[0]) + 1
        row = start - (0 if last is None else 1) + k
        raise DataFileError(
            f"{path}: column t advances by {steps[k - 1]:g} s at {_where(path, row)}; the "
            f"detector samples at ts = {ts:g} s (detector.ts): record at its rate, or set "
            f"detector.ts = {float(np.median(steps)):g}"
        )
