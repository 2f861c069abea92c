"""What a study writes besides its tables: the signals, compact.

The co-simulated records hold everything the tables are computed from; with the collision
run's residual they are written by default. Every other run's residual, error terms and
envelopes are written on request (``--signals all``): on the default study they are twenty
files of about 2 MB. Floats that need no more than float32's precision are stored so, and the
Parquet files are zstd-compressed.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import TYPE_CHECKING

import pandas as pd

from workbench.simulation.recording import save_frame

if TYPE_CHECKING:
    from workbench.study.result import StudyResult

POSITIONS = re.compile(r"(t|q|q_ref|q_meas|theta|theta_meas)\d*")
"""Signal columns kept in float64: time and positions (multiples of κ to the last bit)."""


def compact_signals(frame: pd.DataFrame) -> pd.DataFrame:
    """The signals with every float column but time and positions in float32.

    Torques, velocities, accelerations, residuals and envelopes need no more than float32's
    7 significant digits (their noise is at the 4th); positions stay float64 so that the
    quantized encoder readings remain exact multiples of κ.

    Parameters
    ----------
    frame : pandas.DataFrame
        A record or a run's signals.

    Returns
    -------
    pandas.DataFrame
    """
    narrow = {
        name: "float32"
        for name, kind in frame.dtypes.items()
        if kind == "float64" and not POSITIONS.fullmatch(str(name))
    }
    return frame.astype(narrow)


def save_signals(result: StudyResult, folder: Path, *, every_run: bool) -> None:
    """Write the co-simulated records and the collision run's residual as Parquet.

    Float32 where :func:`compact_signals` allows, zstd-compressed; ``every_run`` adds every
    other run's.

    Parameters
    ----------
    result : StudyResult
        The study.
    folder : pathlib.Path
        ``signals/``.
    every_run : bool
        Also each collision-free run's residual, error terms and envelopes (about 2 MB each on
        a 6-axis, 10 s run).
    """
    for label, record in result.records.items():
        frame = compact_signals(record.to_frame())
        save_frame(frame, folder / f"record_{label}.parquet", compression="zstd")
    runs = (*result.runs, result.collision_run) if every_run else (result.collision_run,)
    for run in runs:
        frame = compact_signals(run.signals())
        save_frame(frame, folder / f"residual_{run.label}.parquet", compression="zstd")
