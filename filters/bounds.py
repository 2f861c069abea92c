"""Bounds on the velocity and acceleration estimation errors (Section III-C-b).

A trajectory with velocity bound v_max and acceleration bound a_max is replaced by the equivalent
sinusoid of amplitude E_eq = v_max²/a_max and pulsation ω_eq = a_max/v_max (it has exactly these
bounds). The derivative-approximation errors of (14), (15) are then bounded by
A_d = |H(jω_eq) − jω_eq|·E_eq and A_dd = |H(jω_eq)² − (jω_eq)²|·E_eq (the paper's typo corrected),
and the total errors by A_d + kσ_d and A_dd + kσ_dd (k = 3 in the paper).

Which response stands for H is a choice (``response``):

- ``"discrete"`` uses G(e^{jω_eq T_s}). For a sampled sinusoid the steady-state error of the
  estimate is exactly Re[(G(e^{jωT_s}) − jω)·E e^{j(ωt + φ)}], so this A_d is a true bound, and
  a tight one (reached at the samples nearest the worst phase). The default.
- ``"bilinear"`` uses H(jω_eq) of the bilinear equivalent, as the paper writes it. Since
  H(jω) = G(e^{jΩT_s}) at the warped Ω = (2/T_s)·atan(ωT_s/2) < ω, it is the sampled filter's
  error evaluated at a slightly lower pulsation; it differs from the true bound by a relative
  O((ωT_s)²) and is not a bound: for D1, D2 and the backward difference it is below the true
  error (D1 at T_s = 1 ms: 0.4 % low at 200 rad/s, 3.7 % at 1000 rad/s; under 1e-5 at the
  paper's trajectory pulsations of a few rad/s).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Literal

import numpy as np
import numpy.typing as npt
import pandas as pd

from filters.continuous import check_pulsations, continuous_response, discrete_response
from filters.discrete import DiscreteFilter
from filters.errors import ConfigError, DimensionError
from filters.noise import check_noise_variance, noise_gains

ResponseKind = Literal["discrete", "bilinear"]
"""Which response a bound uses: the exact discrete G(e^{jωT_s}) or the bilinear H(jω)."""


def _axis_values(values: npt.ArrayLike, *, what: str) -> np.ndarray:
    array = np.atleast_1d(np.asarray(values, dtype=float))
    if array.ndim != 1:
        raise DimensionError(
            f"{what} has shape {array.shape}: expected a scalar or one value per axis"
        )
    bad = np.flatnonzero(~np.isfinite(array) | (array < 0.0))
    if bad.size:
        index = int(bad[0])
        raise ConfigError(
            f"{what}[axis {index + 1}] = {float(array[index])!r}: must be finite and >= 0"
        )
    return array


def equivalent_sinusoid(
    v_max: npt.ArrayLike, a_max: npt.ArrayLike
) -> tuple[np.ndarray, np.ndarray]:
    """Return the equivalent sinusoid (E_eq, ω_eq) = (v_max²/a_max, a_max/v_max) per axis.

    A sinusoid E sin(ωt) has v_max = Eω and a_max = Eω², so it is its own equivalent sinusoid.
    An axis with v_max = 0 or a_max = 0 has no equivalent sinusoid: E_eq = ω_eq = 0 is returned,
    for which the approximation bounds take their limit 0.

    Parameters
    ----------
    v_max : array_like
        Velocity bounds per axis (rad/s or m/s), ≥ 0.
    a_max : array_like
        Acceleration bounds per axis (rad/s² or m/s²), ≥ 0, broadcast against ``v_max``.

    Returns
    -------
    e_eq : ndarray
        Amplitudes in the unit of position.
    omega_eq : ndarray
        Pulsations in rad/s.

    Raises
    ------
    ConfigError
        If a bound is negative, NaN or infinite.
    DimensionError
        If the arrays are not 1-D or do not broadcast.
    """
    v = _axis_values(v_max, what="v_max")
    a = _axis_values(a_max, what="a_max")
    try:
        v, a = np.broadcast_arrays(v, a)
    except ValueError:
        raise DimensionError(f"v_max has {v.size} axes but a_max has {a.size}") from None
    moving = (v > 0.0) & (a > 0.0)
    e_eq = np.divide(v**2, a, out=np.zeros_like(v), where=moving)
    omega_eq = np.divide(a, v, out=np.zeros_like(v), where=moving)
    return e_eq, omega_eq


def approximation_error_gains(
    filt: DiscreteFilter, omega: npt.ArrayLike, *, response: ResponseKind = "discrete"
) -> tuple[np.ndarray, np.ndarray]:
    """Return |R(ω) − jω| and |R(ω)² − (jω)²|, the error gains of (14), (15) per unit amplitude.

    Parameters
    ----------
    filt : DiscreteFilter
        The filter G(z).
    omega : array_like
        Pulsations in rad/s, ≥ 0.
    response : {"discrete", "bilinear"}, optional
        R = G(e^{jωT_s}) (exact for sampled sinusoids) or R = H(jω) (the paper's bilinear H).

    Returns
    -------
    velocity : ndarray
        |R − jω| in 1/s.
    acceleration : ndarray
        |R² + ω²| in 1/s².

    Raises
    ------
    ConfigError
        If ``response`` is unknown or a pulsation is negative or not finite.
    """
    pulsations = check_pulsations(omega)
    if response == "discrete":
        values = discrete_response(filt, pulsations)
    elif response == "bilinear":
        values = continuous_response(filt, pulsations)
    else:
        raise ConfigError(f"response = {response!r}: must be 'discrete' or 'bilinear'")
    exact = 1j * pulsations
    return np.abs(values - exact), np.abs(values**2 - exact**2)


@dataclass(frozen=True, eq=False)
class DerivativeBounds:
    """Per-axis bounds on the velocity and acceleration estimation errors (Section III-C-b).

    Parameters
    ----------
    name : str
        The filter's name.
    ts : float
        Sampling time T_s in seconds.
    response : {"discrete", "bilinear"}
        The response used for A_d, A_dd (see the module documentation).
    k : float
        Coverage factor of the noise terms (3 for the paper's 99.7 %).
    v_max, a_max : ndarray, shape (n,)
        The trajectory's velocity and acceleration bounds.
    e_eq, omega_eq : ndarray, shape (n,)
        The equivalent sinusoid: E_eq = v_max²/a_max, ω_eq = a_max/v_max (rad/s).
    a_d, a_dd : ndarray, shape (n,)
        Derivative-approximation bounds |H − jω_eq|E_eq and |H² − (jω_eq)²|E_eq.
    sigma_d, sigma_dd : ndarray, shape (n,)
        Standard deviations of the filtered noise, from σ_ξ² and the gains of (24), (25).
    total_d, total_dd : ndarray, shape (n,)
        A_d + kσ_d (bound on |δq̇|) and A_dd + kσ_dd (bound on |δq̈|).
    """

    name: str
    ts: float
    response: ResponseKind
    k: float
    v_max: np.ndarray
    a_max: np.ndarray
    e_eq: np.ndarray
    omega_eq: np.ndarray
    a_d: np.ndarray
    a_dd: np.ndarray
    sigma_d: np.ndarray
    sigma_dd: np.ndarray
    total_d: np.ndarray
    total_dd: np.ndarray

    def to_frame(self) -> pd.DataFrame:
        """Return the per-axis arrays as a table.

        Returns
        -------
        pandas.DataFrame
            One row per axis (index ``axis`` = 1..n), one column per per-axis array.
        """
        scalar = {"name", "ts", "response", "k"}
        columns = {f.name: getattr(self, f.name) for f in fields(self) if f.name not in scalar}
        frame = pd.DataFrame(columns, index=pd.RangeIndex(1, self.v_max.size + 1, name="axis"))
        return frame


def derivative_bounds(
    filt: DiscreteFilter,
    *,
    v_max: npt.ArrayLike,
    a_max: npt.ArrayLike,
    noise_variance: npt.ArrayLike,
    k: float = 3.0,
    response: ResponseKind = "discrete",
) -> DerivativeBounds:
    """Return the bounds A_d, A_dd and A_d + kσ_d, A_dd + kσ_dd of Section III-C-b per axis.

    Parameters
    ----------
    filt : DiscreteFilter
        The differentiation filter G(z); accelerations use G² (15).
    v_max, a_max : array_like
        Velocity and acceleration bounds of the trajectory per axis, ≥ 0.
    noise_variance : array_like
        Variance σ_ξ² of the white position noise, scalar or per axis (e.g.
        :func:`~filters.noise.quantization_variance`); 0 for noise-free positions.
    k : float, optional
        Coverage factor of the noise terms, ≥ 0 (3 in the paper).
    response : {"discrete", "bilinear"}, optional
        ``"discrete"`` (default, a true bound for sinusoids) or the paper's ``"bilinear"`` H.

    Returns
    -------
    DerivativeBounds
        The equivalent sinusoids, A_d, A_dd, σ_d, σ_dd and the totals, per axis.

    Raises
    ------
    ConfigError
        If a bound or variance is negative or not finite, ``k`` is not finite and ≥ 0,
        ``response`` is unknown, or an axis's ω_eq is not below the Nyquist pulsation π/T_s.
    DimensionError
        If the per-axis arrays do not broadcast to one length.
    """
    try:
        k_value = float(k)
    except (TypeError, ValueError):
        k_value = float("nan")
    if not np.isfinite(k_value) or k_value < 0.0:
        raise ConfigError(f"coverage factor k = {k!r}: must be finite and >= 0")
    e_eq, omega_eq = equivalent_sinusoid(v_max, a_max)
    nyquist = np.pi / filt.ts
    fast = np.flatnonzero(omega_eq >= nyquist)
    if fast.size:
        axis = int(fast[0])
        raise ConfigError(
            f"axis {axis + 1}: omega_eq = a_max/v_max = {omega_eq[axis]:.6g} rad/s is not below "
            f"the Nyquist pulsation pi/ts = {nyquist:.6g} rad/s"
        )
    gain_d, gain_dd = approximation_error_gains(filt, omega_eq, response=response)
    variance = np.asarray(check_noise_variance(noise_variance), dtype=float)
    try:
        variance = np.broadcast_to(variance, e_eq.shape)
    except ValueError:
        raise DimensionError(
            f"noise_variance has shape {variance.shape} but there are {e_eq.size} axes"
        ) from None
    gains = noise_gains(filt)
    sigma_d = np.sqrt(variance * gains.velocity_gain)
    sigma_dd = np.sqrt(variance * gains.acceleration_gain)
    a_d, a_dd = gain_d * e_eq, gain_dd * e_eq
    v, a = np.broadcast_arrays(_axis_values(v_max, what="v_max"), _axis_values(a_max, what="a_max"))
    return DerivativeBounds(
        name=filt.name,
        ts=filt.ts,
        response=response,
        k=k_value,
        v_max=v.copy(),
        a_max=a.copy(),
        e_eq=e_eq,
        omega_eq=omega_eq,
        a_d=a_d,
        a_dd=a_dd,
        sigma_d=sigma_d,
        sigma_dd=sigma_dd,
        total_d=a_d + k_value * sigma_d,
        total_dd=a_dd + k_value * sigma_dd,
    )
