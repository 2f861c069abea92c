"""The settings every detector's analysis shares, built once by the study or a campaign run."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from filters.errors import ConfigError

BoundsSource = Literal["estimated", "reference", "motion", "limits", "axes"]


@dataclass(frozen=True)
class AnalysisSettings:
    """How a detector's residual and envelopes are evaluated on a record.

    Built once from a study configuration (:meth:`workbench.study.config.StudyConfig.analysis`)
    or a campaign run, and passed down: no layer below the study reads a whole configuration.

    Parameters
    ----------
    ts : float
        Sampling time T_s (s) of the record, the filters and the observers.
    settle_samples : int
        Samples left out at the start (the filters' and the controller's transient).
    bounds_from : {"estimated", "reference", "motion", "limits", "axes"}
        Where v_max, a_max of the bounds A_d, A_dd come from
        (:func:`workbench.detection.bounds.motion_bounds`); ``"limits"`` and ``"axes"`` take
        the fixed ``v_max``, ``a_max`` below (causal: the online detector's choice too).
    kappa : float
        Encoder resolution κ (rad) of the joint and motor encoders; position noise κ²/12 (24).
    k : float
        Coverage factor of the envelopes (3 in the paper).
    monte_carlo_draws : int
        Draws of δχ ~ N(0, Σ_χ*) for the coverage of the parametric envelope.
    seed : int
        Root of every random draw (each derives its own from this and its label).
    v_max : tuple of float
        Fixed velocity bounds per axis (rad/s) of ``"limits"`` and ``"axes"``.
    a_max : tuple of float
        Fixed acceleration bounds per axis (rad/s²) of ``"limits"`` and ``"axes"``.
    """

    ts: float
    settle_samples: int
    bounds_from: BoundsSource
    kappa: float
    k: float
    monte_carlo_draws: int
    seed: int
    v_max: tuple[float, ...] = ()
    a_max: tuple[float, ...] = ()

    def fixed_bounds(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """The fixed v_max, a_max of ``"limits"`` and ``"axes"``, checked against n axes.

        Parameters
        ----------
        n : int
            Number of axes.

        Returns
        -------
        tuple of numpy.ndarray
            (v_max, a_max), each (n,).

        Raises
        ------
        ConfigError
            When they do not hold n values each.
        """
        if len(self.v_max) != n or len(self.a_max) != n:
            raise ConfigError(
                f"bounds_from = {self.bounds_from!r}: v_max {list(self.v_max)} and a_max "
                f"{list(self.a_max)} must hold one value per axis ({n})"
            )
        return np.asarray(self.v_max, dtype=float), np.asarray(self.a_max, dtype=float)

    @property
    def window(self) -> slice:
        """The samples after the settle time."""
        return slice(self.settle_samples, None)


def settle_samples(settle_time: float, ts: float) -> int:
    """Samples in ``settle_time`` at the sampling time ``ts``, rounded.

    Parameters
    ----------
    settle_time : float
        Time left out at the start (s).
    ts : float
        Sampling time (s).

    Returns
    -------
    int
        round(settle_time/ts).
    """
    return round(settle_time / ts)
