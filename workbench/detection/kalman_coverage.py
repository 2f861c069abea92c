"""Consistency of the Kalman detector, measured on collision-free Monte Carlo runs.

The record (the truth) is fixed; the filter's parameters vary, χ* = χ + δχ with δχ ~ N(0, Σ_χ*)
over seeded draws, the run's gains kept (the filter is linear in its free acceleration, so each
draw is one more column of the state pass, :func:`workbench.detection.kalman.kalman_states`).
Per axis:

- the rate at which the true τ_ext (zero here) leaves τ̂ ± k σ_τ̂, over draws and samples, beside
  the nominal P(|Z| > k); the same for the ideal model (χ* = χ, true velocities in ĥ), where only
  the encoders' quantization and the discretization remain; and the rate beyond the detector's
  whole threshold;
- the NEES of the τ_ext estimate, e²/P_ττ (mean 1 when consistent), over the draws and ideal;
  and the full state's NEES eᵀP⁻¹e, e = x − x̂ with x = [q, q̇, τ_ext (, τ̇_ext)] the plant's
  (mean b n when consistent), with the share of samples inside its two-sided 95 % χ² interval;
- the whiteness of the run's normalized innovations: their standard deviation (1), the largest
  |autocorrelation| at lags 1…20 and the share of those lags inside ±1.96/√N.

A persistent parametric error is an external torque to the filter (its white input-noise model
does not hold for it): the draws' rates and NEES show how far that is from consistent.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import scipy.stats

from filters import DiscreteFilter
from identification import DynamicModel
from workbench.detection.coverage import DRAW_CHUNK, nominal_rate
from workbench.detection.kalman import KalmanDesign, kalman_gains, kalman_states
from workbench.detection.kalman_analysis import kalman_signals, nominal_point
from workbench.detection.kalman_detector import kalman_envelope_bounds
from workbench.detection.kalman_model import free_acceleration, step_inputs
from workbench.detection.settings import AnalysisSettings
from workbench.detection.uncertainty import derived_seed
from workbench.simulation.recording import Recording

if TYPE_CHECKING:
    from workbench.detection.runs import DetectorRun

WHITENESS_LAGS = 20
"""Lags of the innovations' autocorrelation checked for whiteness."""


def innovation_whiteness(normalized: np.ndarray, *, lags: int = WHITENESS_LAGS) -> dict:
    """Standard deviation, largest |ρ_ℓ| (ℓ = 1…lags) and share of lags within ±1.96/√N.

    Parameters
    ----------
    normalized : numpy.ndarray
        (N, n) innovations over sqrt(S_jj).
    lags : int
        Lags checked.

    Returns
    -------
    dict
        ``std``, ``autocorr_max``, ``white_fraction``: each (n,).
    """
    centred = normalized - normalized.mean(axis=0)
    count = centred.shape[0]
    energy = np.sum(centred * centred, axis=0)
    rho = np.array(
        [np.sum(centred[lag:] * centred[:-lag], axis=0) / energy for lag in range(1, lags + 1)]
    )
    inside = np.abs(rho) <= 1.96 / np.sqrt(count)
    return {
        "std": normalized.std(axis=0),
        "autocorr_max": np.abs(rho).max(axis=0),
        "white_fraction": inside.mean(axis=0),
    }


def _draw_columns(model, record, signals, chi_draws) -> np.ndarray:
    """Free accelerations (N, n, D) of each drawn χ* on the measured motion."""
    tau_m = np.asarray(record.tau_m, dtype=float)
    return np.stack(
        [
            free_acceleration(model, signals.q, signals.qd, tau_m, chi, theta=signals.theta)
            for chi in chi_draws
        ],
        axis=-1,
    )


def _true_state(record: Recording, blocks: int) -> np.ndarray:
    """x = [q, q̇, τ_ext (, τ̇_ext = 0)] of the plant, (N, b n)."""
    parts = [record.q, record.qd, record.tau_ext]
    parts += [np.zeros_like(record.q)] * (blocks - 3)
    return np.concatenate([np.asarray(p, dtype=float) for p in parts], axis=1)


