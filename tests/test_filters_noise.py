"""Noise-variance gains: Table I, closed forms (24), (25) against impulse-response energy."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from filters import (
    apply_filter,
    backward_difference,
    closed_form_gains,
    filtered_derivative,
    fourth_order_backward_difference,
    impulse_response,
    impulse_response_energy,
    noise_gain_table,
    noise_gains,
    quantization_variance,
    user_filter,
)
from filters.errors import ConfigError

TS = 1e-3
OMEGA_C = 2 * math.pi * 110

FILTERS = [
    fourth_order_backward_difference(TS),
    filtered_derivative(TS, omega_c=OMEGA_C),
    backward_difference(TS),
    filtered_derivative(2e-4, omega_c=3000.0),
    user_filter([30.0, -20.0, -10.0], [1.0, -0.9, 0.2], ts=TS, name="iir2"),
]


def assert_printed_close(value: float, printed: str) -> None:
    """Check ``value`` rounds to ``printed``: within half a unit of its last printed digit."""
    mantissa, _, exponent = printed.lower().partition("e")
    decimals = len(mantissa.partition(".")[2])
    half_unit = 0.5 * 10.0 ** (int(exponent or 0) - decimals)
    assert abs(value - float(printed)) <= half_unit, (value, printed)


@pytest.mark.parametrize(
    ("filt", "velocity", "acceleration"),
    [
        (fourth_order_backward_difference(TS), "1.00e5", "1.98e10"),
        (filtered_derivative(TS, omega_c=OMEGA_C), "3.55e5", "1.48e11"),
    ],
    ids=["D1", "D2"],
)
def test_table_one(filt, velocity: str, acceleration: str) -> None:
    # Reference: Table I (Ts = 1 ms, wc = 2 pi 110). Tolerance: half a unit of the last printed
    # digit, i.e. the computed value rounds to the printed one. (A blanket relative 1e-3 would
    # reject the paper's own rounding: 1.4781e11 -> 1.48e11 is off by 1.3e-3.) Both the energy
    # and the closed form are checked.
    gains = noise_gains(filt)
    for value in (gains.velocity_gain, gains.velocity_closed_form):
        assert_printed_close(value, velocity)
    for value in (gains.acceleration_gain, gains.acceleration_closed_form):
        assert_printed_close(value, acceleration)


def test_table_one_extra_digits() -> None:
    # Reference: paper-notes.md, D1 exactly 0.1/Ts^2 and D2 2 alpha^2/(1 + beta) ~ 3.5501e5;
    # D1 acceleration 198/(10 Ts)^4 (the nine coefficients of G1^2, squared and summed).
    # Tolerance: relative 1e-12 for the exact values, half a unit of the printed digit otherwise.
    d1 = noise_gains(fourth_order_backward_difference(TS))
    assert_allclose(d1.velocity_gain, 0.1 / TS**2, rtol=1e-12)
    assert_allclose(d1.acceleration_gain, 198 / (10 * TS) ** 4, rtol=1e-12)
    assert_printed_close(noise_gains(filtered_derivative(TS)).velocity_gain, "3.5501e5")


@pytest.mark.parametrize("filt", FILTERS[:4], ids=lambda f: f"{f.name}-{f.ts}")
def test_closed_form_equals_impulse_energy(filt) -> None:
    # Two independent computations: closed forms (24), (25) and their G^2 extensions against
    # the Lyapunov-Gramian energy of the impulse response. Tolerance: relative 1e-9.
    closed = closed_form_gains(filt)
    assert closed is not None
    assert_allclose(impulse_response_energy(filt, passes=1), closed.velocity_gain, rtol=1e-9)
    assert_allclose(impulse_response_energy(filt, passes=2), closed.acceleration_gain, rtol=1e-9)


@pytest.mark.parametrize("filt", FILTERS, ids=lambda f: f"{f.name}-{f.ts}")
@pytest.mark.parametrize("passes", [1, 2])
def test_energy_equals_truncated_sum(filt, passes: int) -> None:
    # Reference: Parseval, sum of g[k]^2 over the first 400 samples. The slowest pole here has
    # |p| = 0.5 (iir2), so the tail after 400 samples is below 400^2 * 0.25^400 of the sum,
    # negligible. Tolerance: relative 1e-12 (summation rounding).
    g = impulse_response(filt, 400, passes=passes)
    assert_allclose(impulse_response_energy(filt, passes=passes), np.sum(g**2), rtol=1e-12)


def test_closed_form_only_for_known_structures() -> None:
    assert closed_form_gains(FILTERS[4]) is None
    gains = noise_gains(FILTERS[4])
    assert gains.equation is None and gains.velocity_closed_form is None
    assert closed_form_gains(FILTERS[0]).equation == "(24)"
    assert closed_form_gains(FILTERS[1]).equation == "(25)"


def empirical_tolerance(filt, passes: int, noise_variance: float, n_samples: int) -> float:
    """Five standard errors of the mean of y^2 for Gaussian white noise through G^passes.

    For a zero-mean Gaussian stationary y with autocovariance r(m), Var[mean(y^2)] is
    (2/N) sum_m r(m)^2 to first order in 1/N (the sample-variance / chi-square standard error,
    widened for correlated samples). r(m) = noise_variance * sum_k g[k] g[k + m].
    """
    g = impulse_response(filt, 400, passes=passes)
    r = noise_variance * np.correlate(g, g, mode="full")
    return 5.0 * math.sqrt(2.0 * np.sum(r**2) / n_samples)


@pytest.mark.parametrize("filt", FILTERS[:2] + FILTERS[4:], ids=lambda f: f.name)
@pytest.mark.parametrize("passes", [1, 2])
def test_empirical_noise_variance(filt, passes: int) -> None:
    # Reference: sigma_d^2 = sigma_xi^2 * gain (Section III-C-b). Seeded white Gaussian noise;
    # tolerance: 5 standard errors of the empirical variance (see empirical_tolerance).
    rng = np.random.default_rng(20240611 + passes)
    sigma_xi = 6e-6  # rad, of the order of the TX40 encoder resolution (paper-notes.md)
    n_samples = 2**17
    noise = rng.normal(scale=sigma_xi, size=n_samples + 500)
    gains = noise_gains(filt)
    expected = sigma_xi**2 * (gains.velocity_gain if passes == 1 else gains.acceleration_gain)
    # Drop 500 samples of start-up transient (the slowest pole, 0.5, decays below 1e-150).
    filtered = apply_filter(filt, noise, passes=passes, initial="zero")[500:]
    tolerance = empirical_tolerance(filt, passes, sigma_xi**2, n_samples)
    assert abs(np.mean(filtered**2) - expected) <= tolerance
    assert tolerance < 0.1 * expected  # the test can tell a 10 % error


def test_quantization_variance() -> None:
    # Reference: kappa^2/12, exact. Then an empirical check: rounding a spread-out signal to a
    # grid of step kappa leaves a uniform error; tolerance: 5 standard errors of the sample
    # variance, sqrt((mu4 - sigma^4)/N) with mu4 = kappa^4/80 for the uniform law.
    kappa = 2 * math.pi / (2**15 * 32)
    assert quantization_variance(kappa) == kappa**2 / 12
    rng = np.random.default_rng(7)
    n = 100_000
    x = rng.uniform(-1.0, 1.0, size=n)
    error = x - kappa * np.round(x / kappa)
    standard_error = math.sqrt((kappa**4 / 80 - (kappa**2 / 12) ** 2) / n)
    assert abs(np.mean(error**2) - quantization_variance(kappa)) <= 5 * standard_error
    for bad in (0.0, -1.0, math.nan, "x"):
        with pytest.raises(ConfigError, match="kappa"):
            quantization_variance(bad)  # type: ignore[arg-type]


def test_noise_gain_table_and_variances() -> None:
    table = noise_gain_table(FILTERS[:2])
    assert list(table.index) == ["D1", "D2"]
    assert {"velocity_gain", "acceleration_gain", "equation"} <= set(table.columns)
    gains = noise_gains(FILTERS[0])
    sigma_d2, sigma_dd2 = gains.variances(np.array([1.0, 4.0]))
    assert_allclose(sigma_d2, [1e5, 4e5], rtol=1e-12)
    assert_allclose(sigma_dd2, [1.98e10, 7.92e10], rtol=1e-12)
    with pytest.raises(ConfigError, match=r"noise variance = -1\.0"):
        gains.variances(-1.0)
