"""Recorded data for the identification: the signals it needs, from a co-simulation or a file.

A data file (CSV or Parquet) has design.md's column names: ``t``, and per axis ``q_meas{j}``
(or ``q{j}``), ``tau_m{j}`` and, for the elastic model, ``theta_meas{j}`` (or ``theta{j}``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from filters.errors import ConfigError
from identification.observation import IdentificationError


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


def read_recording(path: str | Path, *, n: int, elastic: bool = False) -> Recording:
    """Read recorded signals from a CSV or Parquet file with design.md's column names.

    Needs ``t``, per axis j = 1…n ``q_meas{j}`` (or ``q{j}``) and ``tau_m{j}``, and for the
    elastic model ``theta_meas{j}`` (or ``theta{j}``).

    Parameters
    ----------
    path : str or pathlib.Path
        A ``.csv`` or ``.parquet`` file.
    n : int
        Number of axes.
    elastic : bool
        Also read the motor encoders.

    Returns
    -------
    Recording
        The signals, ``source`` the file's path.

    Raises
    ------
    ConfigError
        When the file cannot be read or its suffix is neither .csv nor .parquet.
    IdentificationError
        When columns are missing (the message names the file and lists every missing column) or
        values are NaN or infinite.
    """
    path = Path(path)
    frame = _read_frame(path)
    missing = [] if "t" in frame.columns else ["t"]
    blocks = [("q_meas", "q"), ("tau_m", None)] + ([("theta_meas", "theta")] if elastic else [])
    arrays = {}
    for preferred, fallback in blocks:
        names = []
        for j in range(1, n + 1):
            for name in (preferred, fallback):
                if name is not None and f"{name}{j}" in frame.columns:
                    names.append(f"{name}{j}")
                    break
            else:
                missing.append(f"{preferred}{j}" + (f" (or {fallback}{j})" if fallback else ""))
        arrays[preferred] = names
    if missing:
        raise IdentificationError(f"{path}: missing columns {', '.join(missing)}")
    used = ["t"] + [name for names in arrays.values() for name in names]
    values = frame[used].to_numpy(dtype=float)
    bad = ~np.isfinite(values)
    if bad.any():
        rows, columns = np.nonzero(bad)
        where = ", ".join(
            f"row {r} column {used[c]}" for r, c in zip(rows[:5], columns[:5], strict=True)
        )
        raise IdentificationError(
            f"{path}: {len(np.unique(rows))} rows hold NaN or Inf ({where}"
            f"{' …' if rows.size > 5 else ''})"
        )
    return Recording(
        timepts=frame["t"].to_numpy(dtype=float),
        q=frame[arrays["q_meas"]].to_numpy(dtype=float),
        tau_m=frame[arrays["tau_m"]].to_numpy(dtype=float),
        theta=frame[arrays["theta_meas"]].to_numpy(dtype=float) if elastic else None,
        frame=frame,
        source=str(path),
    )


def _read_frame(path: Path) -> pd.DataFrame:
    try:
        if path.suffix == ".parquet":
            return pd.read_parquet(path)
        if path.suffix == ".csv":
            return pd.read_csv(path)
    except (OSError, ValueError) as error:
        raise ConfigError(f"{path}: cannot read the data file ({error})") from error
    raise ConfigError(f"{path}: data files must be .csv or .parquet")
