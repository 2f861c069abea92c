"""Discrete differentiation filters G(z) and their causal application to sampled signals.

A filter is a rational transfer function in the delay operator z⁻¹ with its sampling time,

    G(z) = (b_0 + b_1 z⁻¹ + … + b_p z⁻ᵖ) / (a_0 + a_1 z⁻¹ + … + a_r z⁻ʳ),

as the paper writes D1 (11) and D2 (12). Applied once to sampled positions it estimates the
velocity; applied twice (G²) it estimates the acceleration, as the paper does in (14), (15).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import numpy.typing as npt
from scipy import signal

from filters.errors import ConfigError, DimensionError, NumericalError

InitialState = Literal["hold", "zero"]
"""How a filter is started: ``"hold"`` assumes the signal was constant at its first sample
before the first sample (a robot at rest), ``"zero"`` that it was zero (the zero state)."""

STABILITY_MARGIN = 1e-9
"""Poles must satisfy |p| < 1 − STABILITY_MARGIN; the margin absorbs root-finding rounding, so
that a pole meant to be on the unit circle (an integrator) is never taken for a stable one."""


def check_sampling_time(ts: float) -> float:
    """Return the sampling time as a float after checking it is finite and positive.

    Parameters
    ----------
    ts : float
        Sampling time T_s in seconds.

    Returns
    -------
    float
        ``ts`` as a Python float.

    Raises
    ------
    ConfigError
        If ``ts`` is not a real number, is NaN or infinite, or is not > 0.
    """
    try:
        value = float(ts)
    except (TypeError, ValueError):
        raise ConfigError(f"sampling time ts = {ts!r}: must be a number of seconds > 0") from None
    shown = ts if isinstance(ts, bool) else value
    if isinstance(ts, bool) or not np.isfinite(value) or value <= 0.0:
        raise ConfigError(f"sampling time ts = {shown!r}: must be a finite number of seconds > 0")
    return value


def _coefficient_array(values: Sequence[float] | npt.ArrayLike, *, what: str) -> np.ndarray:
    try:
        array = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"{what} = {values!r}: must be a list of real numbers") from None
    if array.ndim != 1 or array.size == 0:
        raise ConfigError(f"{what} = {values!r}: must be a non-empty 1-D list of real numbers")
    bad = np.flatnonzero(~np.isfinite(array))
    if bad.size:
        index = int(bad[0])
        raise ConfigError(f"{what}[{index}] = {float(array[index])!r}: coefficients must be finite")
    if not np.any(array):
        raise ConfigError(f"{what} = {values!r}: all coefficients are zero")
    return array


def _canonical_coefficients(
    numerator: Sequence[float] | npt.ArrayLike,
    denominator: Sequence[float] | npt.ArrayLike,
    *,
    name: str,
) -> tuple[np.ndarray, np.ndarray]:
    b = _coefficient_array(numerator, what=f"filter {name!r}: numerator")
    a = _coefficient_array(denominator, what=f"filter {name!r}: denominator")
    first_b = int(np.flatnonzero(b)[0])
    first_a = int(np.flatnonzero(a)[0])
    if first_a > first_b:
        raise ConfigError(
            f"filter {name!r} is not causal: its denominator starts at z^-{first_a} "
            f"(denominator[0] = {float(a[0])!r}) but its numerator at z^-{first_b}, so G(z) "
            f"contains z^{first_a - first_b} (a look-ahead); the denominator's z^0 coefficient "
            "must be non-zero"
        )
    # A common factor z^-k is a pure delay; drop it from both so that a_0 != 0.
    b = np.trim_zeros(b[first_a:], "b")
    a = np.trim_zeros(a[first_a:], "b")
    return b / a[0], a / a[0]


def _check_stable(a: np.ndarray, *, name: str) -> np.ndarray:
    poles = np.roots(a) if a.size > 1 else np.zeros(0, dtype=complex)
    if poles.size:
        worst = int(np.argmax(np.abs(poles)))
        if np.abs(poles[worst]) >= 1.0 - STABILITY_MARGIN:
            raise ConfigError(
                f"filter {name!r} is unstable: pole {poles[worst]:.6g} has modulus "
                f"{np.abs(poles[worst]):.6g}; every pole of G(z) must lie inside the unit circle"
            )
    return poles


@dataclass(frozen=True)
class DiscreteFilter:
    """A causal, stable discrete filter G(z) in powers of z⁻¹ with its sampling time.

    The coefficients are stored in canonical form: a common delay z⁻ᵏ is dropped, trailing zeros
    are trimmed and both polynomials are divided by a_0, so ``denominator[0] == 1``.

    Causality: G(z) = B(z⁻¹)/A(z⁻¹) is causal (needs no future sample) exactly when the lowest
    power of z⁻¹ with a non-zero coefficient in A is not above that of B; after dropping the
    common delay this is a_0 ≠ 0. A numerator longer than the denominator is causal (an FIR
    part). Stability: every pole (root of a_0 zʳ + … + a_r) satisfies
    |p| < 1 − :data:`STABILITY_MARGIN`; FIR filters (D1 (11), the backward difference) have no
    pole outside z = 0, D2 (12) has the single pole β.

    Parameters
    ----------
    numerator : sequence of float
        Coefficients b_0, b_1, … of z⁰, z⁻¹, … (units: 1/s for a differentiator).
    denominator : sequence of float
        Coefficients a_0, a_1, … of z⁰, z⁻¹, …
    ts : float
        Sampling time T_s in seconds, > 0.
    name : str, optional
        Label used in tables and messages.

    Raises
    ------
    ConfigError
        If ``ts`` is not > 0, a coefficient is NaN or infinite, a polynomial is all zeros, the
        filter is not causal or not stable. The message names the offending value.
    """

    numerator: tuple[float, ...]
    denominator: tuple[float, ...]
    ts: float
    name: str = field(default="user", kw_only=True)

    def __post_init__(self) -> None:
        ts = check_sampling_time(self.ts)
        b, a = _canonical_coefficients(self.numerator, self.denominator, name=self.name)
        _check_stable(a, name=self.name)
        object.__setattr__(self, "ts", ts)
        object.__setattr__(self, "numerator", tuple(float(c) for c in b))
        object.__setattr__(self, "denominator", tuple(float(c) for c in a))

    @property
    def b(self) -> np.ndarray:
        """Numerator coefficients as an array (powers z⁰, z⁻¹, …)."""
        return np.array(self.numerator)

    @property
    def a(self) -> np.ndarray:
        """Denominator coefficients as an array, ``a[0] == 1``."""
        return np.array(self.denominator)

    @property
    def is_fir(self) -> bool:
        """True when G(z) has no denominator dynamics (finite impulse response)."""
        return len(self.denominator) == 1

    @property
    def poles(self) -> np.ndarray:
        """Poles of G(z) in the z-plane (empty for an FIR filter)."""
        return _check_stable(self.a, name=self.name)

    def power(self, passes: int) -> DiscreteFilter:
        """Return G(z)^passes, the filter applied ``passes`` times in cascade.

        Parameters
        ----------
        passes : int
            Number of applications, ≥ 1; 2 gives the acceleration filter G² of (15).

        Returns
        -------
        DiscreteFilter
            The cascade, named ``name^passes`` (or ``name`` when ``passes == 1``).
        """
        passes = check_passes(passes)
        b, a = np.ones(1), np.ones(1)
        for _ in range(passes):
            b, a = np.convolve(b, self.b), np.convolve(a, self.a)
        label = self.name if passes == 1 else f"{self.name}^{passes}"
        return DiscreteFilter(tuple(b), tuple(a), self.ts, name=label)


def check_passes(passes: int) -> int:
    """Return ``passes`` after checking it is an integer ≥ 1.

    Parameters
    ----------
    passes : int
        Number of applications of a filter in cascade.

    Returns
    -------
    int
        ``passes`` as a Python int.

    Raises
    ------
    ConfigError
        If ``passes`` is not an integer ≥ 1.
    """
    if isinstance(passes, bool) or not isinstance(passes, int | np.integer) or passes < 1:
        raise ConfigError(f"passes = {passes!r}: must be an integer >= 1 (1 velocity, 2 accel.)")
    return int(passes)


def state_space(filt: DiscreteFilter) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Return the transposed direct form II state space (A, B, C, D) of G(z).

    x[k+1] = A x[k] + B u[k], y[k] = C x[k] + D u[k], the recursion that
    :func:`scipy.signal.lfilter` runs, so that batch and streaming application share one model.

    Parameters
    ----------
    filt : DiscreteFilter
        The filter.

    Returns
    -------
    A : ndarray, shape (m, m)
        State matrix, with m = max(len(b), len(a)) − 1 (m = 0 for a pure gain).
    B : ndarray, shape (m,)
        Input vector.
    C : ndarray, shape (m,)
        Output vector.
    D : float
        Direct feedthrough b_0.
    """
    m = max(len(filt.numerator), len(filt.denominator)) - 1
    b = np.zeros(m + 1)
    a = np.zeros(m + 1)
    b[: len(filt.numerator)] = filt.numerator
    a[: len(filt.denominator)] = filt.denominator
    matrix = np.zeros((m, m))
    matrix[:, 0] = -a[1:]
    matrix[np.arange(m - 1), np.arange(1, m)] = 1.0
    output = np.zeros(m)
    if m:
        output[0] = 1.0
    return matrix, b[1:] - a[1:] * b[0], output, float(b[0])


def steady_state(filt: DiscreteFilter, first: np.ndarray) -> np.ndarray:
    """Return the state of :func:`state_space` after the constant input ``first`` forever.

    Parameters
    ----------
    filt : DiscreteFilter
        A stable filter (so 1 is not a pole and I − A is invertible).
    first : ndarray
        The held input, a scalar or one value per axis.

    Returns
    -------
    ndarray, shape (m,) + first.shape
        The state x = (I − A)⁻¹ B·first, the ``"hold"`` start of the filter.
    """
    matrix, gain, _, _ = state_space(filt)
    if matrix.shape[0] == 0:
        return np.zeros((0, *first.shape))
    unit = np.linalg.solve(np.eye(matrix.shape[0]) - matrix, gain)
    return np.multiply.outer(unit, first)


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
