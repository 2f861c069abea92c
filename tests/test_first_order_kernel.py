"""Every axis's first-order filter in one compiled pass (the observer's recursion and its envelopes'
worst cases).

Reference: ``scipy.signal.lfilter`` axis by axis, on signals spanning twelve decades, with
positive and negative coefficients and poles, from rest and from a carried state. Tolerance:
none (the outputs' and the final states' bits are equal). Without a compiler the module runs
lfilter itself: that case checks its chunks' carried states.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

from filters.errors import DimensionError
from workbench.detection import first_order_kernel
from workbench.detection.first_order_kernel import first_order_filters
from workbench.detection.observer import MomentumObserver


def _case(seed=1, samples=4001, axes=6):
    rng = np.random.default_rng(seed)
    x = rng.standard_normal((samples, axes)) * 10.0 ** rng.uniform(-6, 6, (samples, axes))
    poles = rng.uniform(-1.0, 1.0, axes)  # a1 = −a of either sign (an Euler form with K_O T > 1)
    return x, rng.random(axes), rng.standard_normal(axes), poles


def _lfilter(b0, b1, a1, x, state):
    out, final = np.empty_like(x), np.empty_like(state)
    for j in range(x.shape[1]):
        out[:, j], (final[j],) = scipy.signal.lfilter(
            [b0[j], b1[j]], [1.0, a1[j]], x[:, j], zi=state[j : j + 1]
        )
    return out, final


@pytest.mark.parametrize("compiled", [True, False], ids=["kernel", "lfilter"])
def test_equal_to_lfilter_to_the_bit_over_chunks(compiled, monkeypatch):
    if compiled and not first_order_kernel.available():
        pytest.skip("no C compiler")
    monkeypatch.setattr(first_order_kernel, "available", lambda: compiled)
    x, b0, b1, a1 = _case()
    start = np.linspace(-1.0, 1.0, x.shape[1])
    expected, expected_state = _lfilter(b0, b1, a1, x, start)
    state = start.copy()
    chunks = [first_order_filters(b0, b1, a1, x[s : s + 1000], state) for s in range(0, 4001, 1000)]
    np.testing.assert_array_equal(np.concatenate(chunks).view(np.int64), expected.view(np.int64))
    np.testing.assert_array_equal(state.view(np.int64), expected_state.view(np.int64))


def test_the_observer_recursion_is_lfilters():
    x, *_ = _case(seed=2, axes=3)
    observer = MomentumObserver(gain=30.0, ts=1e-3)
    poles = observer.coefficients(3).a
    expected = np.stack(
        [scipy.signal.lfilter([1.0], [1.0, -poles[j]], x[:, j]) for j in range(3)], axis=1
    )
    np.testing.assert_array_equal(observer.recursion(x).view(np.int64), expected.view(np.int64))


def test_mismatched_shapes_and_a_read_only_state_are_refused():
    x, b0, b1, a1 = _case(axes=3)
    with pytest.raises(DimensionError, match="expected"):
        first_order_filters(b0[:2], b1, a1, x, np.zeros(3))
    with pytest.raises(DimensionError, match="expected"):
        first_order_filters(b0, b1, a1, x[:, 0], np.zeros(3))
    frozen = np.zeros(3)
    frozen.flags.writeable = False
    with pytest.raises(DimensionError, match="writeable"):
        first_order_filters(b0, b1, a1, x, frozen)
