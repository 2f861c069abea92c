"""The closed loop around the plant FMU: tracking, encoders, collisions, noise, recording."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose, assert_array_equal

from fmus.build import build_plant_fmu
from identification import DynamicModel, load_robot
from identification.excitation import FourierTrajectory
from workbench.simulation.closed_loop import ClosedLoopConfig, simulate_closed_loop
from workbench.simulation.controller import PIDController, PIDGains, gains_from_model
from workbench.simulation.sensors import (
    DEFAULT_RESOLUTION,
    EncoderQuantization,
    ExternalTorque,
    TorqueNoise,
    external_torque_schedule,
    quantize,
)
from workbench.simulation.trajectories import (
    PAPER_FREQUENCIES,
    FilteredTriangularTrajectory,
    SinusoidalTrajectory,
)


@pytest.fixture(scope="session")
def rigid_plant():
    """The tx40 rigid plant, built once into a test cache, and its PID gains."""
    fmu = build_plant_fmu(load_robot("tx40"))
    return fmu, gains_from_model(DynamicModel(load_robot("tx40"), evaluation="mapped"))


@pytest.fixture(scope="session")
def t1_run(rigid_plant):
    fmu, gains = rigid_plant
    config = ClosedLoopConfig(
        trajectory=SinusoidalTrajectory(),
        gains=gains,
        duration=4.0,
        collisions=(ExternalTorque(axis=4, amplitude=1.0, start=2.0, duration=0.5),),
    )
    return simulate_closed_loop(fmu, config)


def test_pid_tracks_t1_on_tx40(t1_run):
    """Bound: max |q_ref − q| ≤ 1e-2 rad (5 % of E0 = 0.2 rad) on every axis after a 1 s
    start-up, with the default 10 Hz gains (measured: 7.5e-3 rad, axis 6)."""
    assert np.all(t1_run.tracking_error(after=1.0) < 1e-2)
    assert np.all(np.isfinite(t1_run.qdd))


def test_recorded_frame_has_the_design_columns(t1_run):
    frame = t1_run.to_frame()
    expected = ["t"] + [
        f"{name}{j}"
        for name in ("q_ref", "q", "qd", "qdd", "q_meas", "tau_m", "tau_ext")
        for j in range(1, 7)
    ]
    assert list(frame.columns) == expected
    assert len(frame) == 4000
    assert_allclose(frame["t"].to_numpy(), np.arange(4000) * 1e-3, rtol=0, atol=0)


def test_quantized_positions_sit_on_the_encoder_grid(t1_run):
    """q_meas = κ·round(q/κ): multiples of κ within κ/2 of q (exact up to 1e-9 κ rounding)."""
    steps = t1_run.q_meas / DEFAULT_RESOLUTION
    assert_allclose(steps, np.rint(steps), atol=1e-6)
    assert np.abs(t1_run.q_meas - t1_run.q).max() <= DEFAULT_RESOLUTION / 2 * (1 + 1e-9)
    levels = np.unique(np.round(np.diff(np.unique(t1_run.q_meas[:, 5])) / DEFAULT_RESOLUTION))
    assert levels.min() == 1


def test_quantization_error_variance_is_kappa_squared_over_12():
    """Reference: paper-notes, white position noise of variance κ²/12; 20 000 uniform samples
    give the variance to ±3 % (its relative standard error is √(0.8/N) ≈ 0.6 %)."""
    q = np.random.default_rng(1).uniform(-1, 1, 20_000)
    error = quantize(q, 1e-3) - q
    assert_allclose(error.var(), 1e-6 / 12, rtol=0.03)


def test_external_torque_appears_at_the_right_samples(t1_run):
    """1 N·m on axis 4 on the samples 2.0 s ≤ t_k < 2.5 s: k = 2000…2499, exactly."""
    active = np.flatnonzero(t1_run.tau_ext[:, 3])
    assert_array_equal(active, np.arange(2000, 2500))
    assert_array_equal(t1_run.tau_ext[active, 3], 1.0)
    assert not t1_run.tau_ext[:, [0, 1, 2, 4, 5]].any()


def test_overlapping_external_torques_add():
    timepts = np.arange(10) * 0.1
    torques = [ExternalTorque(1, 2.0, 0.2, 0.3), ExternalTorque(1, -0.5, 0.4, 1.0)]
    schedule = external_torque_schedule(torques, timepts, 2)
    assert_allclose(schedule[:, 0], [0, 0, 2, 2, 1.5, -0.5, -0.5, -0.5, -0.5, -0.5])


def test_plant_acceleration_matches_the_applied_torque(t1_run):
    """Reference: inverse dynamics (1) of the recorded q, q̇, q̈ equals τ_m + τ_ext, since q̈ is
    the plant's acceleration under the torque of the same sample; 1e-8 N·m (rounding)."""
    model = DynamicModel(load_robot("tx40"), evaluation="mapped")
    rows = slice(1990, 2010)
    torque = model.inverse_dynamics(t1_run.q[rows], t1_run.qd[rows], t1_run.qdd[rows])
    assert_allclose(torque, t1_run.tau_m[rows] + t1_run.tau_ext[rows], atol=1e-8)


