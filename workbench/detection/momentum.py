"""The generalized-momentum residual (De Luca et al. 2006; Haddadin et al. 2017) and its errors.

With the momentum p = M(q) q̇ (total link and motor momentum M q̇ + J_mot θ̇ for elastic joints,
where the stiffness cancels, :mod:`identification.momentum`) and ṗ = u + τ_ext,
u = τ_m + Cᵀq̇ − G − τ_f, the observer

    r(t) = K_O [p̂(t) − p̂(0) − ∫₀ᵗ (τ_m + β̂ + r) ds],   β̂ = Ĉᵀq̇* − Ĝ − τ̂_f,

obeys ṙ = K_O (τ_ext − r) in the ideal case: r is τ_ext through a first-order lag of gain K_O
per axis, with the sign convention of the direct residual (16)–(18). It needs the velocity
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
import pandas as pd
import scipy.signal

from filters import DiscreteFilter, velocity_from_position
from filters.errors import ConfigError, DimensionError
from identification.momentum import MomentumModel
from workbench.detection import observer_regressor
from workbench.detection.residuals import without_coulomb
from workbench.detection.uncertainty import ParameterUncertainty

ObserverForm = Literal["euler", "trapezoidal", "exact"]
TorqueHold = Literal["zoh", "linear"]


class ObserverGainError(ConfigError):
    """An observer gain K_O that is not positive and finite, or unstable in the chosen form."""


@functools.lru_cache(maxsize=8)
def momentum_model(model) -> MomentumModel:
    """The (cached) :class:`identification.momentum.MomentumModel` of a dynamic model."""
    return MomentumModel(model)


@dataclass(frozen=True)
class ObserverCoefficients:
    """Per-axis coefficients (n,) of r_k = a r_{k−1} + g Δp_k − c0 u_k − c1 u_{k−1}."""

    a: np.ndarray
    g: np.ndarray
    c0: np.ndarray
    c1: np.ndarray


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
        """(n,) K_O per axis."""
        gains = np.atleast_1d(np.asarray(self.gain, dtype=float))
        if gains.size not in (1, n):
            raise ConfigError(f"observer has {gains.size} gains for {n} axes")
        return np.broadcast_to(gains, (n,)).copy()

    def coefficients(self, n: int) -> ObserverCoefficients:
        """The recursion's coefficients per axis (module docstring)."""
        kt = self.gains(n) * self.ts
        if self.form == "euler":
            return ObserverCoefficients(1.0 - kt, kt / self.ts, kt, np.zeros(n))
        if self.form == "trapezoidal":
            c = kt / (2.0 + kt)
            return ObserverCoefficients((2.0 - kt) / (2.0 + kt), 2.0 * c / self.ts, c, c)
        pole = np.exp(-kt)
        return ObserverCoefficients(
            pole, (1.0 - pole) / self.ts, (1.0 - pole) / 2, (1.0 - pole) / 2
        )

    def recursion(self, drive: np.ndarray) -> np.ndarray:
        """r_k = a r_{k−1} + drive_k along axis 0, per axis (drive (N, n) or (N, n, m))."""
        coeffs = self.coefficients(drive.shape[1])
        # lfilter runs fastest along a contiguous last axis: time last, per axis j.
        series = np.ascontiguousarray(np.moveaxis(drive, 0, -1))
        for j, pole in enumerate(coeffs.a):
            series[j] = scipy.signal.lfilter([1.0], [1.0, -pole], series[j], axis=-1)
        return np.moveaxis(series, -1, 0)

    def drive(self, p: np.ndarray, beta: np.ndarray, tau_m: np.ndarray | None) -> np.ndarray:
        """g Δp_k − c0 u_k − c1 u_{k−1} (zero at k = 0), with u = τ_m + β; p, β (N, n[, m])."""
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
        """The observer output r (N, n) from p̂, β̂ and τ_m (None: the χ-part only)."""
        return self.recursion(self.drive(p, beta, tau_m))

    def filter_regressor(
        self, momentum_reg: np.ndarray, input_reg: np.ndarray, columns=None
    ) -> np.ndarray:
        """Φ_O (N, n, m) with r(χ*) = Φ_O χ* − L[τ_m]: Y_p, Y_u through the observer.

        Parameters
        ----------
        momentum_reg, input_reg : numpy.ndarray
            Y_p and Y_u, (N, n, n_b).
        columns : array_like of int, optional
            The m base columns to filter (default all n_b).

        Notes
        -----
        Computed in one compiled pass (:mod:`workbench.detection.observer_regressor`) when a C
        compiler is there, else as :meth:`recursion` of :meth:`drive`; the two agree to the last
        bit.
        """
        if columns is None:
            columns = np.arange(momentum_reg.shape[-1])
        if not observer_regressor.available():
            picked = (momentum_reg[..., columns], input_reg[..., columns])
            return self.recursion(self.drive(*picked, None))
        c = self.coefficients(momentum_reg.shape[1])
        return observer_regressor.filtered_regressor(
            momentum_reg, input_reg, columns, a=c.a, g=c.g, c0=c.c0, c1=c.c1
        )

    def lag(self, signal: np.ndarray) -> np.ndarray:
        """A signal entering as τ_ext does (ṗ = u + τ_ext, held like τ_m) through the lag."""
        c = self.coefficients(signal.shape[1])
        held = np.zeros_like(signal)
        if self.torque_hold == "zoh":
            held[1:] = (c.c0 + c.c1) * signal[:-1]
        else:
            held[1:] = c.c0 * signal[1:] + c.c1 * signal[:-1]
        return self.recursion(held)

    def step_fraction(self, duration: float) -> np.ndarray:
        """1 − e^{−K_O t}: the part of a step of τ_ext the lag has reached after ``duration``
        seconds, per gain; a step of amplitude F crosses a threshold h within it when
        F ≥ h/(1 − e^{−K_O t})."""
        gains = np.atleast_1d(np.asarray(self.gain, dtype=float))
        return -np.expm1(-gains * duration)

    def step_delay(self, amplitude, threshold) -> np.ndarray:
        """t_d = −ln(1 − |h|/|F|)/K_O: when the lag's step response F(1 − e^{−K_O t}) reaches the
        threshold ±h (inf where |h| ≥ |F|, also for F = 0); broadcast over the axes' gains and
        the thresholds."""
        gains = np.atleast_1d(np.asarray(self.gain, dtype=float))
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.abs(np.asarray(threshold, dtype=float)) / np.abs(
                np.asarray(amplitude, dtype=float)
            )
            delay = -np.log1p(-np.minimum(ratio, 1.0)) / gains
        return np.where(ratio < 1.0, delay, np.inf)


