"""Noise-variance gains of differentiation filters for white input noise, (24), (25), Table I.

White position noise ξ of variance σ_ξ² filtered by G(z) (impulse response g[k]) has variance
σ_d² = σ_ξ² Σ g[k]² (Parseval); the acceleration estimate, filtered by G², has
σ_dd² = σ_ξ² Σ (g∗g)[k]². The energy is computed exactly from the state space of the filter,
Σ g[k]² = D² + C W Cᵀ with W = A W Aᵀ + B Bᵀ (the discrete Lyapunov equation), so IIR filters
need no truncation.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable
from dataclasses import asdict, dataclass

import numpy as np
import numpy.typing as npt
import pandas as pd
from scipy import linalg

from filters.application import apply_filter
from filters.discrete import DiscreteFilter, check_passes, state_space
from filters.errors import ConfigError


def impulse_response(filt: DiscreteFilter, n_samples: int, *, passes: int = 1) -> np.ndarray:
    """Return the first ``n_samples`` values of the impulse response of G^passes.

    Parameters
    ----------
    filt : DiscreteFilter
        The filter G(z).
    n_samples : int
        Number of samples, ≥ 1.
    passes : int, optional
        1 for g, 2 for g∗g (the acceleration filter G²).

    Returns
    -------
    ndarray, shape (n_samples,)
        g[0], …, g[n_samples − 1] (units of the filter, e.g. 1/s).
    """
    if isinstance(n_samples, bool) or not isinstance(n_samples, int | np.integer) or n_samples < 1:
        raise ConfigError(f"n_samples = {n_samples!r}: must be an integer >= 1")
    impulse = np.zeros(int(n_samples))
    impulse[0] = 1.0
    return apply_filter(filt, impulse, passes=passes, initial="zero")


@functools.lru_cache(maxsize=64)
def impulse_response_energy(filt: DiscreteFilter, *, passes: int = 1) -> float:
    """Return Σ_k g[k]², the energy of the impulse response of G^passes, exactly.

    This is the noise-variance gain σ²_out/σ_ξ² of white noise through the filter (Section
    III-C-b): σ_d²/σ_ξ² for ``passes=1`` and σ_dd²/σ_ξ² for ``passes=2``.

    Parameters
    ----------
    filt : DiscreteFilter
        A stable filter G(z).
    passes : int, optional
        Number of applications of G.

    Returns
    -------
    float
        The energy in the filter's squared units (e.g. 1/s² for a differentiator); remembered
        per filter and ``passes`` (every envelope of a study needs those of its filters).
    """
    matrix, gain, output, direct = state_space(filt.power(check_passes(passes)))
    if matrix.shape[0] == 0:
        return direct**2
    gramian = linalg.solve_discrete_lyapunov(matrix, np.outer(gain, gain))
    return float(direct**2 + output @ gramian @ output)


@dataclass(frozen=True)
class ClosedFormGains:
    """Closed-form noise-variance gains of a filter with a known structure.

    Parameters
    ----------
    velocity_gain : float
        σ_d²/σ_ξ² in 1/s².
    acceleration_gain : float
        σ_dd²/σ_ξ² in 1/s⁴.
    equation : str
        The paper's equation the velocity gain comes from, ``"(24)"`` or ``"(25)"``.
    """

    velocity_gain: float
    acceleration_gain: float
    equation: str


def closed_form_gains(filt: DiscreteFilter) -> ClosedFormGains | None:
    """Return the closed-form gains when G has the structure of D1 (11) or D2 (12), else None.

    - G = a + b z⁻¹ − b z⁻³ − a z⁻⁴ (D1 with a = 2/(10T_s), b = 1/(10T_s)):
      σ_d²/σ_ξ² = 2(a² + b²) (24) and σ_dd²/σ_ξ² = 6(a⁴ + 4a²b² + b⁴).
    - G = α(1 − z⁻¹)/(1 − βz⁻¹) (D2; β = 0 is the backward difference with α = 1/T_s):
      σ_d²/σ_ξ² = 2α²/(1 + β) (25) and σ_dd²/σ_ξ² = 2α⁴(3 + β)/(1 + β)³.

    The acceleration forms are not printed in the paper ("we proceed similarly"); they are the
    energy of g∗g, derived here by hand: for D1 from the nine coefficients of (a, b, 0, −b, −a)²;
    for D2 from |1 − e^{−jθ}|⁴ = 6 − 8cos θ + 2cos 2θ and the autocorrelation
    r(m) = β^m[(1 + β²)/(1 − β²)³ + m/(1 − β²)²] of the impulse response (k + 1)β^k of
    1/(1 − βz⁻¹)².

    The structure is matched exactly on the canonical coefficients (no tolerance), as the
    built-in constructors produce them.

    Parameters
    ----------
    filt : DiscreteFilter
        The filter.

    Returns
    -------
    ClosedFormGains or None
    """
    b, a = filt.b, filt.a
    if a.size == 1 and b.size == 5 and b[2] == 0.0 and b[3] == -b[1] and b[4] == -b[0]:
        p, q = float(b[0]) ** 2, float(b[1]) ** 2
        return ClosedFormGains(2.0 * (p + q), 6.0 * (p**2 + 4.0 * p * q + q**2), "(24)")
    if b.size == 2 and b[1] == -b[0] and a.size <= 2:
        alpha, beta = float(b[0]), (-float(a[1]) if a.size == 2 else 0.0)
        velocity = 2.0 * alpha**2 / (1.0 + beta)
        acceleration = 2.0 * alpha**4 * (3.0 + beta) / (1.0 + beta) ** 3
        return ClosedFormGains(velocity, acceleration, "(25)")
    return None


@dataclass(frozen=True)
class NoiseGains:
    """Noise-variance gains of one filter for white input noise (Table I).

    Parameters
    ----------
    name : str
        The filter's name.
    ts : float
        Sampling time T_s in seconds.
    velocity_gain : float
        σ_d²/σ_ξ² = Σ g[k]², in 1/s², from the impulse-response energy.
    acceleration_gain : float
        σ_dd²/σ_ξ² = Σ (g∗g)[k]², in 1/s⁴, from the impulse-response energy of G².
    velocity_closed_form, acceleration_closed_form : float or None
        The closed forms of :func:`closed_form_gains` where the structure has one.
    equation : str or None
        The paper's equation of the closed form, ``"(24)"`` or ``"(25)"``.
    """

    name: str
    ts: float
    velocity_gain: float
    acceleration_gain: float
    velocity_closed_form: float | None = None
    acceleration_closed_form: float | None = None
    equation: str | None = None

    def variances(
        self, noise_variance: npt.ArrayLike
    ) -> tuple[np.ndarray | float, np.ndarray | float]:
        """Return (σ_d², σ_dd²) for input noise of variance σ_ξ² (scalar or per axis).

        Parameters
        ----------
        noise_variance : array_like
            σ_ξ² of the white position noise (squared unit of position), scalar or per axis, ≥ 0.

        Returns
        -------
        sigma_d2 : ndarray or float
            Variance σ_d² of the velocity estimate (squared unit of position / s²).
        sigma_dd2 : ndarray or float
            Variance σ_dd² of the acceleration estimate (squared unit of position / s⁴).

        Raises
        ------
        ConfigError
            If a variance is negative, NaN or infinite.
        """
        sigma2 = check_noise_variance(noise_variance)
        return sigma2 * self.velocity_gain, sigma2 * self.acceleration_gain

    def to_frame(self) -> pd.DataFrame:
        """Return the gains as a table.

        Returns
        -------
        pandas.DataFrame
            One row indexed by the filter's name, one column per attribute.
        """
        row = asdict(self)
        return pd.DataFrame([row]).set_index("name")


def check_noise_variance(noise_variance: npt.ArrayLike) -> np.ndarray | float:
    """Return σ_ξ² as a float or float array after checking it is finite and ≥ 0.

    Parameters
    ----------
    noise_variance : array_like
        Variance σ_ξ² of the white position noise, scalar or per axis.

    Returns
    -------
    float or ndarray
        A float for a scalar input, else a float array of the same shape.

    Raises
    ------
    ConfigError
        If a value is negative, NaN or infinite.
    """
    array = np.asarray(noise_variance, dtype=float)
    bad = np.flatnonzero(~np.isfinite(array) | (array < 0.0))
    if bad.size:
        value = float(array.ravel()[bad[0]])
        raise ConfigError(f"noise variance = {value!r}: must be finite and >= 0")
    return float(array) if array.ndim == 0 else array


def noise_gains(filt: DiscreteFilter) -> NoiseGains:
    """Return the noise-variance gains of a filter and, where one exists, their closed form.

    Parameters
    ----------
    filt : DiscreteFilter
        The filter G(z); the acceleration estimate uses G² (15).

    Returns
    -------
    NoiseGains
        For D1 and D2 at T_s = 1 ms, ω_c = 2π·110 rad/s: Table I's 1.00·10⁵, 1.98·10¹⁰ and
        3.55·10⁵, 1.48·10¹¹.
    """
    closed = closed_form_gains(filt)
    return NoiseGains(
        name=filt.name,
        ts=filt.ts,
        velocity_gain=impulse_response_energy(filt, passes=1),
        acceleration_gain=impulse_response_energy(filt, passes=2),
        velocity_closed_form=None if closed is None else closed.velocity_gain,
        acceleration_closed_form=None if closed is None else closed.acceleration_gain,
        equation=None if closed is None else closed.equation,
    )


def noise_gain_table(filters: Iterable[DiscreteFilter]) -> pd.DataFrame:
    """Return Table I for several filters.

    Parameters
    ----------
    filters : iterable of DiscreteFilter
        The filters, e.g. D1 (11) and D2 (12).

    Returns
    -------
    pandas.DataFrame
        One row per filter indexed by its name, the fields of :class:`NoiseGains` as columns.
    """
    rows = [asdict(noise_gains(filt)) for filt in filters]
    columns = list(NoiseGains.__dataclass_fields__)
    return pd.DataFrame(rows, columns=columns).set_index("name")


def quantization_variance(kappa: float) -> float:
    """Return κ²/12, the variance of the quantization noise of a sensor of resolution κ.

    Rounding to a grid of step κ leaves an error uniform on [−κ/2, κ/2] (Section IV).

    Parameters
    ----------
    kappa : float
        Resolution, e.g. rad per encoder count, > 0.

    Returns
    -------
    float
        σ_ξ² in the squared unit of κ.

    Raises
    ------
    ConfigError
        If κ is not a finite number > 0.
    """
    try:
        value = float(kappa)
    except (TypeError, ValueError):
        value = float("nan")
    if not np.isfinite(value) or value <= 0.0:
        raise ConfigError(f"resolution kappa = {kappa!r}: must be a finite number > 0")
    return value**2 / 12.0
