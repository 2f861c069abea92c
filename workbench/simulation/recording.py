"""The signals of a closed-loop run, as a frozen record with a DataFrame view and file output.

Columns (design.md): ``t``, and per axis j = 1…n ``q_ref{j}``, ``q{j}``, ``qd{j}``, ``qdd{j}``
(true, from the plant), ``q_meas{j}`` (quantized), ``theta{j}``, ``theta_meas{j}`` (elastic),
``tau_m{j}``, ``tau_ext{j}``.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, Protocol

import numpy as np
import pandas as pd

from filters.errors import ConfigError

FileFormat = Literal["parquet", "csv"]
BLOCK_ORDER = (
    "q_ref",
    "q",
    "qd",
    "qdd",
    "q_meas",
    "theta",
    "thetad",
    "thetadd",
    "theta_meas",
    "tau_m",
    "tau_ext",
)


class Recording(Protocol):
    """The signals a detector reads: the encoders, the motor torque and, in simulation, the truth.

    A :class:`ClosedLoopResult`, or measured data with the same names.

    Attributes
    ----------
    timepts : numpy.ndarray
        (N,) t_k (s).
    q_meas, theta_meas : numpy.ndarray
        (N, n) quantized joint (and, elastic, motor) positions (rad).
    tau_m : numpy.ndarray
        (N, n) motor torque (N·m).
    q_ref, q, qd, qdd, theta, thetad, thetadd, tau_ext : numpy.ndarray or None
        The reference and the plant's motion and external torque (simulation only).
    """

    timepts: np.ndarray
    q_meas: np.ndarray
    theta_meas: np.ndarray | None
    tau_m: np.ndarray
    q_ref: np.ndarray | None
    q: np.ndarray | None
    qd: np.ndarray | None
    qdd: np.ndarray | None
    theta: np.ndarray | None
    thetad: np.ndarray | None
    thetadd: np.ndarray | None
    tau_ext: np.ndarray | None


def frame_from_blocks(timepts: np.ndarray, blocks: Mapping[str, np.ndarray | None]) -> pd.DataFrame:
    """One table of (N, n) signal blocks: column ``t``, then ``{prefix}{j}`` (j = 1…n) per block.

    Parameters
    ----------
    timepts : numpy.ndarray
        (N,) time (s).
    blocks : mapping
        Column prefix → (N, n) array, in column order; None blocks are left out.

    Returns
    -------
    pandas.DataFrame
    """
    columns = {"t": timepts}
    for prefix, values in blocks.items():
        if values is not None:
            columns.update({f"{prefix}{j + 1}": values[:, j] for j in range(values.shape[1])})
    return pd.DataFrame(columns)


@dataclass(frozen=True)
class ClosedLoopResult:
    """Recorded signals on the grid t_k = t0 + k·ts.

    Parameters
    ----------
    timepts : numpy.ndarray
        (N,) t_k (s).
    q_ref : numpy.ndarray
        (N, n) reference position (rad).
    q : numpy.ndarray
        (N, n) plant position (rad).
    qd : numpy.ndarray
        (N, n) plant velocity (rad/s).
    qdd : numpy.ndarray
        (N, n) plant acceleration under τ_k (rad/s²).
    q_meas : numpy.ndarray
        (N, n) quantized joint position (rad).
    tau_m : numpy.ndarray
        (N, n) motor torque sent to the plant, with noise if any (N·m).
    tau_ext : numpy.ndarray
        (N, n) external torque (N·m).
    theta : numpy.ndarray or None
        (N, n) motor position (rad), elastic plants.
    theta_meas : numpy.ndarray or None
        (N, n) quantized motor position (rad), elastic plants.
    ts : float
        Sampling time (s).
    thetad : numpy.ndarray or None
        (N, n) motor velocity (rad/s), elastic plants; columns ``thetad{j}``.
    thetadd : numpy.ndarray or None
        (N, n) motor acceleration (rad/s²), elastic plants; columns ``thetadd{j}``.
    """

    timepts: np.ndarray
    q_ref: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    q_meas: np.ndarray
    tau_m: np.ndarray
    tau_ext: np.ndarray
    theta: np.ndarray | None
    theta_meas: np.ndarray | None
    ts: float
    thetad: np.ndarray | None = None
    thetadd: np.ndarray | None = None

    @property
    def n(self) -> int:
        """Number of axes."""
        return self.q.shape[1]

    def tracking_error(self, *, after: float = 0.0) -> np.ndarray:
        """Largest tracking error |q_ref − q| per axis over t ≥ ``after``.

        Parameters
        ----------
        after : float
            Start of the window (s), to leave out the start-up.

        Returns
        -------
        numpy.ndarray
            (n,) max error per axis (rad).
        """
        keep = self.timepts >= after
        return np.abs(self.q_ref[keep] - self.q[keep]).max(axis=0)

    def to_frame(self) -> pd.DataFrame:
        """The signals as one DataFrame with the columns of the module docstring.

        Returns
        -------
        pandas.DataFrame
            Column ``t``, then ``{signal}{j}`` per signal and axis; absent signals left out.
        """
        return frame_from_blocks(self.timepts, {name: getattr(self, name) for name in BLOCK_ORDER})

    def save(self, path: str | os.PathLike, *, file_format: FileFormat | None = None) -> Path:
        """Write :meth:`to_frame` as Parquet or CSV, atomically (see :func:`save_frame`).

        Parameters
        ----------
        path : str or os.PathLike
            Target file.
        file_format : {"parquet", "csv"}, optional
            Format; by default from the suffix of ``path``.

        Returns
        -------
        pathlib.Path
            The written file.
        """
        return save_frame(self.to_frame(), path, file_format=file_format)


def save_frame(
    frame: pd.DataFrame,
    path: str | os.PathLike,
    *,
    file_format: FileFormat | None = None,
    compression: str = "snappy",
) -> Path:
    """Write ``frame`` to a temporary file in the target folder, then rename it into place.

    Parameters
    ----------
    frame : pandas.DataFrame
        The table, written without its index (CSV with 17 significant digits).
    path : str or os.PathLike
        Target file; its folder is created.
    file_format : {"parquet", "csv"}, optional
        Format; by default from the suffix of ``path``.
    compression : str, optional
        Parquet's codec (pyarrow's names: ``"snappy"``, ``"zstd"`` …).

    Returns
    -------
    pathlib.Path
        The written file.

    Raises
    ------
    ConfigError
        When the format is neither given nor implied by a ``.parquet``/``.csv`` suffix.
    """
    path = Path(path)
    file_format = file_format or {".parquet": "parquet", ".csv": "csv"}.get(path.suffix)
    if file_format not in ("parquet", "csv"):
        raise ConfigError(f"{path}: format must be 'parquet' or 'csv' (or a .parquet/.csv name)")
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    os.close(handle)
    os.chmod(temporary, 0o644)  # mkstemp's 0600 would make results unreadable to others
    try:
        if file_format == "parquet":
            frame.to_parquet(temporary, index=False, compression=compression)
        else:
            frame.to_csv(temporary, index=False, float_format="%.17g")
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return path