@dataclass(frozen=True)
class VelocityStates:
    """Positions and velocity estimates q*, q̇* (and θ̇* of elastic joints) from a scheme."""

    q: np.ndarray
    qd: np.ndarray
    thetad: np.ndarray | None
    scheme: str


def estimate_velocities(record, scheme: DiscreteFilter, *, elastic: bool) -> VelocityStates:
    """q* = q_meas, q̇* = G q* and, for elastic joints, θ̇* = G θ*_meas (filters at rest)."""
    thetad = velocity_from_position(scheme, record.theta_meas) if elastic else None
    q = np.asarray(record.q_meas, dtype=float)
    return VelocityStates(q, velocity_from_position(scheme, q), thetad, scheme.name)


def true_velocities(record, *, elastic: bool) -> VelocityStates:
    """The plant's q, q̇ (and θ̇) as states."""
    return VelocityStates(record.q, record.qd, record.thetad if elastic else None, "true")


@dataclass(frozen=True)
class ObserverAnalysis:
    """The observer residual and, in simulation, its error terms (all (N, n), N·m).

    With the truth, r = L[τ_ext] + δr + δr_Coulomb + δr_T exactly, where δr = δr^p + δr^d.

    Attributes
    ----------
    timepts : numpy.ndarray
        (N,) time (s).
    residual : numpy.ndarray
        r, the observer output.
    momentum : numpy.ndarray
        p̂ = M̂(q*) q̇* (+ Ĵ_mot θ̇*), N·m·s.
    lagged_external : numpy.ndarray or None
        L[τ_ext]: the external torque through the lag (what r is ideally).
    exact_error, parametric_error, differentiation_error : numpy.ndarray or None
        δr (Coulomb left out, as (20)); δr^p = Φ_O(true states) δχ; δr^d = the change of r from
        the true velocities to the estimates, with χ*.
    discretization_error : numpy.ndarray or None
        δr_T = r(true states, χ) − L[τ_ext]: the discrete form's error on the plant's motion.
    coulomb_error : numpy.ndarray or None
        The Coulomb part of r(χ*, estimates) − r(χ, truth).
    states : VelocityStates
    observer : MomentumObserver
    """

    timepts: np.ndarray
    residual: np.ndarray
    momentum: np.ndarray
    lagged_external: np.ndarray | None
    exact_error: np.ndarray | None
    parametric_error: np.ndarray | None
    differentiation_error: np.ndarray | None
    discretization_error: np.ndarray | None
    coulomb_error: np.ndarray | None
    states: VelocityStates
    observer: MomentumObserver

    @property
    def gap(self) -> np.ndarray | None:
        """The observer's ε in the study's summary: its discretization error δr_T.

        Not the same quantity as the direct residual's |(20) − (21)|: on co-simulated data δr_T
        also holds the plant's Coulomb friction jumping within a step at velocity reversals
        (measured on tx40 T1: 0.5–5 N·m there, growing with K_O, against 1e-4–3e-3 N·m
        elsewhere), which the observer's Coulomb envelope covers."""
        return self.discretization_error

    def to_frame(self) -> pd.DataFrame:
        """Columns ``t``, ``r{j}``, ``p{j}`` and when known ``r_ext{j}``, ``dtau{j}``,
        ``dtau_p{j}``, ``dtau_d{j}``, ``eps{j}`` (δr_T), ``dtau_c{j}``."""
        blocks = {
            "r": self.residual,
            "p": self.momentum,
            "r_ext": self.lagged_external,
            "dtau": self.exact_error,
            "dtau_p": self.parametric_error,
            "dtau_d": self.differentiation_error,
            "eps": self.discretization_error,
            "dtau_c": self.coulomb_error,
        }
        columns = {"t": self.timepts}
        for prefix, values in blocks.items():
            if values is not None:
                columns.update({f"{prefix}{j + 1}": values[:, j] for j in range(values.shape[1])})
        return pd.DataFrame(columns)


