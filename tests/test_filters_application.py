"""Causal application of filters: batch on (N,) and (N, n) arrays, streaming, G applied twice."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from filters import (
    FilterStepper,
    acceleration_from_position,
    apply_filter,
    backward_difference,
    filtered_derivative,
    fourth_order_backward_difference,
    user_filter,
    velocity_from_position,
)
from filters.errors import ConfigError, DimensionError, NumericalError

TS = 1e-3

FILTERS = [
    fourth_order_backward_difference(TS),
    filtered_derivative(TS),
    backward_difference(TS),
    user_filter([30.0, -20.0, -10.0], [1.0, -0.9, 0.2], ts=TS, name="iir2"),
]


def random_positions(n_samples: int, n_axes: int, *, seed: int) -> np.ndarray:
    """A smooth random walk with an offset, like encoder positions of an arm."""
    rng = np.random.default_rng(seed)
    steps = rng.normal(scale=1e-3, size=(n_samples, n_axes))
    return 0.3 + np.cumsum(steps, axis=0)


@pytest.mark.parametrize("filt", FILTERS, ids=lambda f: f.name)
@pytest.mark.parametrize("passes", [1, 2])
@pytest.mark.parametrize("initial", ["hold", "zero"])
def test_streaming_matches_batch(filt, passes: int, initial: str) -> None:
    # Reference: the batch call (scipy lfilter); tolerance: relative 1e-12 of the output's
    # scale (both run the same recursion, in a different rounding order).
    q = random_positions(600, 3, seed=1)
    batch = apply_filter(filt, q, passes=passes, initial=initial)
    stepper = FilterStepper(filt, passes=passes, initial=initial)
    streamed = np.array([stepper.step(sample) for sample in q])
    scale = np.max(np.abs(batch))
    assert_allclose(streamed, batch, rtol=1e-12, atol=1e-12 * scale)


def test_streaming_scalar_samples_and_reset() -> None:
    filt = filtered_derivative(TS)
    q = random_positions(200, 1, seed=2)[:, 0]
    stepper = FilterStepper(filt, passes=2)
    first = np.array([float(stepper.step(x)) for x in q])
    stepper.reset()
    again = np.array([float(stepper.step(x)) for x in q])
    assert_array_equal(first, again)
    assert_allclose(first, acceleration_from_position(filt, q), rtol=1e-12, atol=1e-12 * 1e3)
    assert len(stepper.states) == 2


def test_columns_are_filtered_independently() -> None:
    # The (N, n) call equals n calls on (N,) columns; tolerance: exact (same arithmetic).
    q = random_positions(300, 4, seed=3)
    filt = FILTERS[3]
    together = velocity_from_position(filt, q)
    for j in range(q.shape[1]):
        assert_array_equal(together[:, j], velocity_from_position(filt, q[:, j]))


@pytest.mark.parametrize("filt", FILTERS, ids=lambda f: f.name)
def test_application_is_causal(filt) -> None:
    # Changing samples from index 150 on leaves outputs before 150 unchanged (exactly).
    q = random_positions(300, 2, seed=4)
    changed = q.copy()
    changed[150:] += 1.0
    before = acceleration_from_position(filt, q)[:150]
    assert_array_equal(acceleration_from_position(filt, changed)[:150], before)


@pytest.mark.parametrize("filt", FILTERS, ids=lambda f: f.name)
def test_twice_equals_squared_filter(filt) -> None:
    # Acceleration = G applied twice (15) = the single filter G^2; tolerance: relative 1e-10
    # of the output scale (different recursions of the same rational function).
    q = random_positions(500, 2, seed=5)
    twice = acceleration_from_position(filt, q, initial="zero")
    once = apply_filter(filt.power(2), q, initial="zero")
    assert_allclose(once, twice, rtol=1e-10, atol=1e-10 * np.max(np.abs(twice)))


@pytest.mark.parametrize("filt", FILTERS, ids=lambda f: f.name)
def test_hold_start_has_no_transient_at_rest(filt) -> None:
    # A robot at rest at q0 != 0: derivative filters (G(1) = 0) give zero from the first
    # sample with "hold"; tolerance: rounding of the steady state, 1e-9 * |q0| * sum|b|.
    q = np.full((50, 2), [0.7, -1.2])
    bound = 1e-9 * 1.2 * np.sum(np.abs(filt.b))
    assert np.max(np.abs(velocity_from_position(filt, q))) <= bound
    assert np.max(np.abs(acceleration_from_position(filt, q))) <= bound * np.sum(np.abs(filt.b))
    zero_start = velocity_from_position(filt, q, initial="zero")
    assert abs(zero_start[0, 0]) > 0.1  # "zero" sees a step from 0 to q0


def test_ramp_gives_exact_velocity() -> None:
    # Reference: D1 and the backward difference are exact on ramps (after 4 samples); tolerance:
    # relative 1e-12 (rounding of coefficients of size 1/Ts on positions of size 1).
    t = np.arange(100) * TS
    q = 0.5 + 2.0 * t
    for filt in (fourth_order_backward_difference(TS), backward_difference(TS)):
        assert_allclose(velocity_from_position(filt, q)[4:], 2.0, rtol=1e-12)


def test_bad_signals() -> None:
    filt = fourth_order_backward_difference(TS)
    with pytest.raises(DimensionError, match=r"shape \(2, 2, 2\)"):
        apply_filter(filt, np.zeros((2, 2, 2)))
    with pytest.raises(DimensionError, match=r"shape \(0,\)"):
        apply_filter(filt, np.zeros(0))
    bad = np.zeros((10, 2))
    bad[3, 1] = math.nan
    with pytest.raises(NumericalError, match=r"signal\[3, 1\] = nan"):
        apply_filter(filt, bad)
    with pytest.raises(ConfigError, match="passes = 0"):
        apply_filter(filt, np.zeros(10), passes=0)
    with pytest.raises(ConfigError, match="initial = 'rest'"):
        apply_filter(filt, np.zeros(10), initial="rest")  # type: ignore[arg-type]
    stepper = FilterStepper(filt)
    stepper.step(np.zeros(3))
    with pytest.raises(DimensionError, match=r"shape \(2,\)"):
        stepper.step(np.zeros(2))
    with pytest.raises(NumericalError, match="nan"):
        stepper.step(np.array([0.0, math.nan, 0.0]))
