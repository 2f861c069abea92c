"""Discrete differentiation filters G(z): the filter record, its powers and its state space.

A filter is a rational transfer function in the delay operator z⁻¹ with its sampling time,

    G(z) = (b_0 + b_1 z⁻¹ + … + b_p z⁻ᵖ) / (a_0 + a_1 z⁻¹ + … + a_r z⁻ʳ),

as the paper writes D1 (11) and D2 (12). Its causal application to sampled signals is
:mod:`filters.application`.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from filters.errors import ConfigError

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
    return np.multiply.outer(_hold_unit(filt), first)


@functools.lru_cache(maxsize=64)
def _hold_unit(filt: DiscreteFilter) -> np.ndarray:
    """(I − A)⁻¹ B of :func:`state_space`, read-only (every record filtered again needs it)."""
    matrix, gain, _, _ = state_space(filt)
    unit = np.linalg.solve(np.eye(matrix.shape[0]) - matrix, gain) if len(matrix) else gain
    unit.flags.writeable = False
    return unit
