"""Sampled trajectories: the record every trajectory generator returns."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class TrajectorySamples:
    """A trajectory sampled on a time grid.

    Parameters
    ----------
    timepts : numpy.ndarray
        (N,) times (s).
    q, qd, qdd : numpy.ndarray
        (N, n) positions (rad), velocities (rad/s), accelerations (rad/s²).
    """

    timepts: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
