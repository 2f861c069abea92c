"""Derivative-approximation bounds A_d, A_dd (Section III-C-b) on sinusoids, and totals."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from filters import (
    acceleration_from_position,
    backward_difference,
    derivative_bounds,
    equivalent_sinusoid,
    filtered_derivative,
    fourth_order_backward_difference,
    impulse_response,
    noise_gains,
    quantization_variance,
    user_filter,
    velocity_from_position,
)
from filters.errors import ConfigError, DimensionError

TS = 1e-3

FILTERS = [
    fourth_order_backward_difference(TS),
    filtered_derivative(TS),
    backward_difference(TS),
    user_filter([30.0, -20.0, -10.0], [1.0, -0.9, 0.2], ts=TS, name="iir2"),
]
# Start-up transients (zero initial state) decay like 0.5^k at worst (iir2): after 300
# samples they are below 1e-85 of the signal, far below the rounding tolerance.
TRANSIENT = 300


def sinusoid_errors(filt, amplitude: float, omega: float, phase: float):
    """Steady-state velocity and acceleration estimation errors on q = E sin(w t + phase)."""
    n_period = math.ceil(2 * math.pi / (omega * TS)) + 1
    t = np.arange(TRANSIENT + n_period) * TS
    angle = omega * t + phase
    q = amplitude * np.sin(angle)
    qd = amplitude * omega * np.cos(angle)
    qdd = -amplitude * omega**2 * np.sin(angle)
    velocity = velocity_from_position(filt, q, initial="zero")
    acceleration = acceleration_from_position(filt, q, initial="zero")
    return (velocity - qd)[TRANSIENT:], (acceleration - qdd)[TRANSIENT:]


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    filt=st.sampled_from(FILTERS),
    amplitude=st.floats(1e-3, 10.0),
    omega=st.floats(0.5, 1500.0),
    phase=st.floats(0.0, 2 * math.pi),
)
def test_discrete_bounds_hold_and_are_tight_on_sinusoids(filt, amplitude, omega, phase) -> None:
    # Reference: a sinusoid with amplitude E and pulsation w has v_max = E w, a_max = E w^2, so
    # E_eq = E and w_eq = w. After the transient, the sampled estimation error is exactly the
    # sinusoid Re[(G(e^{jwTs}) - jw) E e^{j(wt + phase)}] (and G^2 + w^2 for accelerations), so
    # with response="discrete" A_d, A_dd bound it and, since one period of samples comes within
    # w Ts/2 of the worst phase, max|error| >= A cos(w Ts/2).
    # Tolerance: relative 1e-9 on A plus rounding of the convolution,
    # 1e-12 * E * ||g||_1 (velocity) or 1e-12 * E * ||g*g||_1 (acceleration).
    bounds = derivative_bounds(
        filt, v_max=amplitude * omega, a_max=amplitude * omega**2, noise_variance=0.0
    )
    assert_allclose(bounds.e_eq, amplitude, rtol=1e-12)
    assert_allclose(bounds.omega_eq, omega, rtol=1e-12)
    error_d, error_dd = sinusoid_errors(filt, amplitude, omega, phase)
    norm_d = np.sum(np.abs(impulse_response(filt, TRANSIENT)))
    norm_dd = np.sum(np.abs(impulse_response(filt, TRANSIENT, passes=2)))
    for error, bound, norm in (
        (error_d, bounds.a_d[0], norm_d),
        (error_dd, bounds.a_dd[0], norm_dd),
    ):
        slack = 1e-9 * bound + 1e-12 * amplitude * norm
        worst = np.max(np.abs(error))
        assert worst <= bound + slack
        assert worst >= bound * math.cos(omega * TS / 2) - slack


def test_bilinear_version_is_not_a_bound() -> None:
    # The paper's A_d uses H(jw_eq) (bilinear). H(jw) = G(e^{j Omega Ts}) at a warped Omega < w,
    # and for D1 at w = 1000 rad/s it underestimates: the observed error exceeds it. Reference:
    # the simulated error over 20 000 samples; no tolerance needed, the gap is 3.7 %.
    filt = fourth_order_backward_difference(TS)
    omega = 1000.0
    bilinear = derivative_bounds(
        filt, v_max=omega, a_max=omega**2, noise_variance=0.0, response="bilinear"
    )
    t = np.arange(20_000) * TS
    error = velocity_from_position(filt, np.sin(omega * t), initial="zero") - omega * np.cos(
        omega * t
    )
    assert np.max(np.abs(error[TRANSIENT:])) > 1.03 * bilinear.a_d[0]


def test_bilinear_and_discrete_agree_at_low_frequency() -> None:
    # For the paper's T1 (f0 = 0.2..0.7 Hz, E0 = 0.2 rad) warping is negligible: the relative
    # difference is O((w Ts)^2) < 1e-5 there. Tolerance: relative 1e-5.
    f0 = np.array([0.7, 0.6, 0.5, 0.4, 0.3, 0.2])
    omega = 2 * math.pi * f0
    for filt in FILTERS[:2]:
        kwargs = {"v_max": 0.2 * omega, "a_max": 0.2 * omega**2, "noise_variance": 0.0}
        exact = derivative_bounds(filt, **kwargs)
        paper = derivative_bounds(filt, response="bilinear", **kwargs)
        assert_allclose(paper.a_d, exact.a_d, rtol=1e-5)
        assert_allclose(paper.a_dd, exact.a_dd, rtol=1e-5)


def test_totals_add_k_sigma() -> None:
    # Reference: |dq_d| <= A_d + 3 sigma_d with sigma_d^2 = sigma_xi^2 * gain (24), (25).
    # Tolerance: relative 1e-12 (the same arithmetic).
    filt = fourth_order_backward_difference(TS)
    kappa = 2 * math.pi / (2**15 * 32)
    variance = quantization_variance(kappa)
    bounds = derivative_bounds(filt, v_max=[0.88, 0.75], a_max=[3.9, 2.8], noise_variance=variance)
    gains = noise_gains(filt)
    assert_allclose(bounds.sigma_d, math.sqrt(variance * gains.velocity_gain), rtol=1e-12)
    assert_allclose(bounds.total_d, bounds.a_d + 3 * bounds.sigma_d, rtol=1e-12)
    assert_allclose(bounds.total_dd, bounds.a_dd + 3 * bounds.sigma_dd, rtol=1e-12)
    two_sigma = derivative_bounds(
        filt, v_max=[0.88, 0.75], a_max=[3.9, 2.8], noise_variance=variance, k=2.0
    )
    assert_allclose(two_sigma.total_d, bounds.a_d + 2 * bounds.sigma_d, rtol=1e-12)
    frame = bounds.to_frame()
    assert list(frame.index) == [1, 2] and frame.index.name == "axis"
    assert {"e_eq", "omega_eq", "a_d", "a_dd", "total_d", "total_dd"} <= set(frame.columns)


def test_equivalent_sinusoid_and_resting_axes() -> None:
    # Reference: E_eq = v^2/a, w_eq = a/v; an axis at rest has the limit bounds 0.
    e_eq, omega_eq = equivalent_sinusoid([2.0, 0.0], [8.0, 0.0])
    assert_allclose(e_eq, [0.5, 0.0], rtol=1e-15)
    assert_allclose(omega_eq, [4.0, 0.0], rtol=1e-15)
    bounds = derivative_bounds(
        filtered_derivative(TS), v_max=[2.0, 0.0], a_max=8.0, noise_variance=[0.0, 1e-12]
    )
    assert bounds.a_d[1] == 0.0 and bounds.a_dd[1] == 0.0 and bounds.total_d[1] > 0.0


def test_bad_bound_inputs() -> None:
    filt = filtered_derivative(TS)
    with pytest.raises(ConfigError, match=r"v_max\[axis 2\] = -1.0"):
        derivative_bounds(filt, v_max=[1.0, -1.0], a_max=1.0, noise_variance=0.0)
    with pytest.raises(ConfigError, match=r"a_max\[axis 1\] = nan"):
        derivative_bounds(filt, v_max=1.0, a_max=math.nan, noise_variance=0.0)
    with pytest.raises(ConfigError, match="omega_eq = a_max/v_max = 4000"):
        derivative_bounds(filt, v_max=1.0, a_max=4000.0, noise_variance=0.0)
    with pytest.raises(ConfigError, match="response = 'tustin'"):
        derivative_bounds(
            filt,
            v_max=1.0,
            a_max=1.0,
            noise_variance=0.0,
            response="tustin",  # type: ignore[arg-type]
        )
    with pytest.raises(ConfigError, match="k = -3"):
        derivative_bounds(filt, v_max=1.0, a_max=1.0, noise_variance=0.0, k=-3)
    with pytest.raises(ConfigError, match="noise variance = nan"):
        derivative_bounds(filt, v_max=1.0, a_max=1.0, noise_variance=math.nan)
    with pytest.raises(DimensionError, match="3 axes but a_max has 2"):
        derivative_bounds(filt, v_max=[1.0, 1.0, 1.0], a_max=[1.0, 1.0], noise_variance=0.0)
    with pytest.raises(DimensionError, match="noise_variance has shape"):
        derivative_bounds(filt, v_max=[1.0, 1.0], a_max=1.0, noise_variance=[1.0, 2.0, 3.0])