def test_torque_noise_is_seeded_and_reproducible(rigid_plant):
    fmu, gains = rigid_plant

    def run(seed):
        config = ClosedLoopConfig(
            trajectory=SinusoidalTrajectory(),
            gains=gains,
            duration=0.2,
            noise=TorqueNoise(std=0.5, seed=seed),
        )
        return simulate_closed_loop(fmu, config)

    first, again, other = run(3), run(3), run(4)
    assert_array_equal(first.q, again.q)
    assert not np.array_equal(first.q, other.q)


def test_progress_reaches_the_total(rigid_plant):
    fmu, gains = rigid_plant
    calls = []
    config = ClosedLoopConfig(trajectory=SinusoidalTrajectory(), gains=gains, duration=0.25)
    simulate_closed_loop(fmu, config, progress=lambda done, total: calls.append((done, total)))
    assert calls[-1] == (250, 250)
    assert [done for done, _ in calls] == sorted(done for done, _ in calls)


@pytest.mark.parametrize("suffix", [".parquet", ".csv"])
def test_result_saves_atomically_and_reads_back(t1_run, tmp_path, suffix):
    path = t1_run.save(tmp_path / f"run{suffix}")
    frame = pd.read_parquet(path) if suffix == ".parquet" else pd.read_csv(path)
    assert_allclose(frame.to_numpy(), t1_run.to_frame().to_numpy(), rtol=0, atol=0)
    assert [p.name for p in tmp_path.iterdir()] == [path.name]


def test_pid_saturates_and_unwinds():
    """Back-calculation (Åström & Hägglund): with a held error the torque stays at τ_max and the
    integrator settles where k_p e + I = τ_max + (k_i T_t) e rather than growing without bound."""
    gains = PIDGains(
        np.array([10.0]),
        np.array([100.0]),
        np.array([0.0]),
        np.array([5.0]),
        1e-3,
        np.array([0.05]),
    )
    controller = PIDController(gains, ts=1e-3)
    out = np.zeros(1)
    for _ in range(20_000):
        controller.update(np.array([1.0]), np.array([0.0]), out)
    assert out[0] == 5.0
    # Fixed point of I += ts(k_i e + (τ_max − k_p e − I)/T_t): I = τ_max − k_p e + k_i T_t e.
    assert_allclose(controller.integral, 5.0 - 10.0 + 100.0 * 0.05, rtol=1e-9)


def test_trajectories_match_their_derivatives():
    """Reference: central differences at ts = 1 ms; T1 and Fourier analytic (error O(ts²)·max|q'''|,
    below 1e-4), T2 from the filter state (ZOH half-sample lag: below 1e-3 rad/s)."""
    timepts = np.arange(0.0, 6.0, 1e-3)
    rng = np.random.default_rng(0)
    cases = [
        (SinusoidalTrajectory(), 1e-4),
        (
            FourierTrajectory(
                0.1, np.zeros(6), rng.normal(0, 0.1, (6, 3)), rng.normal(0, 0.1, (6, 3))
            ),
            1e-4,
        ),
        (FilteredTriangularTrajectory(), 1e-3),
    ]
    for trajectory, tolerance in cases:
        s = trajectory.sample(timepts)
        assert_allclose(np.gradient(s.q, 1e-3, axis=0)[1:-1], s.qd[1:-1], atol=tolerance)
    t1 = SinusoidalTrajectory().sample(timepts)
    assert_allclose(np.abs(t1.q).max(axis=0), 0.2, rtol=1e-5)
    assert_allclose(
        2 * np.pi * np.array(PAPER_FREQUENCIES) * 0.2, np.abs(t1.qd).max(axis=0), rtol=1e-5
    )