def _model_part(momentum: MomentumModel, observer, states: VelocityStates, params) -> np.ndarray:
    p, beta = momentum.values(states.q, states.qd, states.thetad, params)
    return observer.residual(p, beta, None)


def check_observer_inputs(
    model,
    record,
    scheme: DiscreteFilter,
    observer: MomentumObserver,
    *,
    with_truth: bool,
    states: VelocityStates | None = None,
) -> None:
    """Refuse a record the observer cannot run on, before any work.

    Raises
    ------
    DimensionError
        A signal the run needs is missing (``theta_meas`` of an elastic plant; the plant's
        ``q``, ``qd``, ``tau_ext`` for the error terms) or ``tau_m`` is not (N, n).
    ConfigError
        The record, the velocity filter and the observer do not share one sampling time.
    """
    needed = ["timepts", "tau_m"] + ([] if states is not None else ["q_meas"])
    if model.elastic and states is None:
        needed.append("theta_meas")
    if with_truth:
        needed += ["q", "qd", "tau_ext"] + (["thetad"] if model.elastic else [])
    missing = [name for name in needed if getattr(record, name, None) is None]
    if missing:
        raise DimensionError(
            f"the observer's record has no {', '.join(missing)} (needed: {', '.join(needed)})"
        )
    timepts = np.asarray(record.timepts, dtype=float)
    shape = np.shape(record.tau_m)
    if shape != (timepts.size, model.n):
        raise DimensionError(f"tau_m has shape {shape}, expected ({timepts.size}, {model.n})")
    step = float(timepts[1] - timepts[0]) if timepts.size > 1 else observer.ts
    for what, ts in (("the record's time step", step), (f"filter {scheme.name}'s ts", scheme.ts)):
        if not math.isclose(ts, observer.ts, rel_tol=1e-6):
            raise ConfigError(
                f"{what} is {ts:g} s but the observer's ts is {observer.ts:g} s: they must agree"
            )


