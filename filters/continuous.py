"""Continuous equivalents H(s) of discrete filters by bilinear transform, and frequency responses.

The paper's H_1(s) and H_2(s) (Section II-C, used in (14), (15)) are the bilinear (Tustin)
equivalents of G_1(z) and G_2(z): H(s) = G(z) with z = (1 + sT_s/2)/(1 − sT_s/2). Hence
H(jω) = G(e^{jΩT_s}) with Ω = (2/T_s)·atan(ωT_s/2) (frequency warping); the exact response of the
sampled filter, G(e^{jωT_s}), is given beside it.

python-control (and the matplotlib.pyplot it imports, about a second) is imported when an H(s)
is made: the study's default bounds use G(e^{jωT_s}) alone, and a process that never asks for
H(s) (a campaign's worker, ``workbench detect``) does not pay for it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt
from numpy.polynomial import polynomial as poly

from filters.discrete import DiscreteFilter, check_sampling_time
from filters.errors import ConfigError

if TYPE_CHECKING:
    import control

_ROUNDING_FACTOR = 64.0 * np.finfo(float).eps


def check_pulsations(omega: npt.ArrayLike, *, positive: bool = False) -> np.ndarray:
    """Return pulsations as a float array after checking they are finite and ≥ 0 (or > 0).

    Parameters
    ----------
    omega : array_like
        Pulsations in rad/s.
    positive : bool, optional
        Require ω > 0 (for logarithmic frequency axes) instead of ω ≥ 0.

    Returns
    -------
    ndarray

    Raises
    ------
    ConfigError
        If a pulsation is NaN, infinite or negative (or zero with ``positive``).
    """
    array = np.asarray(omega, dtype=float)
    bad = np.flatnonzero(~np.isfinite(array) | (array <= 0.0 if positive else array < 0.0))
    if bad.size:
        value = float(array.ravel()[bad[0]])
        bound = "> 0" if positive else ">= 0"
        raise ConfigError(f"pulsation omega = {value!r} rad/s: must be finite and {bound}")
    return array


def warped_pulsation(omega: npt.ArrayLike, *, ts: float) -> np.ndarray:
    """Return Ω = (2/T_s)·atan(ωT_s/2), where the bilinear equivalent samples G.

    H(jω) = G(e^{jΩT_s}) for the bilinear equivalent H of G.

    Parameters
    ----------
    omega : array_like
        Continuous pulsations ω in rad/s, ≥ 0.
    ts : float
        Sampling time T_s in seconds.

    Returns
    -------
    ndarray
        Ω in rad/s, in [0, π/T_s).
    """
    ts = check_sampling_time(ts)
    return 2.0 / ts * np.arctan(check_pulsations(omega) * ts / 2.0)


def discrete_response(filt: DiscreteFilter, omega: npt.ArrayLike) -> np.ndarray:
    """Return the exact frequency response G(e^{jωT_s}) of the sampled filter.

    Parameters
    ----------
    filt : DiscreteFilter
        The filter G(z).
    omega : array_like
        Pulsations ω in rad/s, ≥ 0.

    Returns
    -------
    ndarray of complex
        G(e^{jωT_s}), same shape as ``omega``.
    """
    delay = np.exp(-1j * check_pulsations(omega) * filt.ts)
    return poly.polyval(delay, filt.b) / poly.polyval(delay, filt.a)


def _substituted(coefficients: np.ndarray, order: int, ts: float) -> np.ndarray:
    """Σ c_i (1 − sT/2)^i (1 + sT/2)^(order−i), ascending powers of s, rounding dust removed."""
    minus, plus = np.array([1.0, -ts / 2.0]), np.array([1.0, ts / 2.0])
    total = np.zeros(order + 1)
    magnitude = np.zeros(order + 1)
    for i, c in enumerate(coefficients):
        term = poly.polymul(poly.polypow(minus, i), poly.polypow(plus, order - i))
        total[: term.size] += c * term
        magnitude[: term.size] += np.abs(c * term)
    # Terms that cancel (e.g. D1's s^4, since G_1(-1) = 0) leave rounding dust: drop it.
    total[np.abs(total) <= _ROUNDING_FACTOR * magnitude] = 0.0
    return total


def continuous_from_discrete(filt: DiscreteFilter) -> control.TransferFunction:
    """Return the bilinear (Tustin) continuous equivalent H(s) of G(z), the paper's H_1, H_2.

    Substitutes z⁻¹ = (1 − sT_s/2)/(1 + sT_s/2) in both polynomials and multiplies through by
    (1 + sT_s/2)^m, m the larger degree in z⁻¹ (python-control 0.10 has no ``d2c``). For D2 (12)
    this gives exactly ω_c s/(s + ω_c).

    Parameters
    ----------
    filt : DiscreteFilter
        The filter G(z).

    Returns
    -------
    control.TransferFunction
        H(s), continuous time, with a monic denominator and the filter's name.
    """
    order = max(len(filt.numerator), len(filt.denominator)) - 1
    num = np.trim_zeros(_substituted(filt.b, order, filt.ts), "b")
    den = np.trim_zeros(_substituted(filt.a, order, filt.ts), "b")
    if num.size == 0:
        raise ConfigError(f"filter {filt.name!r}: bilinear equivalent has a zero numerator")
    scale = den[-1]
    import control

    return control.TransferFunction(num[::-1] / scale, den[::-1] / scale, name=filt.name)


def continuous_response(filt: DiscreteFilter, omega: npt.ArrayLike) -> np.ndarray:
    """Return H(jω) of the bilinear equivalent of G (see :func:`continuous_from_discrete`).

    Parameters
    ----------
    filt : DiscreteFilter
        The filter G(z).
    omega : array_like
        Pulsations ω in rad/s, ≥ 0.

    Returns
    -------
    ndarray of complex
        H(jω), same shape as ``omega``; equal to G(e^{jΩT_s}) at the warped Ω of
        :func:`warped_pulsation`.
    """
    return transfer_function_response(continuous_from_discrete(filt), omega)


def transfer_function_response(
    system: control.TransferFunction, omega: npt.ArrayLike
) -> np.ndarray:
    """Return H(jω) of a SISO continuous transfer function by evaluating its polynomials.

    Parameters
    ----------
    system : control.TransferFunction
        A continuous-time SISO transfer function.
    omega : array_like
        Pulsations ω in rad/s, ≥ 0.

    Returns
    -------
    ndarray of complex
        H(jω), same shape as ``omega``.
    """
    s = 1j * check_pulsations(omega)
    num = np.asarray(system.num[0][0], dtype=float)
    den = np.asarray(system.den[0][0], dtype=float)
    return np.polyval(num, s) / np.polyval(den, s)