@pytest.mark.parametrize("trajectory", [SinusoidalTrajectory(), FilteredTriangularTrajectory()])
def test_a_faster_trajectory_is_the_same_path_in_less_time(trajectory):
    """at_speed(s) sampled at t equals the original sampled at s·t: q equal, q̇ times s, q̈ times
    s². T1 analytically; T2 because the zero-order-hold discretization of the time-scaled filter
    at T is that of the original at s·T (both to rounding, 1e-9 relative)."""
    speed, timepts = 2.0, np.arange(0.0, 3.0, 1e-3)
    fast = trajectory.at_speed(speed).sample(timepts)
    slow = trajectory.sample(speed * timepts)
    assert_allclose(fast.q, slow.q, rtol=1e-9, atol=1e-12)
    assert_allclose(fast.qd, speed * slow.qd, rtol=1e-9, atol=1e-12)
    assert_allclose(fast.qdd, speed**2 * slow.qdd, rtol=1e-9, atol=1e-9)


def test_quantization_rejects_negative_resolution():
    with pytest.raises(ValueError, match="resolution"):
        EncoderQuantization(joint=-1.0)


def test_elastic_plant_tracks_t1_on_motor_encoders():
    """tx40-elastic, PID on θ_meas (motor encoders, as on the paper's arm). Bound: max |q_ref − q|
    ≤ 1.5e-2 rad after 1 s (the joint deflection K⁻¹τ adds to the rigid 8e-3 rad)."""
    fmu = build_plant_fmu(load_robot("tx40-elastic"), elastic=True)
    model = DynamicModel(load_robot("tx40-elastic"), elastic=True, evaluation="mapped")
    config = ClosedLoopConfig(
        trajectory=SinusoidalTrajectory(), gains=gains_from_model(model), duration=2.0
    )
    result = simulate_closed_loop(fmu, config)
    assert np.all(result.tracking_error(after=1.0) < 1.5e-2)
    columns = result.to_frame().columns
    assert {"theta1", "theta_meas6"} <= set(columns)
    steps = result.theta_meas / DEFAULT_RESOLUTION
    assert_allclose(steps, np.rint(steps), atol=1e-6)


@settings(max_examples=100, deadline=None, derandomize=True)
@given(
    q=st.floats(min_value=-10.0, max_value=10.0),
    resolution=st.floats(min_value=1e-7, max_value=1e-1),
)
def test_quantization_rounds_to_the_nearest_step(q, resolution):
    """Property: κ·round(q/κ) is within κ/2 of q (plus rounding of the product, 1e-12 relative)."""
    measured = quantize(np.array([q]), resolution)[0]
    assert abs(measured - q) <= resolution / 2 * (1 + 1e-9) + 1e-12 * abs(q)
    assert float(np.rint(measured / resolution)) == pytest.approx(measured / resolution, abs=1e-6)


def test_outputs_held_between_steps_are_flagged(caplog):
    """A plant that changes its outputs every other step (a coarse internal step) is flagged;
    one that changes them every step is not (reference: the counts of held rows, exact)."""
    import logging

    from workbench.simulation.closed_loop import held_output_fraction, warn_if_coarse
    from workbench.simulation.recording import ClosedLoopResult

    t = np.arange(100) * 1e-3
    smooth = np.sin(t)[:, None] * np.ones((1, 2))
    staircase = smooth.copy()
    staircase[1::2] = staircase[0::2][: len(staircase[1::2])]
    velocity = np.ones_like(smooth)
    assert held_output_fraction(smooth, velocity) == 0.0
    np.testing.assert_allclose(held_output_fraction(staircase, velocity), 50 / 99)

    def record(q):
        zeros = np.zeros_like(q)
        return ClosedLoopResult(t, q, q, velocity, zeros, q, zeros, zeros, None, None, 1e-3)

    with caplog.at_level(logging.WARNING, logger="workbench.simulation.closed_loop"):
        warn_if_coarse(record(smooth), "smooth.fmu")
        assert not caplog.records
        held = staircase.copy()
        held[2::3] = held[1::3][: len(held[2::3])]
        warn_if_coarse(record(held), "coarse.fmu")
    assert any("coarse.fmu" in r.getMessage() for r in caplog.records)
