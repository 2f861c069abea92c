"""Least-squares identification on synthetic data from the model itself (known truth)."""

from __future__ import annotations

import numpy as np
import pytest

from identification.estimate import Estimate
from identification.least_squares import (
    OrdinaryLeastSquares,
    WeightedLeastSquares,
    cross_validate,
    estimate,
)
from identification.observation import IdentificationError, observation_problem
from tests.helpers import random_states

NOISE_STD = np.array([1.0, 1.0, 0.5, 0.2, 0.2, 0.1])  # N·m per joint: heteroscedastic


def _noisy_problem(model, seed, count=1500):
    q, qd, qdd = random_states(model.robot, count, seed=seed)
    tau = model.inverse_dynamics(q, qd, qdd)
    noise = np.random.default_rng(seed + 1).normal(size=tau.shape) * NOISE_STD
    return observation_problem(model, (q, qd, qdd), tau + noise)


def test_noise_free_data_recover_the_true_base_parameters(tx40_model):
    """Exact states and torques: χ* = χ up to rounding amplified by cond(W) (≈40): 1e-9 relative
    to the largest parameter."""
    q, qd, qdd = random_states(tx40_model.robot, 300, seed=60)
    problem = observation_problem(tx40_model, (q, qd, qdd), tx40_model.inverse_dynamics(q, qd, qdd))
    for method in (OrdinaryLeastSquares(), WeightedLeastSquares()):
        result = estimate(problem, method=method)
        np.testing.assert_allclose(
            result.values,
            tx40_model.base_values,
            rtol=0,
            atol=1e-9 * np.max(np.abs(tx40_model.base_values)),
        )


def test_errors_are_consistent_with_the_reported_covariance(tx40_model):
    """Over 20 seeded repetitions, the sum of δχᵀ Σ⁻¹ δχ lies in the two-sided 99.9 % band of
    χ²(20 × 52) = [896, 1197] (measured 1039).

    For Gaussian errors with the reported covariance each quadratic form is χ²(52); a Σ 1.21×
    too large (σ 10 % too large) gives 858 and one 1.21× too small 1257, both outside; so does
    OLS's covariance on these heteroscedastic data. The one-sided "≥ 98 % within 3σ" that this
    replaces passed any inflated Σ."""
    from scipy import stats

    total = 0.0
    for seed in range(20):
        result = estimate(_noisy_problem(tx40_model, seed), method=WeightedLeastSquares())
        total += result.errors @ np.linalg.solve(result.covariance, result.errors)
    low, high = stats.chi2.ppf([0.0005, 0.9995], 20 * tx40_model.n_b)
    assert low <= total <= high, f"Σ δχᵀΣ⁻¹δχ = {total:.1f} outside [{low:.0f}, {high:.0f}]"


def test_weighted_is_not_worse_than_ordinary_on_heteroscedastic_data(tx40_model):
    """Gauss–Markov: with the right weights WLS has the smaller error covariance. Measured as the
    mean squared error over 12 repetitions, each parameter scaled by its WLS σ."""
    ols, wls = [], []
    for seed in range(100, 112):
        problem = _noisy_problem(tx40_model, seed)
        weighted = estimate(problem, method=WeightedLeastSquares())
        ordinary = estimate(problem, method=OrdinaryLeastSquares())
        wls.append(np.mean((weighted.errors / weighted.std) ** 2))
        ols.append(np.mean((ordinary.errors / weighted.std) ** 2))
    assert np.mean(wls) <= np.mean(ols)
    np.testing.assert_allclose(weighted.metadata["equation_std"], NOISE_STD, rtol=0.1)


def test_estimate_saves_and_loads(tmp_path, tx40_model):
    result = estimate(_noisy_problem(tx40_model, 7))
    path = result.save(tmp_path / "out" / "estimate.json")
    loaded = Estimate.load(path)
    np.testing.assert_array_equal(loaded.values, result.values)
    np.testing.assert_array_equal(loaded.covariance, result.covariance)
    assert loaded.names == result.names and loaded.method == "wls"
    frame = loaded.to_frame()
    assert list(frame.columns) == [
        "value",
        "std",
        "percent_std",
        "true_value",
        "error",
        "error_in_std",
    ]
    assert not list(tmp_path.glob("out/*.tmp"))  # the atomic write left nothing behind


