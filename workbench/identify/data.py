"""Recorded data for the identification: the signals it needs, from a co-simulation or a file.

A data file (CSV or Parquet) has design.md's column names: ``t``, and per axis ``q_meas{j}``
(or ``q{j}``), ``tau_m{j}`` and, for the elastic model, ``theta_meas{j}`` (or ``theta{j}``).
Positions are in radians and ``t`` in seconds.

Every fault of a file is refused by :func:`read_recording` with one :class:`DataFileError`
line naming the file, the column and the row (rows counted from 0 after the header; CSV
messages add the file's line): a file that is not UTF-8, a duplicated column header, missing
columns, text or empty cells, NaN or Inf, a time column that is not strictly increasing or not
uniformly sampled, an implausible sampling time (``t`` in milliseconds), positions beyond the
joint limits (degrees given for radians).
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from filters.errors import ConfigError
from identification.observation import IdentificationError

PLAUSIBLE_TS = (1e-6, 0.1)
"""Sampling times (s) accepted in a data file: a robot's identification data are sampled at
1 MHz to 10 Hz; outside, ``t`` is in another unit (1 ms in milliseconds reads as 1 s)."""

LIMIT_MARGIN = 0.01
"""Fraction of a joint's range its measured positions may lie beyond the robot's limits
(encoder noise, an elastic deflection); further out the data are refused."""

UNIFORM_TOLERANCE = 1e-6
"""Relative tolerance of the sampling steps (that of
:func:`identification.conditioning.sampling_time_of`)."""

SHOWN = 5
"""Faulty cells listed in one message."""


class DataFileError(IdentificationError):
    """A data file cannot be used as it is: the message names the file, the column, the row."""


@dataclass(frozen=True)
class Recording:
    """Signals the identification needs, from a co-simulation or a file (N samples, n axes).

    Parameters
    ----------
    timepts : numpy.ndarray
        (N,) sample times (s).
    q : numpy.ndarray
        (N, n) measured joint positions (rad).
    tau_m : numpy.ndarray
        (N, n) motor torques (N·m).
    theta : numpy.ndarray or None
        (N, n) measured motor positions (rad), elastic model only.
    frame : pandas.DataFrame
        All the recorded signals (design.md's columns).
    source : str
        ``"co-simulation"`` or the file's path.
    """

    timepts: np.ndarray
    q: np.ndarray
    tau_m: np.ndarray
    theta: np.ndarray | None
    frame: pd.DataFrame
    source: str


def read_recording(
    path: str | Path, *, n: int, elastic: bool = False, q_limits: np.ndarray | None = None
) -> Recording:
    """Read recorded signals from a CSV or Parquet file with design.md's column names.

    Needs ``t`` (s), per axis j = 1…n ``q_meas{j}`` (or ``q{j}``) and ``tau_m{j}``, and for
    the elastic model ``theta_meas{j}`` (or ``theta{j}``); positions in radians.

    Parameters
    ----------
    path : str or pathlib.Path
        A ``.csv`` (UTF-8) or ``.parquet`` file.
    n : int
        Number of axes.
    elastic : bool
        Also read the motor encoders.
    q_limits : numpy.ndarray, optional
        (n, 2) joint limits (rad); positions further than :data:`LIMIT_MARGIN` of the range
        beyond them are refused. None: not checked.

    Returns
    -------
    Recording
        The signals, ``source`` the file's path.

    Raises
    ------
    ConfigError
        When the file cannot be read or its suffix is neither .csv nor .parquet.
    DataFileError
        An :class:`IdentificationError` naming the file, the column and the row: bytes that
        are not UTF-8, a duplicated header, missing columns (all listed), text or empty cells,
        NaN or Inf, a time column not strictly increasing, not uniform or in another unit than
        seconds, positions beyond the joint limits.
    """
    path = Path(path)
    frame = _read_frame(path)
    columns = _columns(frame, path, n=n, elastic=elastic)
    used = ["t"] + [name for names in columns.values() for name in names]
    values = _numeric(frame, used, path)
    _check_time(values[:, 0], path)
    arrays = {}
    start = 1
    for block, names in columns.items():
        arrays[block] = values[:, start : start + len(names)]
        start += len(names)
    if q_limits is not None:
        for block in ("q_meas", "theta_meas") if elastic else ("q_meas",):
            _check_limits(arrays[block], columns[block], np.asarray(q_limits, float), path)
    return Recording(
        timepts=values[:, 0].copy(),
        q=arrays["q_meas"],
        tau_m=arrays["tau_m"],
        theta=arrays["theta_meas"] if elastic else None,
        frame=frame,
        source=str(path),
    )


def _where(path: Path, row: int) -> str:
    """``row 40`` (and ``line 42`` of a CSV file: the header is line 1)."""
    return f"row {row} (line {row + 2})" if path.suffix == ".csv" else f"row {row}"


def _read_frame(path: Path) -> pd.DataFrame:
    if path.suffix not in (".csv", ".parquet"):
        raise ConfigError(f"{path}: data files must be .csv or .parquet")
    try:
        frame = _read_csv(path) if path.suffix == ".csv" else pd.read_parquet(path)
    except OSError as error:
        reason = error.strerror or str(error)
        raise ConfigError(f"{path}: cannot read the data file ({reason})") from None
    except ValueError as error:  # pyarrow's ArrowInvalid is a ValueError
        reason = " ".join(str(error).split())
        raise DataFileError(f"{path}: not a readable data file ({reason})") from None
    duplicated = frame.columns[frame.columns.duplicated()]
    if len(duplicated):
        raise DataFileError(f"{path}: column {duplicated[0]!r} appears twice in the header")
    return frame


def check_header(path: Path, names: list[str]) -> None:
    """Refuse a CSV header that is empty or names a column twice.

    Parameters
    ----------
    path : pathlib.Path
        The file, named in the error.
    names : list of str
        The header's column names.

    Raises
    ------
    DataFileError
        Naming the file, the column and both positions.
    """
    if not any(name.strip() for name in names):
        raise DataFileError(f"{path}: the file is empty (no header line)")
    seen: dict[str, int] = {}
    for position, name in enumerate(names, start=1):
        if name in seen:
            raise DataFileError(
                f"{path}: column {name!r} appears twice in the header (columns {seen[name]} "
                f"and {position})"
            )
        seen[name] = position


def _read_csv(path: Path) -> pd.DataFrame:
    data = path.read_bytes()
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as error:
        line = data[: error.start].count(b"\n") + 1
        raise DataFileError(
            f"{path}: not UTF-8 text: byte 0x{data[error.start]:02x} at offset {error.start} "
            f"(line {line}); save the file as UTF-8"
        ) from None
    check_header(path, next(csv.reader(io.StringIO(text)), []))
    try:
        return pd.read_csv(io.StringIO(text))
    except pd.errors.ParserError as error:
        reason = " ".join(str(error).split())
        raise DataFileError(f"{path}: not a table of comma-separated values ({reason})") from None


def _columns(frame: pd.DataFrame, path: Path, *, n: int, elastic: bool) -> dict[str, list[str]]:
    """Per block (``q_meas``, ``tau_m``, ``theta_meas``) the file's column names of axes 1…n."""
    missing = [] if "t" in frame.columns else ["t"]
    blocks = [("q_meas", "q"), ("tau_m", None)] + ([("theta_meas", "theta")] if elastic else [])
    columns = {}
    for preferred, fallback in blocks:
        names = []
        for j in range(1, n + 1):
            for name in (preferred, fallback):
                if name is not None and f"{name}{j}" in frame.columns:
                    names.append(f"{name}{j}")
                    break
            else:
                missing.append(f"{preferred}{j}" + (f" (or {fallback}{j})" if fallback else ""))
        columns[preferred] = names
    if missing:
        raise DataFileError(f"{path}: missing columns {', '.join(missing)}")
    return columns


def _numeric(frame: pd.DataFrame, used: list[str], path: Path, offset: int = 0) -> np.ndarray:
    """The ``used`` columns as floats; text cells and NaN/Inf refused with their rows (the
    frame's first row is row ``offset`` of the file: a chunk of a streamed log)."""
    if len(frame) == 0:
        raise DataFileError(f"{path}: no data rows after the header")
    for name in used:
        column = frame[name]
        if column.dtype.kind in "fiu":
            continue
        numbers = pd.to_numeric(column, errors="coerce")
        text = np.flatnonzero((numbers.isna() & column.notna()).to_numpy())
        if text.size:
            raise DataFileError(
                f"{path}: column {name}: {text.size} cells are not numbers, the first "
                f"{column.iloc[text[0]]!r} at {_where(path, offset + int(text[0]))}"
            )
    values = frame[used].apply(pd.to_numeric, errors="coerce").to_numpy(dtype=float)
    bad = ~np.isfinite(values)
    if bad.any():
        rows, cols = np.nonzero(bad)
        where = ", ".join(
            f"row {offset + r} column {used[c]}"
            for r, c in zip(rows[:SHOWN], cols[:SHOWN], strict=True)
        )
        first = _where(path, offset + int(rows[0]))
        raise DataFileError(
            f"{path}: {len(np.unique(rows))} rows hold NaN or Inf ({where}"
            f"{' …' if rows.size > SHOWN else ''}), the first at {first} (an empty cell reads "
            "as NaN)"
        )
    return values


def _check_time(t: np.ndarray, path: Path, offset: int = 0) -> None:
    """Refuse a time column that is not increasing, not uniform or not in seconds (``t[0]`` is
    row ``offset`` of the file)."""
    if t.size < 2:
        raise DataFileError(f"{path}: column t: {t.size} row; at least 2 samples are needed")
    steps = np.diff(t)
    back = np.flatnonzero(steps <= 0)
    if back.size:
        k = int(back[0]) + 1
        how = "repeats" if steps[k - 1] == 0 else "goes back to"
        raise DataFileError(
            f"{path}: column t must increase strictly: at {_where(path, offset + k)} it {how} "
            f"{float(t[k])!r} after {float(t[k - 1])!r} ({back.size} such rows)"
        )
    step = float(np.median(steps))
    low, high = PLAUSIBLE_TS
    if not low <= step <= high:
        scaled = (("milliseconds", 1e-3), ("microseconds", 1e-6))
        units = [unit for unit, factor in scaled if low <= step * factor <= high]
        unit = units[0] if step > high and units else "another unit than seconds"
        raise DataFileError(
            f"{path}: column t advances by {step:g} per sample: a sampling time of {step:g} s "
            f"is implausible (accepted {low:g} to {high:g} s); is t in {unit}? Give t in seconds"
        )
    irregular = np.flatnonzero(np.abs(steps - step) > UNIFORM_TOLERANCE * step)
    if irregular.size:
        k = int(irregular[0]) + 1
        raise DataFileError(
            f"{path}: column t is not uniformly sampled: {irregular.size} steps differ from "
            f"{step:g} s, the first at {_where(path, offset + k)} ({float(t[k])!r} after "
            f"{float(t[k - 1])!r})"
        )


def _check_limits(q: np.ndarray, names: list[str], limits: np.ndarray, path: Path) -> None:
    margin = LIMIT_MARGIN * (limits[:, 1] - limits[:, 0])
    low, high = limits[:, 0] - margin, limits[:, 1] + margin
    for j, name in enumerate(names):
        outside = np.flatnonzero((q[:, j] < low[j]) | (q[:, j] > high[j]))
        if not outside.size:
            continue
        radians = np.radians(q[:, j])
        in_degrees = bool(np.all((radians >= low[j]) & (radians <= high[j])))
        hint = "degrees given for radians? " if in_degrees else ""
        raise DataFileError(
            f"{path}: column {name}: {outside.size} of {len(q)} rows beyond the joint limits "
            f"[{limits[j, 0]:.4g}, {limits[j, 1]:.4g}] rad, the first {q[outside[0], j]:.6g} at "
            f"{_where(path, int(outside[0]))}; {hint}positions must be in radians"
        )