def kalman_coverage_rows(
    model: DynamicModel,
    record: Recording,
    run: DetectorRun,
    design: KalmanDesign,
    scheme: DiscreteFilter,
    settings: AnalysisSettings,
) -> list[dict]:
    """Coverage rows of one Kalman run on its collision-free record (module docstring).

    Parameters
    ----------
    model : identification.DynamicModel
        The rigid model.
    record : Recording
        The co-simulated record (the truth: ``q``, ``qd``, ``tau_ext``).
    run : DetectorRun
        The Kalman detector's run on it; the draws' seed derives from its label.
    design : KalmanDesign
        The filter's design.
    scheme : filters.DiscreteFilter
        Its velocity filter.
    settings : AnalysisSettings
        Draws, k, seed, settle samples and κ.

    Returns
    -------
    list of dict
        One row per axis.
    """
    n, k, skip = model.n, settings.k, settings.settle_samples
    uncertainty, analysis = run.parameters, run.analysis
    bounds = run.detector.bounds(model, record, settings)
    bound_d = kalman_envelope_bounds(scheme, *bounds.joint, settings).total_d
    signals = kalman_signals(
        model, record, uncertainty, scheme, kappa=settings.kappa, bound_d=bound_d
    )
    gains = kalman_gains(
        design, signals.minv, signals.input_covariance, signals.measurement_variance,
        keep_covariance=True, nominal=nominal_point(signals, settings.window),
    )  # fmt: skip
    rng = np.random.default_rng(derived_seed(settings.seed, f"coverage-{run.label}"))
    draws = settings.monte_carlo_draws
    deltas = rng.multivariate_normal(np.zeros(model.n_b), uncertainty.covariance, size=draws)
    truth = _true_state(record, design.blocks)[skip:]
    inverse = np.linalg.inv(gains.state_covariance[skip:])
    sigma = gains.torque_sigma(n)[skip:]
    threshold = run.envelopes.threshold()[skip:]
    size = design.blocks * n
    low, high = scipy.stats.chi2.ppf([0.025, 0.975], size)
    sums = dict.fromkeys(("band", "threshold", "nees_tau", "nees", "inside"), 0.0)
    for start in range(0, draws, DRAW_CHUNK):
        chis = model.base_values + deltas[start : start + DRAW_CHUNK]
        columns = step_inputs(model, _draw_columns(model, record, signals, chis))
        states = kalman_states(gains, signals.minv, columns, signals.q).states[skip:]
        error = truth[:, :, None] - states
        tau_error = error[:, 2 * n : 3 * n]
        sums["band"] = sums["band"] + np.sum(np.abs(tau_error) > k * sigma[..., None], axis=2)
        sums["threshold"] = sums["threshold"] + np.sum(
            np.abs(tau_error) > threshold[..., None], axis=2
        )
        sums["nees_tau"] = sums["nees_tau"] + np.sum(tau_error**2 / sigma[..., None] ** 2, axis=2)
        nees = np.einsum("kid,kij,kjd->kd", error, inverse, error, optimize=True)
        sums["nees"] += float(nees.sum())
        sums["inside"] += float(np.count_nonzero((nees >= low) & (nees <= high)))
    samples = truth.shape[0]
    ideal = analysis.filter_error[skip:]
    white = innovation_whiteness(analysis.normalized_innovations[skip:])
    rows = []
    for j in range(n):
        rows.append(
            {
                "axis": j + 1,
                "draws": draws,
                "k": k,
                "nominal_rate": nominal_rate(k),
                "outside_k_sigma_rate": float(sums["band"][:, j].mean() / draws),
                "outside_k_sigma_rate_ideal": float(np.mean(np.abs(ideal[:, j]) > k * sigma[:, j])),
                "outside_threshold_rate": float(sums["threshold"][:, j].mean() / draws),
                "nees_torque_mean": float(sums["nees_tau"][:, j].mean() / draws),
                "nees_torque_mean_ideal": float(np.mean(ideal[:, j] ** 2 / sigma[:, j] ** 2)),
                "nees_state_mean": sums["nees"] / (samples * draws),
                "nees_state_expected": float(size),
                "nees_state_inside_95": sums["inside"] / (samples * draws),
                "innovation_std": float(white["std"][j]),
                "innovation_autocorr_max": float(white["autocorr_max"][j]),
                "innovation_white_fraction": float(white["white_fraction"][j]),
            }
        )
    return rows
