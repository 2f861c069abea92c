"""The discrete generalized-momentum observer (De Luca et al. 2006): its gains, forms and lag.

The observer r(t) = K_O [p̂(t) − p̂(0) − ∫₀ᵗ (τ_m + β̂ + r) ds] obeys ṙ = K_O (τ_ext − r) in the
ideal case (:mod:`workbench.detection.momentum`): r is τ_ext through a first-order lag of gain
K_O per axis, with the sign convention of the direct residual (16)–(18). It needs the velocity
estimates q̇* only (no q̈*). Discretized on t_k = t0 + k T, every form reads

    r_k = a r_{k−1} + g (p̂_k − p̂_{k−1}) − c0 u_k − c1 u_{k−1},   r_0 = 0,

- ``"euler"`` (the forward form of De Luca et al., backward rectangle): a = 1 − K_O T, g = K_O,
  c0 = K_O T, c1 = 0. Stable only for 0 < K_O T < 2, and alternating in sign (not a lag) for
  K_O T > 1, which is refused. Its pole differs from the exact one by O((K_O T)²).
- ``"trapezoidal"`` (Tustin): a = (2 − K_O T)/(2 + K_O T), g = 2K_O/(2 + K_O T),
  c0 = c1 = K_O T/(2 + K_O T). Stable for every K_O T > 0 but ringing (a < 0) for K_O T > 2,
  which is refused as no longer a lag.
- ``"exact"``: a = Λ = e^{−K_O T}, g = (1 − Λ)/T, c0 = c1 = (1 − Λ)/2: the lag's exact pole for
  an input constant over each step, with the trapezoidal mean of u; stable for any K_O > 0.

Every form has unit DC gain (g T = c0 + c1 = 1 − a). ``torque_hold="zoh"`` takes τ_m as held
over [t_{k−1}, t_k) at τ_m,k−1 (the co-simulation's zero-order hold, so its part of u is
(c0 + c1) τ_m,k−1); ``"linear"`` uses τ_m,k and τ_m,k−1 like the rest of u.

Since p̂ and β̂ are linear in χ* (p̂ = Y_p χ*, β̂ = Y_u χ*), r(χ*) − r(χ) = Φ_O δχ exactly, with the
observer regressor Φ_O = L[g ΔY_p − c0 Y_u,k − c1 Y_u,k−1] (the regressors passed through the
observer's filter L), which gives σ_p as (21) does for the direct residual.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.signal

from filters.errors import ConfigError, ToolchainError
from identification.momentum import MomentumTerms
from workbench.detection import observer_regressor
from workbench.detection.first_order_kernel import first_order_filters

ObserverForm = Literal["euler", "trapezoidal", "exact"]
TorqueHold = Literal["zoh", "linear"]


class ObserverGainError(ConfigError):
    """An observer gain K_O that is not positive and finite, or unstable in the chosen form."""


@dataclass(frozen=True)
class ObserverCoefficients:
    """Per-axis coefficients (n,) of r_k = a r_{k−1} + g Δp_k − c0 u_k − c1 u_{k−1}.

    Parameters
    ----------
    a : numpy.ndarray
        (n,) pole.
    g : numpy.ndarray
        (n,) gain on the momentum increment (s⁻¹).
    c0 : numpy.ndarray
        (n,) weight of u_k.
    c1 : numpy.ndarray
        (n,) weight of u_{k−1}.
    """

    a: np.ndarray
    g: np.ndarray
    c0: np.ndarray
    c1: np.ndarray


@functools.lru_cache(maxsize=64)
def _coefficients(observer: MomentumObserver, n: int) -> ObserverCoefficients:
    kt = observer.gains(n) * observer.ts
    if observer.form == "euler":
        arrays = (1.0 - kt, kt / observer.ts, kt, np.zeros(n))
    elif observer.form == "trapezoidal":
        c = kt / (2.0 + kt)
        arrays = ((2.0 - kt) / (2.0 + kt), 2.0 * c / observer.ts, c, c.copy())
    else:
        pole = np.exp(-kt)
        arrays = (pole, (1.0 - pole) / observer.ts, (1.0 - pole) / 2, (1.0 - pole) / 2)
    for array in arrays:
        array.flags.writeable = False
    return ObserverCoefficients(*arrays)


def _checked_gains(gain, ts: float, form: str) -> list[float]:
    """The gains K_O as floats, or ObserverGainError (see :class:`MomentumObserver`)."""
    if isinstance(gain, np.ndarray):
        raw = tuple(gain.ravel().tolist())
    else:
        raw = tuple(gain) if isinstance(gain, tuple | list) else (gain,)
    if not raw:
        raise ObserverGainError("observer gain K_O: none given (one for all axes, or one per axis)")
    for axis, value in enumerate(raw, start=1):
        if isinstance(value, bool) or not isinstance(value, int | float | np.number):
            raise ObserverGainError(
                f"observer gain K_O[axis {axis}] = {value!r}: must be a number (s⁻¹)"
            )
    gains = [float(v) for v in raw]
    for axis, value in enumerate(gains, start=1):
        if not (math.isfinite(value) and value > 0.0):
            raise ObserverGainError(
                f"observer gain K_O[axis {axis}] = {value!r} s⁻¹: must be positive and finite"
            )
        if form == "exact":
            continue
        x = value * ts
        pole, limit = (1.0 - x, 1.0) if form == "euler" else ((2 - x) / (2 + x), 2.0)
        if pole < 0.0:
            raise ObserverGainError(
                f"observer gain K_O[axis {axis}] = {value:g} s⁻¹ with ts = {ts:g} s: "
                f"K_O·T = {x:g} > {limit:g} puts the {form} form's pole at {pole:.3g} < 0 "
                f"(alternating in sign, not a lag); lower K_O to {limit / ts:g} s⁻¹ or "
                "less, or use form='exact'"
            )
    return gains


@dataclass(frozen=True)
class MomentumObserver:
    """A discrete generalized-momentum observer (see the module docstring).

    Parameters
    ----------
    gain : float or tuple of float
        K_O (s⁻¹), one for all axes or one per axis.
    ts : float
        Sampling time T (s).
    form : {"exact", "euler", "trapezoidal"}
        Discretization.
    torque_hold : {"zoh", "linear"}
        How τ_m varies between samples.

    Raises
    ------
    ObserverGainError
        For K_O not a number, ≤ 0 or non-finite, and where the pole turns negative (alternating,
        not a lag): K_O T > 1 in the Euler form (unstable from 2), K_O T > 2 in the trapezoidal
        form; the message names the axis and the value.
    """

    gain: float | tuple[float, ...]
    ts: float = 1e-3
    form: ObserverForm = "exact"
    torque_hold: TorqueHold = "zoh"

    def __post_init__(self):
        if self.form not in ("exact", "euler", "trapezoidal"):
            raise ConfigError(f"observer form {self.form!r}: use exact, euler or trapezoidal")
        if self.torque_hold not in ("zoh", "linear"):
            raise ConfigError(f"torque_hold {self.torque_hold!r}: use zoh or linear")
        if not (math.isfinite(self.ts) and self.ts > 0.0):
            raise ConfigError(f"observer ts = {self.ts!r} s: must be positive and finite")
        gains = _checked_gains(self.gain, self.ts, self.form)
        object.__setattr__(self, "gain", tuple(gains) if len(gains) > 1 else gains[0])

    @property
    def label(self) -> str:
        """``"observer-K30"`` (gains joined by ``-`` when they differ per axis)."""
        gains = np.unique(np.atleast_1d(self.gain))
        return "observer-K" + "-".join(f"{g:g}" for g in gains)

    def gains(self, n: int) -> np.ndarray:
        """K_O per axis.

        Parameters
        ----------
        n : int
            Number of axes.

        Returns
        -------
        numpy.ndarray
            (n,) gains (s⁻¹).

        Raises
        ------
        ConfigError
            When the observer has neither one gain nor ``n``.
        """
        gains = np.atleast_1d(np.asarray(self.gain, dtype=float))
        if gains.size not in (1, n):
            raise ConfigError(f"observer has {gains.size} gains for {n} axes")
        return np.broadcast_to(gains, (n,)).copy()

    def coefficients(self, n: int) -> ObserverCoefficients:
        """The recursion's coefficients per axis, for the observer's form (module docstring).

        Parameters
        ----------
        n : int
            Number of axes.

        Returns
        -------
        ObserverCoefficients
            a, g, c0, c1 per axis, read-only (made once per observer and axis count: every
            recursion, drive and envelope asks for them).
        """
        return _coefficients(self, n)

    def recursion(self, drive: np.ndarray) -> np.ndarray:
        """r_k = a r_{k−1} + drive_k along axis 0, per axis, from r_0 = drive_0.

        Parameters
        ----------
        drive : numpy.ndarray
            (N, n) or (N, n, m) input of the recursion (:meth:`drive`).

        Returns
        -------
        numpy.ndarray
            The recursion's output, shaped as ``drive``.
        """
        coeffs = self.coefficients(drive.shape[1])
        if drive.ndim == 2:  # every axis in one compiled pass, bit for bit as lfilter's
            n = drive.shape[1]
            return first_order_filters(np.ones(n), np.zeros(n), -coeffs.a, drive, np.zeros(n))
        # lfilter runs fastest along a contiguous last axis: time last, per axis j.
        series = np.ascontiguousarray(np.moveaxis(drive, 0, -1))
        for j, pole in enumerate(coeffs.a):
            series[j] = scipy.signal.lfilter([1.0], [1.0, -pole], series[j], axis=-1)
        return np.moveaxis(series, -1, 0)

    def drive(self, p: np.ndarray, beta: np.ndarray, tau_m: np.ndarray | None) -> np.ndarray:
        """The drive g Δp_k − c0 u_k − c1 u_{k−1} (zero at k = 0), with u = τ_m + β.

        Parameters
        ----------
        p : numpy.ndarray
            (N, n) momentum p̂ (N·m·s), or (N, n, m) its regressor Y_p.
        beta : numpy.ndarray
            β̂ (N·m) or its regressor Y_u, shaped as ``p``.
        tau_m : numpy.ndarray or None
            (N, n) motor torque (N·m), held as ``torque_hold`` says; None to leave it out.

        Returns
        -------
        numpy.ndarray
            The drive, shaped as ``p``.
        """
        c = self.coefficients(p.shape[1])
        shape = (1, -1) + (1,) * (p.ndim - 2)
        g, c0, c1 = (v.reshape(shape) for v in (c.g, c.c0, c.c1))
        out = np.empty_like(p)
        out[0] = 0.0
        body = out[1:]  # in place: these arrays are (N, n, n_b) for the regressors
        np.subtract(p[1:], p[:-1], out=body)
        body *= g
        scratch = np.multiply(beta[1:], c0)
        body -= scratch
        np.multiply(beta[:-1], c1, out=scratch)
        body -= scratch
        if tau_m is not None:
            if self.torque_hold == "zoh":
                out[1:] -= (c0 + c1) * tau_m[:-1]
            else:
                out[1:] -= c0 * tau_m[1:] + c1 * tau_m[:-1]
        return out

    def residual(self, p: np.ndarray, beta: np.ndarray, tau_m: np.ndarray | None) -> np.ndarray:
        """The observer output r from p̂, β̂ and τ_m.

        Parameters
        ----------
        p : numpy.ndarray
            (N, n) momentum p̂ (N·m·s).
        beta : numpy.ndarray
            (N, n) β̂ = Ĉᵀq̇* − Ĝ − τ̂_f (N·m).
        tau_m : numpy.ndarray or None
            (N, n) motor torque (N·m); None for the χ-part only.

        Returns
        -------
        numpy.ndarray
            (N, n) residual r (N·m).
        """
        return self.recursion(self.drive(p, beta, tau_m))

    def filter_regressor(
        self, momentum_reg: np.ndarray, input_reg: np.ndarray, columns=None, initial=None
    ) -> np.ndarray:
        """Φ_O (N, n, m) with r(χ*) = Φ_O χ* − L[τ_m]: Y_p, Y_u through the observer.

        Parameters
        ----------
        momentum_reg, input_reg : numpy.ndarray
            Y_p and Y_u, (N, n, n_b).
        columns : array_like of int, optional
            The m base columns to filter (default all n_b).
        initial : numpy.ndarray, optional
            (n, m) Φ_O of the first sample, for a chunk that continues another
            (:func:`workbench.detection.observer_regressor.filtered_regressor`; the compiled
            path only). Default zeros.

        Returns
        -------
        numpy.ndarray
            (N, n, m) Φ_O.

        Notes
        -----
        Computed in one compiled pass (:mod:`workbench.detection.observer_regressor`) when a C
        compiler is there, else as :meth:`recursion` of :meth:`drive`; the two agree to the last
        bit.
        """
        if columns is None:
            columns = np.arange(momentum_reg.shape[-1])
        if not observer_regressor.available():
            if initial is not None:
                raise ToolchainError("a chunk of the observer regressor needs a C compiler")
            picked = (momentum_reg[..., columns], input_reg[..., columns])
            return self.recursion(self.drive(*picked, None))
        c = self.coefficients(momentum_reg.shape[1])
        return observer_regressor.filtered_regressor(
            momentum_reg, input_reg, columns, a=c.a, g=c.g, c0=c.c0, c1=c.c1, initial=initial
        )

    def filter_terms(self, terms: MomentumTerms, columns=None, initial=None) -> np.ndarray:
        """:meth:`filter_regressor` from the momentum terms' non-zeros of Y_p and Y_u.

        Parameters
        ----------
        terms : identification.momentum.MomentumTerms
            Y_p's and Y_u's structural non-zeros (and the Jacobians, unused here).
        columns : array_like of int, optional
            The m base columns to filter (default all n_b).
        initial : numpy.ndarray, optional
            As :meth:`filter_regressor`.

        Returns
        -------
        numpy.ndarray
            (N, n, m) Φ_O, equal to :meth:`filter_regressor` of the whole regressors to the
            last bit.

        Raises
        ------
        DimensionError
            For a column outside 0 … n_b − 1 or an ``initial`` row of another shape.
        ToolchainError
            When ``initial`` is given and no C compiler is there.
        """
        if columns is None:
            columns = np.arange(terms.pattern.n_b)
        if not observer_regressor.available():  # the numpy path on the columns alone
            return self.filter_regressor(*terms.regressors(columns), None, initial)
        c = self.coefficients(terms.pattern.n)
        return observer_regressor.filtered_terms(
            terms, columns, a=c.a, g=c.g, c0=c.c0, c1=c.c1, initial=initial
        )

    def lag(self, signal: np.ndarray) -> np.ndarray:
        """A signal entering as τ_ext does (ṗ = u + τ_ext, held like τ_m) through the lag.

        Parameters
        ----------
        signal : numpy.ndarray
            (N, n) torque, e.g. τ_ext (N·m).

        Returns
        -------
        numpy.ndarray
            (N, n) L[signal], what the residual ideally is (N·m).
        """
        c = self.coefficients(signal.shape[1])
        held = np.zeros_like(signal)
        if self.torque_hold == "zoh":
            held[1:] = (c.c0 + c.c1) * signal[:-1]
        else:
            held[1:] = c.c0 * signal[1:] + c.c1 * signal[:-1]
        return self.recursion(held)

    def step_fraction(self, duration: float) -> np.ndarray:
        """1 − e^{−K_O t}: the part of a step of τ_ext the lag has reached after ``duration``.

        A step of amplitude F crosses a threshold h within it when F ≥ h/(1 − e^{−K_O t}).

        Parameters
        ----------
        duration : float
            Time since the step (s).

        Returns
        -------
        numpy.ndarray
            The fraction per gain.
        """
        gains = np.atleast_1d(np.asarray(self.gain, dtype=float))
        return -np.expm1(-gains * duration)

    def step_delay(self, amplitude, threshold) -> np.ndarray:
        """t_d = −ln(1 − |h|/|F|)/K_O: when the lag's step response reaches the threshold ±h.

        The step response is F(1 − e^{−K_O t}); the delay is inf where |h| ≥ |F|, also for
        F = 0. Broadcast over the axes' gains and the thresholds.

        Parameters
        ----------
        amplitude : float or array_like
            Step amplitude F (N·m).
        threshold : float or array_like
            Threshold h (N·m).

        Returns
        -------
        numpy.ndarray
            t_d (s).
        """
        gains = np.atleast_1d(np.asarray(self.gain, dtype=float))
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.abs(np.asarray(threshold, dtype=float)) / np.abs(
                np.asarray(amplitude, dtype=float)
            )
            delay = -np.log1p(-np.minimum(ratio, 1.0)) / gains
        return np.where(ratio < 1.0, delay, np.inf)
