"""The Kalman detector on a record: its model signals, estimate, error split and threshold.

The filter (:mod:`workbench.detection.kalman`) is linear in its inputs, so its estimate with the
true parameters or the true velocities is the same filter run on other free accelerations; with
A = (χ*, q̇*), A₀ = (χ* without Coulomb, q̇*), B₀ = (χ* without Coulomb, q̇), C₀ = (χ without
Coulomb, q̇) and C = (χ, q̇) on the plant's motion, the estimate's error splits exactly as

    τ̂(A) − τ_ext = [τ̂(B₀) − τ̂(C₀)]  (parametric)  + [τ̂(A₀) − τ̂(B₀)]  (velocity estimate in ĥ)
                  + [τ̂(A) − τ̂(A₀) − τ̂(C) + τ̂(C₀)]  (Coulomb)  + [τ̂(C) − τ_ext]  (the filter's own).

Since τ̂ settles where M̂ q̈ + ĥ − τ_m = τ_ext + φ δχ (the direct residual's (19) at the true
acceleration), a persistent parametric error is an external torque to the filter: it cannot
tell them apart, and its own σ_τ̂ does not cover it. The threshold is therefore

    h = k σ_τ̂ + k σ_p + Σ_j |Ĉ + F̂_v|_ij b_d,j + (k σ_Fs + 2|F̂_s| in the reversal zone),

the filter's band, then what it cannot represent: the parametric error along the motion
(σ_p of (21) with φ at (q*, q̇*, a*)), the velocity estimate's error through ĥ (the direct
residual's (21) term with b_d = A_d + kσ_d), and the Coulomb uncertainty of the reversal zone
(:func:`workbench.detection.envelopes.reversal_zone`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from filters import DiscreteFilter, derivative_bounds, quantization_variance
from identification import DynamicModel
from workbench.detection.envelopes import (
    Envelopes,
    differentiation_halfwidth,
    filter_memory,
    reversal_zone,
)
from workbench.detection.kalman import KalmanDesign, KalmanGains, kalman_gains, kalman_states
from workbench.detection.kalman_model import (
    free_acceleration,
    free_drive,
    input_covariance,
    inverse_and_acceleration,
    link_coulomb_constants,
    link_stiffness,
    step_inputs,
)
from workbench.detection.momentum import estimate_velocities
from workbench.detection.residuals import EstimatedStates, without_coulomb
from workbench.detection.uncertainty import ParameterUncertainty
from workbench.simulation.recording import Recording, frame_from_blocks


@dataclass(frozen=True)
class KalmanSignals:
    """What the filter runs on, from the encoders and τ_m (all along the record).

    Parameters
    ----------
    q : numpy.ndarray
        (N, n) encoder positions q* (rad).
    qd : numpy.ndarray
        (N, n) velocity estimates q̇* = G q* (rad/s).
    minv : numpy.ndarray
        (N, n, n) M̂(q*)⁻¹ with χ*.
    acceleration : numpy.ndarray
        (N, n) free acceleration a* = M̂⁻¹(τ_m − ĥ(q*, q̇*)) at the samples (rad/s²; the link
        side's of (2) if elastic, the filter's step input then its trapezoid).
    sigma_p : numpy.ndarray
        (N, n) σ_p: the parametric part of Σ_u's diagonal, square-rooted (N·m).
    input_covariance : numpy.ndarray
        (N, n, n) Σ_u = φ Σ_χ* φᵀ + the Coulomb variance (N·m)².
    zone : numpy.ndarray
        (N, n) the reversal zone.
    measurement_variance : numpy.ndarray
        (n,) κ²/12 (rad²).
    theta : numpy.ndarray or None
        (N, n) motor encoders θ* (rad) of an elastic model's link-side form, else None.
    """

    q: np.ndarray
    qd: np.ndarray
    minv: np.ndarray
    acceleration: np.ndarray
    sigma_p: np.ndarray
    input_covariance: np.ndarray
    zone: np.ndarray
    measurement_variance: np.ndarray
    theta: np.ndarray | None = None


def signals_on(
    model: DynamicModel,
    q: np.ndarray,
    qd: np.ndarray,
    tau_m: np.ndarray,
    uncertainty: ParameterUncertainty,
    zone: np.ndarray,
    *,
    kappa: float,
    theta: np.ndarray | None = None,
) -> KalmanSignals:
    """M̂⁻¹, a*, Σ_u sample by sample on given q*, q̇*, τ_m and reversal zone (any chunk).

    For an elastic model (link-side form) a* is driven by K̂ (θ* − q*) and Σ_u adds the
    encoders' quantization through the spring, 2 K̂² κ²/12 (both encoders, independent).

    Parameters
    ----------
    model : identification.DynamicModel
        The rigid or elastic model.
    q, qd, tau_m : numpy.ndarray
        (N, n) encoder positions (rad), velocity estimates (rad/s), motor torques (N·m).
    uncertainty : ParameterUncertainty
        χ* and Σ_χ*.
    zone : numpy.ndarray
        (N, n) the reversal zone.
    kappa : float
        Encoder resolution κ (rad).
    theta : numpy.ndarray, optional
        (N, n) motor encoders θ* (rad); required for an elastic model.

    Returns
    -------
    KalmanSignals
    """
    chi_star = uncertainty.estimate
    mass = model.mass_matrix(q, chi_star)
    drive = free_drive(model, q, qd, tau_m, chi_star, theta)
    minv, acceleration = inverse_and_acceleration(mass, drive)
    states = (q, qd, acceleration) + ((theta,) if model.elastic else ())
    parametric = input_covariance(model, states, uncertainty.covariance)
    sigma_p = np.sqrt(np.maximum(np.einsum("kii->ki", parametric), 0.0))
    level, std = link_coulomb_constants(model, uncertainty)
    coulomb = std**2 + (2.0 * level) ** 2 / 3.0 * zone  # uniform within ±2|F_s*| in the zone
    if model.elastic:
        coulomb = coulomb + 2.0 * link_stiffness(model, chi_star) ** 2 * quantization_variance(
            kappa
        )
    total = parametric.copy()
    total[:, np.arange(model.n), np.arange(model.n)] += coulomb
    return KalmanSignals(
        q=q,
        qd=qd,
        minv=minv,
        acceleration=acceleration,
        sigma_p=sigma_p,
        input_covariance=total,
        zone=zone,
        measurement_variance=np.full(model.n, quantization_variance(kappa)),
        theta=theta,
    )


def kalman_signals(
    model: DynamicModel,
    record: Recording,
    uncertainty: ParameterUncertainty,
    scheme: DiscreteFilter,
    *,
    kappa: float,
    bound_d: np.ndarray,
) -> KalmanSignals:
    """M̂⁻¹, a*, Σ_u and the reversal zone along the record's measured motion.

    Parameters
    ----------
    model : identification.DynamicModel
        The rigid or elastic model.
    record : Recording
        ``q_meas`` and ``tau_m`` (and ``theta_meas``, elastic).
    uncertainty : ParameterUncertainty
        χ* and Σ_χ*.
    scheme : filters.DiscreteFilter
        The velocity filter of q̇*.
    kappa : float
        Encoder resolution κ (rad).
    bound_d : numpy.ndarray
        (n,) b_d = A_d + kσ_d of the velocity estimate (rad/s): the reversal zone's width.

    Returns
    -------
    KalmanSignals
    """
    states = estimate_velocities(record, scheme, elastic=False)
    zone = reversal_zone(states.qd, bound_d, filter_memory(scheme))
    tau_m = np.asarray(record.tau_m, dtype=float)
    theta = np.asarray(record.theta_meas, dtype=float) if model.elastic else None
    return signals_on(
        model, states.q, states.qd, tau_m, uncertainty, zone, kappa=kappa, theta=theta
    )


def nominal_point(signals: KalmanSignals, window: slice) -> tuple[np.ndarray, np.ndarray]:
    """The steady-state design's M̂⁻¹ and Σ_u: their means over the settled samples.

    Parameters
    ----------
    signals : KalmanSignals
        Along the record.
    window : slice
        The settled samples.

    Returns
    -------
    tuple of numpy.ndarray
        (n, n) each.
    """
    return signals.minv[window].mean(axis=0), signals.input_covariance[window].mean(axis=0)


@dataclass(frozen=True)
class KalmanAnalysis:
    """The Kalman estimate of τ_ext and, in simulation, its error split (all (N, n), N·m).

    Parameters
    ----------
    timepts : numpy.ndarray
        (N,) time (s).
    residual : numpy.ndarray
        τ̂_ext, the detector's residual.
    sigma : numpy.ndarray
        σ_τ̂ = sqrt(P_ττ), the filter's own standard deviation of it.
    innovations : numpy.ndarray
        (N, n) y − H x⁻ (rad).
    normalized_innovations : numpy.ndarray
        (N, n) innovations over sqrt(S_jj).
    exact_error : numpy.ndarray or None
        τ̂(A₀) − τ̂(C₀): the error without Coulomb friction (module docstring).
    parametric_error : numpy.ndarray or None
        τ̂(B₀) − τ̂(C₀).
    differentiation_error : numpy.ndarray or None
        τ̂(A₀) − τ̂(B₀): the velocity estimate q̇* in ĥ.
    coulomb_error : numpy.ndarray or None
        τ̂(A) − τ̂(A₀) − τ̂(C) + τ̂(C₀).
    filter_error : numpy.ndarray or None
        τ̂(C) − τ_ext: the filter's own error with the true model and velocities.
    states : EstimatedStates
        q*, q̇* and the free acceleration a* (as q̈) the filter ran on.
    gains : KalmanGains
        Its gains and covariances.
    """

    timepts: np.ndarray
    residual: np.ndarray
    sigma: np.ndarray
    innovations: np.ndarray
    normalized_innovations: np.ndarray
    exact_error: np.ndarray | None
    parametric_error: np.ndarray | None
    differentiation_error: np.ndarray | None
    coulomb_error: np.ndarray | None
    filter_error: np.ndarray | None
    states: EstimatedStates
    gains: KalmanGains

    @property
    def gap(self) -> np.ndarray | None:
        """The summary's ε of the Kalman detector: |τ̂(C) − τ_ext|, the filter's own error."""
        return None if self.filter_error is None else np.abs(self.filter_error)

    def to_frame(self) -> pd.DataFrame:
        """The estimate, its σ, the innovations and the error terms as one table.

        Returns
        -------
        pandas.DataFrame
            Columns ``t``, ``r{j}``, ``sigma{j}``, ``nu{j}`` and when known ``dtau{j}``,
            ``dtau_p{j}``, ``dtau_d{j}``, ``dtau_c{j}``, ``eps{j}``.
        """
        blocks = {
            "r": self.residual,
            "sigma": self.sigma,
            "nu": self.innovations,
            "dtau": self.exact_error,
            "dtau_p": self.parametric_error,
            "dtau_d": self.differentiation_error,
            "dtau_c": self.coulomb_error,
            "eps": self.filter_error,
        }
        return frame_from_blocks(self.timepts, blocks)


def _truth_columns(model, record, signals, uncertainty) -> np.ndarray:
    """Free accelerations of A₀, B₀, C₀, C (module docstring), (N, n, 4)."""
    names = model.base_names
    star_nc = without_coulomb(uncertainty.estimate, names)
    true, true_nc = model.base_values, without_coulomb(model.base_values, names)
    tau_m = np.asarray(record.tau_m, dtype=float)
    q_true, qd_true = np.asarray(record.q), np.asarray(record.qd)
    q, qd, theta = signals.q, signals.qd, signals.theta
    theta_true = np.asarray(record.theta) if model.elastic else None
    columns = [
        free_acceleration(model, q, qd, tau_m, star_nc, theta=theta),
        free_acceleration(model, q, qd_true, tau_m, star_nc, theta=theta),
        free_acceleration(model, q_true, qd_true, tau_m, true_nc, theta=theta_true),
        free_acceleration(model, q_true, qd_true, tau_m, true, theta=theta_true),
    ]
    # Each column's a enters with the design's M̂⁻¹ on τ_ext; its own M only shapes a.
    return np.stack(columns, axis=-1)


def kalman_estimate(
    model: DynamicModel,
    record: Recording,
    signals: KalmanSignals,
    uncertainty: ParameterUncertainty,
    design: KalmanDesign,
    *,
    with_truth: bool = True,
    keep_covariance: bool = False,
    nominal: tuple[np.ndarray, np.ndarray] | None = None,
) -> KalmanAnalysis:
    """Run the Kalman filter on a record and, with the truth, split its error.

    Parameters
    ----------
    model : identification.DynamicModel
        The rigid model (true parameters ``base_values``).
    record : Recording
        ``q_meas``, ``tau_m``; for the error split the plant's ``q``, ``qd``, ``tau_ext``.
    signals : KalmanSignals
        From :func:`kalman_signals`.
    uncertainty : ParameterUncertainty
        χ* (its parameters without Coulomb for the split).
    design : KalmanDesign
        Intensity, model and gain.
    with_truth : bool
        Compute the error split.
    keep_covariance : bool
        Keep every P_k in the gains (the NEES needs them).
    nominal : tuple of numpy.ndarray, optional
        M̂⁻¹ and Σ_u of the steady-state gain (:func:`nominal_point`); default their means over
        the record.

    Returns
    -------
    KalmanAnalysis
    """
    n = model.n
    gains = kalman_gains(
        design, signals.minv, signals.input_covariance, signals.measurement_variance,
        keep_covariance=keep_covariance, nominal=nominal,
    )  # fmt: skip
    columns = signals.acceleration[..., None]
    if with_truth:
        truth = _truth_columns(model, record, signals, uncertainty)
        columns = np.concatenate([columns, truth], axis=-1)
    passed = kalman_states(gains, signals.minv, step_inputs(model, columns), signals.q)
    torque = passed.torque(n)
    innovations = passed.innovations[..., 0]
    s_diag = np.einsum("kii->ki", gains.innovation_covariance)
    terms = dict.fromkeys(("exact", "parametric", "differentiation", "coulomb", "filter"))
    if with_truth:
        a, a0, b0, c0, c = (torque[..., i] for i in range(5))
        terms = {
            "exact": a0 - c0,
            "parametric": b0 - c0,
            "differentiation": a0 - b0,
            "coulomb": (a - a0) - (c - c0),
            "filter": c - np.asarray(record.tau_ext, dtype=float),
        }
    return KalmanAnalysis(
        timepts=np.asarray(record.timepts),
        residual=torque[..., 0],
        sigma=gains.torque_sigma(n),
        innovations=innovations,
        normalized_innovations=innovations / np.sqrt(s_diag),
        exact_error=terms["exact"],
        parametric_error=terms["parametric"],
        differentiation_error=terms["differentiation"],
        coulomb_error=terms["coulomb"],
        filter_error=terms["filter"],
        states=EstimatedStates(signals.q, signals.qd, signals.acceleration, "kalman"),
        gains=gains,
    )


def kalman_envelopes(
    model: DynamicModel,
    analysis: KalmanAnalysis,
    signals: KalmanSignals,
    uncertainty: ParameterUncertainty,
    scheme: DiscreteFilter,
    *,
    v_max: np.ndarray,
    a_max: np.ndarray,
    kappa: float,
    k: float,
    memory: int = 0,
) -> Envelopes:
    """The Kalman detector's threshold parts (module docstring) as :class:`Envelopes`.

    ``parametric`` is k σ_p, ``differentiation`` the filter's band k σ_τ̂ plus the velocity
    estimate's term, ``coulomb`` k σ_Fs + 2|F_s*| in the reversal zone widened by ``memory``
    samples (the filter's own memory of the zone's Coulomb error).

    Parameters
    ----------
    model : identification.DynamicModel
        The rigid model.
    analysis : KalmanAnalysis
        The filter's run (its σ_τ̂).
    signals : KalmanSignals
        σ_p and the reversal zone.
    uncertainty : ParameterUncertainty
        χ* and Σ_χ*.
    scheme : filters.DiscreteFilter
        The velocity filter of q̇*.
    v_max, a_max : numpy.ndarray
        (n,) motion bounds of b_d.
    kappa : float
        Encoder resolution κ (rad).
    k : float
        Coverage factor.
    memory : int
        Samples the filter remembers the zone's error beyond the velocity filter's memory
        (:func:`workbench.detection.kalman_detector.coulomb_memory`).

    Returns
    -------
    Envelopes
    """
    bounds = derivative_bounds(
        scheme, v_max=v_max, a_max=a_max, noise_variance=quantization_variance(kappa), k=k
    )
    velocity = differentiation_halfwidth(
        model, analysis.states, uncertainty.estimate, bounds.total_d, np.zeros(model.n)
    )
    level, std = link_coulomb_constants(model, uncertainty)
    zone = reversal_zone(analysis.states.qd, bounds.total_d, filter_memory(scheme) + memory)
    return Envelopes(
        timepts=analysis.timepts,
        k=k,
        sigma_p=signals.sigma_p,
        parametric=k * signals.sigma_p,
        differentiation=k * analysis.sigma + velocity,
        coulomb=k * std + 2.0 * level * zone,
        derivative_bounds=bounds,
    )