def test_bad_estimate_file_names_the_file_and_field(tmp_path):
    from filters.errors import ConfigError

    path = tmp_path / "estimate.json"
    path.write_text('{"names": ["a"], "values": [1.0]}')
    with pytest.raises(ConfigError, match=r"estimate\.json: field 'covariance' is missing"):
        Estimate.load(path)


def test_rank_deficiency_names_the_unexcited_parameters(tx40_model):
    """Moving joint 6 only leaves the other joints' inertial parameters unexcited."""
    q, qd, qdd = random_states(tx40_model.robot, 200, seed=61)
    for state in (qd, qdd):
        state[:, :5] = 0.0
    q[:, :5] = 0.3
    problem = observation_problem(tx40_model, (q, qd, qdd), tx40_model.inverse_dynamics(q, qd, qdd))
    with pytest.raises(IdentificationError, match=r"rank \d+ < 52.*does not excite.*Fv1"):
        estimate(problem)


def test_nan_rows_are_refused_with_count_and_position(tx40_model):
    q, qd, qdd = random_states(tx40_model.robot, 100, seed=62)
    tau = tx40_model.inverse_dynamics(q, qd, qdd)
    tau[[17, 40], 2] = np.nan
    q[41, 2] = np.inf  # (q1 does not enter the dynamics of an arm with a vertical first axis)
    problem = observation_problem(tx40_model, (q, qd, qdd), tau)
    with pytest.raises(IdentificationError, match=r"3 samples hold NaN or Inf.*17, 40, 41"):
        estimate(problem)


def test_too_few_samples_are_refused(tx40_model):
    q, qd, qdd = random_states(tx40_model.robot, 5, seed=63)
    problem = observation_problem(tx40_model, (q, qd, qdd), tx40_model.inverse_dynamics(q, qd, qdd))
    with pytest.raises(IdentificationError, match="too few samples"):
        estimate(problem)


def test_cross_validation_on_a_second_trajectory(tx40_model):
    """Prediction error on fresh data equals the noise level: relative RMS ≈ σ_noise/RMS(τ)
    (within 10 %, the sampling error of an RMS over 1500 samples is about 2 %)."""
    result = estimate(_noisy_problem(tx40_model, 8))
    check = _noisy_problem(tx40_model, 9)
    validation = cross_validate(result, check)
    np.testing.assert_allclose(validation.rms, NOISE_STD, rtol=0.1)
    assert np.all(validation.relative < 0.2)


def test_elastic_model_identifies_the_stiffness(elastic_model):
    """Elastic data that satisfy (2) exactly: θ = q + (M q̈ + C q̇ + G + τ_fa)/K, τ_m from (3) with
    θ̇, θ̈ by second-order central differences of a densely sampled θ. K is recovered to 1e-6
    relative (τ_m is computed from the same θ̇, θ̈, so the data are consistent to rounding)."""
    model = elastic_model
    t = np.arange(0.0, 6.0, 1e-3)
    frequencies = np.array([0.3, 0.45, 0.6, 0.75, 0.9, 1.05])
    phases = np.arange(6) * 0.7
    arg = 2 * np.pi * np.outer(t, frequencies) + phases
    omega = 2 * np.pi * frequencies
    q, qd, qdd = 0.4 * np.sin(arg), 0.4 * omega * np.cos(arg), -0.4 * omega**2 * np.sin(arg)
    stiffness = model.drive_constants()[1]
    theta = q + model.link_torque(q, qd, qdd, q) / stiffness  # link torque at θ = q has no K term
    thetad = np.gradient(theta, 1e-3, axis=0, edge_order=2)
    thetadd = np.gradient(thetad, 1e-3, axis=0, edge_order=2)
    inner = slice(10, -10)
    states = [s[inner] for s in (q, qd, qdd, theta, thetad, thetadd)]
    tau_m = model.motor_torque(states[0], states[3], states[4], states[5])
    result = estimate(observation_problem(model, states, tau_m), method=OrdinaryLeastSquares())
    index = [model.base_names.index(f"K{j}") for j in range(1, 7)]
    np.testing.assert_allclose(result.values[index], stiffness, rtol=1e-6)
