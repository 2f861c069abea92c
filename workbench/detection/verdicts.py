"""Detection verdicts: the residual against a threshold, collision by collision (paper Section IV).

A collision on axis j over [start, start + duration) is detected when |r_j| exceeds the threshold
on some sample of that window; the delay is the time from its start to the first such sample.
A false alarm is an excursion |r_j| > threshold outside every collision window of axis j; the
minimum detectable collision amplitude along the trajectory is the threshold itself (reported
per collision as its median over the window). Note that a step collision can be detected below
that amplitude: at its onset the filtered acceleration lags the jump it causes and the residual
overshoots for a few samples.

Beside the adaptive threshold (the envelopes' sum), the best constant per-axis threshold is the
largest |r_j| of the collision-free run: the smallest static setting without false alarms there.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import pandas as pd


@dataclass(frozen=True)
class Collision:
    """An external torque: ``amplitude`` N·m on ``axis`` (1-based) for ``duration`` s.

    Parameters
    ----------
    axis : int
        Axis j, 1-based.
    amplitude : float
        Joint torque (N·m).
    start : float
        Start time (s).
    duration : float
        Length of the window (s).
    """

    axis: int
    amplitude: float
    start: float
    duration: float

    def window(self, timepts: np.ndarray) -> np.ndarray:
        """Boolean mask of the samples start ≤ t_k < start + duration (1e-9 step tolerance).

        Parameters
        ----------
        timepts : numpy.ndarray
            (N,) uniform sample times (s), N ≥ 2.

        Returns
        -------
        numpy.ndarray
            (N,) mask.
        """
        ts = timepts[1] - timepts[0]
        return (timepts >= self.start - 1e-9 * ts) & (
            timepts < self.start + self.duration - 1e-9 * ts
        )


def paper_collisions(
    n: int,
    *,
    amplitude: float = 1.0,
    duration: float = 0.5,
    first: float = 1.0,
    spacing: float = 1.5,
) -> tuple[Collision, ...]:
    """The paper's scenario: ``amplitude`` N·m for ``duration`` s on each axis in turn.

    Parameters
    ----------
    n : int
        Number of axes.
    amplitude : float
        Torque (N·m), 1 in the paper.
    duration : float
        Length of each collision (s), 0.5 in the paper.
    first : float
        Start of the collision on axis 1 (s).
    spacing : float
        Time between the starts of consecutive axes (s).

    Returns
    -------
    tuple of Collision
        One collision per axis.
    """
    return tuple(
        Collision(axis=j + 1, amplitude=amplitude, start=first + j * spacing, duration=duration)
        for j in range(n)
    )


@dataclass(frozen=True)
class DetectionVerdict:
    """Per-collision verdicts and per-axis false alarms.

    Parameters
    ----------
    rows : tuple of dict
        One per collision: ``axis, amplitude, threshold_at_collision`` (at its first sample),
        ``threshold_max`` (over its window), ``detected``, ``samples_beyond`` (samples of the
        window where |r| exceeds the threshold), ``delay_s, false_alarms`` (excursions
        outside the axis's collisions), ``min_detectable`` (the median threshold over the
        window: the amplitude that stands above the threshold for half of it) and
        ``static_min_detectable``.
    """

    rows: tuple[dict, ...]

    @cached_property
    def table(self) -> pd.DataFrame:
        """The rows as a table, made when first asked for (the comparison reads the rows).

        Returns
        -------
        pandas.DataFrame
            One row per collision, the columns of :attr:`rows`.
        """
        return pd.DataFrame(list(self.rows))

    def to_frame(self) -> pd.DataFrame:
        """The verdict table.

        Returns
        -------
        pandas.DataFrame
            A copy of :attr:`table`.
        """
        return self.table.copy()


def count_excursions(mask: np.ndarray) -> int:
    """Number of runs of consecutive True samples in a boolean array.

    Parameters
    ----------
    mask : numpy.ndarray
        (N,) boolean samples.

    Returns
    -------
    int
        The number of excursions.
    """
    mask = np.asarray(mask, dtype=bool)
    return int(np.count_nonzero(mask[1:] & ~mask[:-1]) + (1 if mask.size and mask[0] else 0))


def static_thresholds(free_residual: np.ndarray, *, skip: int = 0) -> np.ndarray:
    """Best constant thresholds: max |r_j| of a collision-free run.

    Parameters
    ----------
    free_residual : numpy.ndarray
        (N, n) residual of the collision-free run (N·m).
    skip : int
        Samples left out at the start.

    Returns
    -------
    numpy.ndarray
        (n,) thresholds (N·m).
    """
    return np.max(np.abs(free_residual[skip:]), axis=0)


def detect(
    timepts: np.ndarray,
    residual: np.ndarray,
    threshold: np.ndarray,
    collisions: Sequence[Collision],
    *,
    static: np.ndarray | None = None,
    skip: int = 0,
) -> DetectionVerdict:
    """Verdicts of a residual (N, n) against a threshold (N, n) or (n,) for scheduled collisions.

    Parameters
    ----------
    timepts : numpy.ndarray
        (N,) sample times (s).
    residual : numpy.ndarray
        (N, n) residual r (16).
    threshold : numpy.ndarray
        (N, n) adaptive threshold, or (n,) constant.
    collisions : sequence of Collision
        The scheduled external torques.
    static : numpy.ndarray, optional
        (n,) static thresholds of the collision-free run, reported beside.
    skip : int
        Samples at the start left out of the false-alarm count (filters settling).

    Returns
    -------
    DetectionVerdict
        One row per collision (see :class:`DetectionVerdict`).
    """
    threshold = np.broadcast_to(threshold, residual.shape)
    alarm = np.abs(residual) > threshold
    alarm[:skip] = False
    windows = [collision.window(timepts) for collision in collisions]
    on_axis: dict[int, np.ndarray] = {}  # every collision window of an axis
    for collision, window in zip(collisions, windows, strict=True):
        others = on_axis.get(collision.axis)
        on_axis[collision.axis] = window.copy() if others is None else others | window
    rows = []
    for collision, window in zip(collisions, windows, strict=True):
        j = collision.axis - 1
        hits = np.flatnonzero(alarm[:, j] & window)
        inside = threshold[window, j]
        rows.append(
            {
                "axis": collision.axis,
                "amplitude": collision.amplitude,
                "threshold_at_collision": float(inside[0]),
                "threshold_max": float(np.max(inside)),
                "detected": bool(hits.size),
                "samples_beyond": int(hits.size),
                "delay_s": float(timepts[hits[0]] - collision.start) if hits.size else np.nan,
                "false_alarms": count_excursions(alarm[:, j] & ~on_axis[collision.axis]),
                "min_detectable": float(np.median(inside)),
                "static_min_detectable": np.nan if static is None else float(static[j]),
            }
        )
    return DetectionVerdict(tuple(rows))
