"""Frequency responses of the exact derivative s, of H(s) and of G(z) (the paper's Fig. 1)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import pandas as pd

from filters.continuous import check_pulsations, continuous_response, discrete_response
from filters.discrete import DiscreteFilter
from filters.errors import ConfigError, DimensionError


@dataclass(frozen=True, eq=False)
class FrequencyResponse:
    """Complex frequency responses of a differentiation filter beside the exact derivative.

    Parameters
    ----------
    name : str
        The filter's name.
    ts : float
        Sampling time T_s in seconds.
    omega : ndarray, shape (m,)
        Pulsations ω in rad/s, > 0.
    exact : ndarray of complex, shape (m,)
        jω, the exact derivative s.
    continuous : ndarray of complex, shape (m,)
        H(jω) of the bilinear equivalent (the paper's H_1, H_2).
    discrete : ndarray of complex, shape (m,)
        G(e^{jωT_s}), the exact response of the sampled filter (periodic beyond π/T_s).
    """

    name: str
    ts: float
    omega: np.ndarray
    exact: np.ndarray
    continuous: np.ndarray
    discrete: np.ndarray

    def to_frame(self) -> pd.DataFrame:
        """Return magnitudes (plain ratio, 1/s) and unwrapped phases (degrees) per pulsation.

        Returns
        -------
        pandas.DataFrame
            Columns ``omega``, then ``{s,H,G}_magnitude`` and ``{s,H,G}_phase_deg``.
        """
        columns: dict[str, np.ndarray] = {"omega": self.omega}
        for label, response in (("s", self.exact), ("H", self.continuous), ("G", self.discrete)):
            columns[f"{label}_magnitude"] = np.abs(response)
            columns[f"{label}_phase_deg"] = np.degrees(np.unwrap(np.angle(response)))
        return pd.DataFrame(columns)


def default_pulsations(ts: float, *, n_points: int = 400) -> np.ndarray:
    """Return ``n_points`` log-spaced pulsations from 1 rad/s to just below π/T_s (Nyquist).

    Parameters
    ----------
    ts : float
        Sampling time T_s in seconds.
    n_points : int, optional
        Number of pulsations, ≥ 2.

    Returns
    -------
    ndarray, shape (n_points,)
        Pulsations in rad/s, increasing.

    Raises
    ------
    ConfigError
        If ``n_points`` < 2 or π/T_s ≤ 1 rad/s.
    """
    if isinstance(n_points, bool) or not isinstance(n_points, int | np.integer) or n_points < 2:
        raise ConfigError(f"n_points = {n_points!r}: must be an integer >= 2")
    nyquist = np.pi / ts
    if nyquist <= 1.0:
        raise ConfigError(f"ts = {ts!r} s: Nyquist pulsation pi/ts is below 1 rad/s")
    return np.logspace(0.0, np.log10(0.999 * nyquist), int(n_points))


def frequency_response(
    filt: DiscreteFilter, omega: npt.ArrayLike | None = None, *, n_points: int = 400
) -> FrequencyResponse:
    """Return the frequency responses of s, H(s) and G(z) for one filter (Fig. 1).

    Parameters
    ----------
    filt : DiscreteFilter
        The filter G(z); H(s) is its bilinear equivalent.
    omega : array_like, optional
        Pulsations in rad/s, > 0; by default :func:`default_pulsations`.
    n_points : int, optional
        Number of default pulsations.

    Returns
    -------
    FrequencyResponse
        jω, H(jω) and G(e^{jωT_s}) at the pulsations.

    Raises
    ------
    ConfigError
        If a pulsation is not finite and > 0.
    DimensionError
        If ``omega`` has more than one dimension.
    """
    if omega is None:
        omega = default_pulsations(filt.ts, n_points=n_points)
    pulsations = np.atleast_1d(check_pulsations(omega, positive=True))
    if pulsations.ndim != 1:
        raise DimensionError(f"omega has shape {pulsations.shape}: expected a 1-D array")
    return FrequencyResponse(
        name=filt.name,
        ts=filt.ts,
        omega=pulsations,
        exact=1j * pulsations,
        continuous=continuous_response(filt, pulsations),
        discrete=discrete_response(filt, pulsations),
    )
