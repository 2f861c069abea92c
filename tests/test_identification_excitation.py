"""Exciting trajectories and data conditioning for identification."""

from __future__ import annotations

import numpy as np
import pytest

from identification.conditioning import (
    Conditioning,
    conditioned_problem,
    differentiate,
    sampling_time_of,
)
from identification.excitation import (
    JointLimits,
    _criterion_and_gradient,
    optimize_excitation,
    random_fourier_trajectory,
)
from identification.fourier import fit_to_limits
from identification.least_squares import estimate
from identification.observation import IdentificationError


@pytest.fixture(scope="module")
def limits(tx40_model):
    return JointLimits.from_robot(tx40_model.robot)


def test_fourier_derivatives_are_the_derivatives_of_the_positions(limits):
    """q̇, q̈ of the series against fourth-order central differences of q at h = 1e-4 s
    (truncation ≈ h⁴ q⁽⁵⁾ ≈ 1e-15, rounding ≈ ε|q|/h ≈ 1e-11: tolerance 1e-8 rad/s)."""
    trajectory = random_fourier_trajectory(6, limits=limits, seed=70)
    t = np.linspace(1.0, 2.0, 11)
    h = 1e-4
    q = [trajectory.evaluate(t + k * h)[0] for k in (-2, -1, 1, 2)]
    numeric = (q[0] - 8 * q[1] + 8 * q[2] - q[3]) / (12 * h)
    np.testing.assert_allclose(trajectory.evaluate(t)[1], numeric, rtol=0, atol=1e-8)
    qd = [trajectory.evaluate(t + k * h)[1] for k in (-2, -1, 1, 2)]
    numeric = (qd[0] - 8 * qd[1] + 8 * qd[2] - qd[3]) / (12 * h)
    np.testing.assert_allclose(trajectory.evaluate(t)[2], numeric, rtol=0, atol=1e-7)


def test_fitted_trajectory_respects_the_limits(limits):
    trajectory = fit_to_limits(random_fourier_trajectory(6, limits=limits, seed=71), limits)
    q, qd, qdd = trajectory.evaluate(np.linspace(0, trajectory.period, 5001))
    tolerance = 1e-3  # the fit checks 400 points a period; in between the excess is this small
    assert np.all(q <= limits.q_max + tolerance) and np.all(q >= limits.q_min - tolerance)
    assert np.all(np.abs(qd) <= limits.qd_max * (1 + tolerance))
    assert np.all(np.abs(qdd) <= limits.qdd_max * (1 + tolerance))


@pytest.mark.parametrize("criterion", ["condition", "d-optimality"])
def test_criterion_gradient_matches_finite_differences(criterion):
    """∂f/∂W by SVD against central differences (h = 1e-6): truncation O(h²) ≈ 1e-12, rounding
    ε|f|/h ≈ 1e-9; tolerance 1e-5 of the largest gradient entry."""
    rng = np.random.default_rng(72)
    matrix = rng.normal(size=(40, 7)) * np.arange(1, 8)
    _, gradient = _criterion_and_gradient(matrix, criterion)
    numeric = np.zeros_like(matrix)
    for index in np.ndindex(matrix.shape):
        step = np.zeros_like(matrix)
        step[index] = 1e-6
        numeric[index] = (
            _criterion_and_gradient(matrix + step, criterion)[0]
            - _criterion_and_gradient(matrix - step, criterion)[0]
        ) / 2e-6
    np.testing.assert_allclose(gradient, numeric, rtol=0, atol=1e-5 * np.max(np.abs(gradient)))


