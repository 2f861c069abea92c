"""Parameter uncertainty of the estimated model: U-configurations or an identification estimate.

Paper Section IV: for U1 (U2) each base parameter's relative standard deviation %σ_i is drawn
once, uniformly and independently with magnitude up to 5 % (20 %); the estimation error is one
draw δχ ~ N(0, σ²), kept for every simulation of that configuration, and χ* = χ + δχ (7).
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass

import numpy as np
import pandas as pd

from filters.errors import ConfigError
from identification.estimate import Estimate


@dataclass(frozen=True)
class UConfiguration:
    """A U-configuration of the paper: the bound on every parameter's %σ (8).

    Parameters
    ----------
    name : str
        Label (``"U1"``, ``"U2"``, …).
    max_percent : float
        %σ_i is drawn uniformly in [0, max_percent] (the paper's ±5 % and ±20 %).
    """

    name: str
    max_percent: float

    def __post_init__(self):
        if not 0.0 <= self.max_percent < 100.0 or not np.isfinite(self.max_percent):
            raise ConfigError(
                f"uncertainty {self.name!r}: max_percent = {self.max_percent} must lie in [0, 100)"
            )


def derived_seed(seed: int, label: str) -> int:
    """A seed for one named draw, derived from a study's seed and the label only.

    Never from the order of the runs or the state of a worker, so results do not depend on them.

    Parameters
    ----------
    seed : int
        The study's seed.
    label : str
        Name of the draw (``"coverage-T1_U1_D1"``).

    Returns
    -------
    int
        A 32-bit seed.
    """
    return int(np.random.SeedSequence([seed, zlib.crc32(label.encode())]).generate_state(1)[0])


U1 = UConfiguration("U1", 5.0)
U2 = UConfiguration("U2", 20.0)


@dataclass(frozen=True)
class ParameterUncertainty:
    """The estimated parameters χ* with their covariance Σ_χ*, and the truth when known.

    Parameters
    ----------
    label : str
        Where it comes from (``"U1"``, ``"estimate.json"`` …).
    names : tuple of str
        Base parameter names.
    estimate : numpy.ndarray
        (n_b,) χ*.
    covariance : numpy.ndarray
        (n_b, n_b) Σ_χ* (full, not only diagonal).
    true_values : numpy.ndarray or None
        (n_b,) χ; None for an estimate of a real robot.
    """

    label: str
    names: tuple[str, ...]
    estimate: np.ndarray
    covariance: np.ndarray
    true_values: np.ndarray | None

    @property
    def std(self) -> np.ndarray:
        """σ_χ* per parameter."""
        return np.sqrt(np.diag(self.covariance))

    @property
    def error(self) -> np.ndarray:
        """δχ = χ* − χ (7) (requires the true values)."""
        if self.true_values is None:
            raise ConfigError(f"uncertainty {self.label!r} has no true values: δχ is unknown")
        return self.estimate - self.true_values

    def to_frame(self) -> pd.DataFrame:
        """One row per parameter: χ*, σ, %σ (8) and, when known, χ and δχ (7).

        Returns
        -------
        pandas.DataFrame
            Index ``parameter``; columns ``estimate``, ``std``, ``percent_std`` and, when the
            truth is known, ``true_value``, ``error``.
        """
        frame = pd.DataFrame(
            {"estimate": self.estimate, "std": self.std},
            index=pd.Index(self.names, name="parameter"),
        )
        with np.errstate(divide="ignore", invalid="ignore"):
            frame["percent_std"] = 100.0 * self.std / np.abs(self.estimate)
        if self.true_values is not None:
            frame["true_value"] = self.true_values
            frame["error"] = self.error
        return frame


def draw_uncertainty(
    configuration: UConfiguration, names, true_values: np.ndarray, *, seed: int
) -> ParameterUncertainty:
    """Draw a U-configuration: %σ_i ~ U(0, max), σ_i = %σ_i |χ_i| / 100, δχ ~ N(0, diag σ²).

    Parameters
    ----------
    configuration : UConfiguration
        U1, U2 or another bound.
    names : sequence of str
        Base parameter names.
    true_values : numpy.ndarray
        (n_b,) true base parameters χ.
    seed : int
        Seed of the draw (the same seed gives the same χ*).

    Returns
    -------
    ParameterUncertainty
        χ* = χ + δχ (7), Σ_χ* = diag σ², labelled by the configuration.
    """
    true_values = np.asarray(true_values, dtype=float)
    rng = np.random.default_rng(seed)
    percent = rng.uniform(0.0, configuration.max_percent, size=true_values.shape)
    std = percent / 100.0 * np.abs(true_values)
    error = rng.normal(size=true_values.shape) * std
    return ParameterUncertainty(
        label=configuration.name,
        names=tuple(names),
        estimate=true_values + error,
        covariance=np.diag(std**2),
        true_values=true_values,
    )


def uncertainty_from_estimate(
    estimate: Estimate, *, label: str = "estimate"
) -> ParameterUncertainty:
    """χ* and Σ from an identification record (its true values, if simulated, are kept).

    Parameters
    ----------
    estimate : identification.estimate.Estimate
        Base parameters with their covariance.
    label : str
        The χ* label in the tables.

    Returns
    -------
    ParameterUncertainty
        The estimate as χ*.
    """
    return ParameterUncertainty(
        label=label,
        names=estimate.names,
        estimate=estimate.values,
        covariance=estimate.covariance,
        true_values=estimate.true_values,
    )