def observer_residual(
    model,
    record,
    uncertainty: ParameterUncertainty,
    scheme: DiscreteFilter,
    observer: MomentumObserver,
    *,
    with_truth: bool = True,
    states: VelocityStates | None = None,
) -> ObserverAnalysis:
    """Run the momentum observer on recorded signals and split its error terms.

    Parameters
    ----------
    model : identification.DynamicModel
        Rigid or elastic model (true parameters :attr:`base_values`).
    record
        ``timepts``, ``q_meas``, ``tau_m`` (and ``theta_meas`` for elastic models); for the error
        terms the plant's ``q``, ``qd`` (``thetad``) and ``tau_ext``
        (a :class:`workbench.simulation.recording.ClosedLoopResult`).
    uncertainty : ParameterUncertainty
        χ* (and the truth, for δχ).
    scheme : filters.DiscreteFilter
        Velocity estimation q̇* = G q*.
    observer : MomentumObserver
        Gain and discrete form.
    with_truth : bool
        Compute the error terms.
    states : VelocityStates, optional
        Instead of estimating from ``record`` with ``scheme``.
    """
    check_observer_inputs(model, record, scheme, observer, with_truth=with_truth, states=states)
    momentum = momentum_model(model)
    states = states or estimate_velocities(record, scheme, elastic=model.elastic)
    chi_star = uncertainty.estimate
    p, beta = momentum.values(states.q, states.qd, states.thetad, chi_star)
    residual = observer.residual(p, beta, np.asarray(record.tau_m, dtype=float))
    terms = dict.fromkeys(("lagged", "exact", "parametric", "differentiation", "discrete", "c"))
    if with_truth:
        terms = _error_terms(model, momentum, observer, record, states, chi_star, residual)
    return ObserverAnalysis(
        timepts=np.asarray(record.timepts),
        residual=residual,
        momentum=p,
        lagged_external=terms["lagged"],
        exact_error=terms["exact"],
        parametric_error=terms["parametric"],
        differentiation_error=terms["differentiation"],
        discretization_error=terms["discrete"],
        coulomb_error=terms["c"],
        states=states,
        observer=observer,
    )


def _error_terms(model, momentum, observer, record, states, chi_star, residual) -> dict:
    names, chi = model.base_names, model.base_values
    star, true = without_coulomb(chi_star, names), without_coulomb(chi, names)
    truth = true_velocities(record, elastic=model.elastic)
    est_star = _model_part(momentum, observer, states, star)
    true_star = _model_part(momentum, observer, truth, star)
    true_true = _model_part(momentum, observer, truth, true)
    lagged = observer.lag(np.asarray(record.tau_ext, dtype=float))
    truth_full = _model_part(momentum, observer, truth, chi)
    est_full = _model_part(momentum, observer, states, chi_star)
    tau_part = residual - est_full  # −L[τ_m]: the same for every state and parameter vector
    return {
        "lagged": lagged,
        "exact": est_star - true_true,
        "parametric": true_star - true_true,
        "differentiation": est_star - true_star,
        "discrete": truth_full + tau_part - lagged,
        "c": (est_full - est_star) - (truth_full - true_true),
    }