def test_optimized_trajectory_is_better_conditioned_and_feasible(tx40_model, limits):
    """IPOPT from a seeded start lowers cond(W_s), keeps the limits (to 1e-5 rad between the
    check points, inside the 10 % margin of the robot's own limits) and starts at rest."""
    calls = []
    result = optimize_excitation(
        tx40_model,
        harmonics=4,
        samples=60,
        max_iterations=12,
        seed=3,
        progress=lambda done, total: calls.append((done, total)),
    )
    assert result.after < result.before
    q, qd, qdd = result.trajectory.evaluate(np.linspace(0, result.trajectory.period, 8001))
    assert np.all(q <= limits.q_max + 1e-5) and np.all(q >= limits.q_min - 1e-5)
    assert np.all(np.abs(qd) <= limits.qd_max * (1 + 1e-6))
    assert np.all(np.abs(qdd) <= limits.qdd_max * (1 + 1e-6))
    np.testing.assert_allclose(qd[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(qdd[0], 0.0, atol=1e-12)
    assert calls and calls[-1][1] == 12


def test_optimization_is_reproducible(tx40_model):
    runs = [
        optimize_excitation(tx40_model, harmonics=3, samples=40, max_iterations=4, seed=5)
        for _ in range(2)
    ]
    np.testing.assert_array_equal(
        runs[0].trajectory.coefficients(), runs[1].trajectory.coefficients()
    )


@pytest.mark.parametrize("derivative", ["central", "D1"])
def test_noise_free_record_identifies_the_parameters(tx40_model, limits, derivative):
    """Exact positions and torques through the conditioning chain: errors come only from the
    finite differences (both O(h²) q⁽³⁾; measured 1e-6): 1e-5 of the largest χ."""
    trajectory = random_fourier_trajectory(6, limits=limits, seed=73)
    t = np.arange(0.0, 20.0, 1e-3)
    q, qd, qdd = trajectory.evaluate(t)
    tau = tx40_model.inverse_dynamics(q, qd, qdd)
    conditioning = Conditioning(position_cutoff=None, derivative=derivative)
    result = estimate(conditioned_problem(tx40_model, t, q, tau, conditioning=conditioning))
    scale = np.max(np.abs(tx40_model.base_values))
    np.testing.assert_allclose(result.values, tx40_model.base_values, rtol=0, atol=1e-5 * scale)


def test_realigned_d1_is_a_centred_derivative():
    """D1 (11) is antisymmetric FIR: realigned by its 2-sample delay it is the centred difference
    [2(x₊₂ − x₋₂) + (x₊₁ − x₋₁)]/(10T), whose Taylor expansion gives x' + (34/60) T² x‴ + O(T⁴).
    On sin(ωt), ω = 3 rad/s, T = 1 ms, the error must be that term to 1e-10 (the O(T⁴) rest)."""
    omega, ts = 3.0, 1e-3
    t = np.arange(0.0, 2.0, ts)
    first, _ = differentiate(np.sin(omega * t)[:, None], ts, "D1")
    inner = slice(10, -10)
    error = first[inner, 0] - omega * np.cos(omega * t[inner])
    leading = -(34.0 / 60.0) * ts**2 * omega**3 * np.cos(omega * t[inner])
    np.testing.assert_allclose(error, leading, rtol=0, atol=1e-10)


def test_sampling_checks():
    t = np.arange(0.0, 1.0, 1e-3)
    assert sampling_time_of(t) == pytest.approx(1e-3, rel=1e-9)
    with pytest.raises(IdentificationError, match=r"not at ts = 0\.002"):
        sampling_time_of(t, ts=2e-3)
    uneven = t.copy()
    uneven[500:] += 5e-4
    with pytest.raises(IdentificationError, match="between samples 499 and 500"):
        sampling_time_of(uneven)


def test_bad_conditioning_and_short_records_are_refused(tx40_model):
    t = np.arange(0.0, 0.15, 1e-3)
    q = np.zeros((t.size, 6))
    with pytest.raises(IdentificationError, match="position_cutoff = 900"):
        conditioned_problem(tx40_model, t, q, q, conditioning=Conditioning(position_cutoff=900))
    with pytest.raises(IdentificationError, match="too short"):
        conditioned_problem(tx40_model, t, q, q)
