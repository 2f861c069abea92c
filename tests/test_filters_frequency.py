"""Bilinear equivalents H(s) and frequency responses of s, H and G (Fig. 1)."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
from numpy.testing import assert_allclose

from filters import (
    backward_difference,
    continuous_from_discrete,
    continuous_response,
    discrete_response,
    filtered_derivative,
    fourth_order_backward_difference,
    frequency_response,
    user_filter,
    warped_pulsation,
)
from filters.errors import ConfigError, DimensionError

TS = 1e-3
OMEGA_C = 2 * math.pi * 110

FILTERS = [
    fourth_order_backward_difference(TS),
    filtered_derivative(TS),
    backward_difference(TS),
    user_filter([30.0, -20.0, -10.0], [1.0, -0.9, 0.2], ts=TS, name="iir2"),
]


@pytest.mark.parametrize("filt", FILTERS, ids=lambda f: f.name)
def test_bilinear_equals_discrete_at_warped_pulsation(filt) -> None:
    # Reference: paper-notes.md, H(jw) = G(e^{j Omega Ts}), Omega = (2/Ts) atan(w Ts/2).
    # Independent computations: H from the substituted polynomials, G from z^-1 directly.
    # Tolerance: relative 1e-9 (polynomial evaluation of degree <= 4 at |s Ts| up to 60).
    omega = np.logspace(-1, 4.8, 300)
    h = continuous_response(filt, omega)
    g = discrete_response(filt, warped_pulsation(omega, ts=TS))
    assert_allclose(h, g, rtol=1e-9, atol=1e-9 * np.max(np.abs(g)))


def test_h2_is_the_first_order_filtered_derivative() -> None:
    # Reference: (12) is the Tustin image of wc s/(s + wc); tolerance: relative 1e-12.
    h2 = continuous_from_discrete(filtered_derivative(TS, omega_c=OMEGA_C))
    assert h2.isctime()
    assert_allclose(h2.num[0][0], [OMEGA_C, 0.0], rtol=1e-12, atol=1e-9)
    assert_allclose(h2.den[0][0], [1.0, OMEGA_C], rtol=1e-12)


def test_h1_degree_and_zero_at_the_origin() -> None:
    # D1 has G1(-1) = 0, so its s^4 numerator term cancels exactly; it differentiates, so
    # H1(0) = 0. Tolerance: the stored coefficients, exact zero for the cancelled term.
    h1 = continuous_from_discrete(fourth_order_backward_difference(TS))
    num, den = h1.num[0][0], h1.den[0][0]
    assert len(den) == 5 and len(num) == 4 and num[-1] == 0.0
    # Poles at s = -2/Ts (the image of z = 0), fourfold; tolerance: 1e-3 relative (multiple
    # roots are found to ~eps^(1/4)).
    assert_allclose(np.sort_complex(h1.poles()).real, -2 / TS, rtol=1e-3)


def test_bilinear_of_backward_difference() -> None:
    # Reference: (1 - z^-1)/Ts -> s/(1 + s Ts/2); tolerance: relative 1e-12.
    h = continuous_from_discrete(backward_difference(TS))
    expected = control.TransferFunction([2 / TS, 0.0], [1.0, 2 / TS])
    omega = np.logspace(0, 4, 50)
    assert_allclose(h(1j * omega), expected(1j * omega), rtol=1e-12)


@pytest.mark.parametrize(
    ("filt", "delay"),
    [
        (fourth_order_backward_difference(TS), 2 * TS),  # symmetric about sample k - 2
        (filtered_derivative(TS, omega_c=OMEGA_C), 1 / OMEGA_C),  # |jw/(jw + wc)| <= w/wc
        (backward_difference(TS), TS / 2),  # a half-sample delay
    ],
    ids=["D1", "D2", "backward"],
)
def test_responses_tend_to_the_derivative(filt, delay: float) -> None:
    # Reference: R(w)/(jw) = 1 - jw*delay + O(w^2): the relative error of H and G against the
    # exact derivative s vanishes linearly. Tolerance: 1.01 * w * delay (the first-order term).
    omega = np.logspace(-3, 0, 20)
    for response in (discrete_response(filt, omega), continuous_response(filt, omega)):
        relative = np.abs(response / (1j * omega) - 1.0)
        assert np.all(relative <= 1.01 * omega * delay)
    assert np.all(np.abs(discrete_response(filt, np.array([0.0]))) < 1e-9)


def test_frequency_response_record() -> None:
    filt = filtered_derivative(TS)
    response = frequency_response(filt, n_points=64)
    assert response.omega.shape == (64,)
    assert response.omega[0] == 1.0 and response.omega[-1] < math.pi / TS
    frame = response.to_frame()
    assert list(frame.columns) == [
        "omega",
        "s_magnitude",
        "s_phase_deg",
        "H_magnitude",
        "H_phase_deg",
        "G_magnitude",
        "G_phase_deg",
    ]
    # Exact derivative: |jw| = w and phase +90 deg; tolerance: exact up to rounding (1e-12).
    assert_allclose(frame["s_magnitude"], frame["omega"], rtol=1e-12)
    assert_allclose(frame["s_phase_deg"], 90.0, rtol=1e-12)
    # D2 low-pass: the phase falls from +90 deg to +90 - atan(w/wc) (H2 exactly).
    assert_allclose(
        frame["H_phase_deg"], 90.0 - np.degrees(np.arctan(frame["omega"] / OMEGA_C)), atol=1e-9
    )


def test_bad_pulsations() -> None:
    filt = fourth_order_backward_difference(TS)
    with pytest.raises(ConfigError, match=r"omega = -1\.0"):
        discrete_response(filt, [1.0, -1.0])
    with pytest.raises(ConfigError, match=r"omega = nan"):
        continuous_response(filt, [math.nan])
    with pytest.raises(ConfigError, match=r"omega = 0\.0"):
        frequency_response(filt, [0.0, 1.0])
    with pytest.raises(DimensionError, match=r"shape \(2, 2\)"):
        frequency_response(filt, np.ones((2, 2)))
