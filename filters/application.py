"""Causal application of a discrete filter to sampled signals: velocities and accelerations.

Applied once to sampled positions a filter G(z) (:mod:`filters.discrete`) estimates the
velocity; applied twice (G²) it estimates the acceleration, as the paper does in (14), (15).
"""

from __future__ import annotations

from typing import Literal

import numpy as np
import numpy.typing as npt
from scipy import signal

from filters.discrete import DiscreteFilter, check_passes, steady_state
from filters.errors import ConfigError, DimensionError, NumericalError

InitialState = Literal["hold", "zero"]
"""How a filter is started: ``"hold"`` assumes the signal was constant at its first sample
before the first sample (a robot at rest), ``"zero"`` that it was zero (the zero state)."""


def check_signal(x: npt.ArrayLike, *, what: str) -> np.ndarray:
    """Return samples as a float array after checking shape (N,) or (N, n), N ≥ 1, and finiteness.

    Parameters
    ----------
    x : array_like
        Samples along axis 0.
    what : str
        Name of the signal in error messages.

    Returns
    -------
    ndarray
        ``x`` as a float array of the same shape.

    Raises
    ------
    DimensionError
        On another shape.
    NumericalError
        On NaN or Inf, naming the index and the value.
    """
    array = np.asarray(x, dtype=float)
    if array.ndim not in (1, 2) or array.shape[0] == 0:
        raise DimensionError(
            f"{what} has shape {array.shape}: expected (N,) or (N, n) samples along axis 0, N >= 1"
        )
    bad = np.argwhere(~np.isfinite(array))
    if bad.size:
        index = tuple(int(i) for i in bad[0])
        raise NumericalError(
            f"{what}{list(index)} = {float(array[index])!r}: samples must be finite"
        )
    return array


def check_initial(initial: str) -> None:
    """Check ``initial`` is ``"hold"`` or ``"zero"``.

    Parameters
    ----------
    initial : str
        How a filter is started (see :data:`InitialState`).

    Raises
    ------
    ConfigError
        Otherwise, naming the value.
    """
    if initial not in ("hold", "zero"):
        raise ConfigError(f"initial = {initial!r}: must be 'hold' or 'zero'")


def _filter_once(filt: DiscreteFilter, x: np.ndarray, initial: InitialState) -> np.ndarray:
    order = max(len(filt.numerator), len(filt.denominator)) - 1
    if order == 0:
        return x * filt.numerator[0]
    zi = steady_state(filt, x[0]) if initial == "hold" else np.zeros((order, *x.shape[1:]))
    y, _ = signal.lfilter(filt.b, filt.a, x, axis=0, zi=zi)
    return y


def apply_filter(
    filt: DiscreteFilter,
    x: npt.ArrayLike,
    *,
    passes: int = 1,
    initial: InitialState = "hold",
) -> np.ndarray:
    """Apply G(z) causally to a sampled signal, ``passes`` times in cascade.

    Parameters
    ----------
    filt : DiscreteFilter
        The filter; its ``ts`` must be the signal's sampling time.
    x : array_like, shape (N,) or (N, n)
        Samples x[0], …, x[N−1] along axis 0, one column per axis.
    passes : int, optional
        1 for G (velocity from position, (14)), 2 for G² (acceleration, (15)).
    initial : {"hold", "zero"}, optional
        ``"hold"`` (default) starts each pass in the steady state of a signal held at its first
        sample, so a signal at rest gives no start-up transient; ``"zero"`` starts from rest at 0.

    Returns
    -------
    ndarray
        Same shape as ``x``; y[k] depends on x[0..k] only.

    Raises
    ------
    DimensionError
        If ``x`` is not 1-D or 2-D with at least one sample.
    NumericalError
        If ``x`` holds NaN or Inf.
    ConfigError
        If ``passes`` or ``initial`` is invalid.
    """
    passes = check_passes(passes)
    check_initial(initial)
    y = check_signal(x, what="signal")
    for _ in range(passes):
        y = _filter_once(filt, y, initial)
    return y


def velocity_from_position(
    filt: DiscreteFilter, q: npt.ArrayLike, *, initial: InitialState = "hold"
) -> np.ndarray:
    """Velocity estimate q̇* = G q* of (14) from sampled positions.

    Parameters
    ----------
    filt : DiscreteFilter
        The differentiation filter G(z); its ``ts`` must be the sampling time of ``q``.
    q : array_like, shape (N,) or (N, n)
        Sampled positions (rad or m) along axis 0, one column per axis.
    initial : {"hold", "zero"}, optional
        How the filter is started (see :func:`apply_filter`).

    Returns
    -------
    ndarray
        Velocity estimates (rad/s or m/s), same shape as ``q``.

    Raises
    ------
    DimensionError, NumericalError, ConfigError
        As :func:`apply_filter`.
    """
    return apply_filter(filt, q, passes=1, initial=initial)


def acceleration_from_position(
    filt: DiscreteFilter, q: npt.ArrayLike, *, initial: InitialState = "hold"
) -> np.ndarray:
    """Acceleration estimate q̈* = G² q* of (15): the filter applied twice.

    Parameters
    ----------
    filt : DiscreteFilter
        The differentiation filter G(z); its ``ts`` must be the sampling time of ``q``.
    q : array_like, shape (N,) or (N, n)
        Sampled positions (rad or m) along axis 0, one column per axis.
    initial : {"hold", "zero"}, optional
        How each pass is started (see :func:`apply_filter`).

    Returns
    -------
    ndarray
        Acceleration estimates (rad/s² or m/s²), same shape as ``q``.

    Raises
    ------
    DimensionError, NumericalError, ConfigError
        As :func:`apply_filter`.
    """
    return apply_filter(filt, q, passes=2, initial=initial)
