"""The Monte Carlo excursion counts of the envelopes' coverage.

References: (1) the compiled counting kernel against the numpy passes it replaces, on the same
single-precision errors: identical counts and flags (tolerance none), ties and NaN included;
(2) :func:`chunked_excursion_rates` against a direct double-precision computation written here
(every draw's errors φ δχ over the whole record, compared with both envelopes), with columns an
axis does not depend on and a parameter that is not drawn: the rates agree to two (sample, draw)
pairs per axis — the single-precision product may move a pair lying within 1e-7 relative of an
envelope across it.
"""

from __future__ import annotations

import numpy as np
import pytest

from workbench.detection import coverage, excursion_kernel

pytestmark = pytest.mark.skipif(not excursion_kernel.available(), reason="no C compiler")


def _block(rng, m=301, n=4, d=37):
    errors = rng.standard_normal((n, m, d)).astype(np.float32)  # axis by axis
    online = np.abs(rng.standard_normal((m, n))).astype(np.float32) * 1.5
    truth = np.abs(rng.standard_normal((m, n))).astype(np.float32) * 1.5
    errors[0, 0, :] = online[0, 0]  # equal to the envelope: not outside
    errors[1, 2, :] = -truth[2, 1]  # axis 1, sample 2
    errors[2, 2, 3] = np.nan  # not outside either envelope
    return errors, online, truth


def test_kernel_counts_equal_the_numpy_passes(monkeypatch):
    draws, results = 80, []
    for compiled in (True, False):
        monkeypatch.setattr(excursion_kernel, "available", lambda compiled=compiled: compiled)
        counts = np.zeros((2, 4), dtype=np.int64)
        ever = np.zeros((2, 4, draws), dtype=np.uint8)
        block_rng = np.random.default_rng(5)
        for first in (0, 37):  # two blocks of draws, the second at an offset
            errors, online, truth = _block(block_rng)
            coverage._count(errors, online, truth, counts, ever, first)
        results.append((counts, ever))
    (counts, ever), (counts_np, ever_np) = results
    np.testing.assert_array_equal(counts, counts_np)
    np.testing.assert_array_equal(ever, ever_np)
    assert ever[:, :, 74:].sum() == 0  # draws no block reached stay unflagged
    assert counts.sum() > 0


@pytest.mark.parametrize("compiled", [True, False], ids=["kernel", "numpy"])
def test_rates_against_a_direct_double_precision_count(compiled, monkeypatch):
    monkeypatch.setattr(excursion_kernel, "available", lambda: compiled)
    rng = np.random.default_rng(3)
    samples, n, n_b, draws, seed = 5000, 3, 7, 120, 42
    phi = rng.standard_normal((samples, n, n_b))
    phi[:, 0, 2:4] = 0.0  # columns an axis does not depend on (left out of its product)
    phi[:3000, 2, 5] = 0.0  # ... in one chunk and not in the next
    root = rng.standard_normal((n_b, n_b))
    root[6] = 0.0  # a parameter known exactly: never drawn
    covariance = root @ root.T / n_b
    online = np.abs(rng.standard_normal((samples, n))) * 2.0
    truth = np.abs(rng.standard_normal((samples, n))) * 2.0

    def chunks():
        for start in range(0, samples, 1500):  # chunks that do not divide the record
            window = slice(start, start + 1500)
            yield phi[window], online[window], truth[window]

    rates = coverage.chunked_excursion_rates(chunks(), covariance, draws=draws, seed=seed)

    # the same seeded draws: δχ = F z with Σ = F Fᵀ from the eigendecomposition, z in the order
    # of the stream
    values, vectors = np.linalg.eigh(covariance)
    factor = vectors * np.sqrt(np.maximum(values, 0.0))
    delta = np.random.default_rng(seed).standard_normal((draws, n_b)) @ factor.T
    errors = np.abs(np.einsum("knb,db->knd", phi, delta))  # (samples, n, draws), float64
    for name, envelope in (("online", online), ("true", truth)):
        outside = errors > envelope[:, :, None]
        fraction = outside.sum(axis=(0, 2)) / (draws * samples)
        ever = outside.any(axis=0).mean(axis=1)
        np.testing.assert_allclose(rates[name][0], fraction, rtol=0, atol=2 / (draws * samples))
        np.testing.assert_allclose(rates[name][1], ever, rtol=0, atol=1 / draws)
        assert fraction.min() > 0.05 and fraction.max() < 0.95  # both outcomes are exercised


def test_rates_do_not_depend_on_the_thread_count(monkeypatch):
    """The blocks of draws on one thread or on three: the same rates (tolerance none)."""
    rng = np.random.default_rng(8)
    phi = rng.standard_normal((2000, 2, 5))
    covariance = np.diag(rng.uniform(0.5, 2.0, 5))
    online, truth = (np.abs(rng.standard_normal((2000, 2))) * 2 for _ in range(2))
    results = []
    for threads in ("1", "3"):
        monkeypatch.setenv("IMPACT_WORKBENCH_THREADS", threads)
        chunks = ((phi[c], online[c], truth[c]) for c in (slice(0, 700), slice(700, None)))
        results.append(coverage.chunked_excursion_rates(chunks, covariance, draws=170, seed=4))
    for name in ("online", "true"):
        np.testing.assert_array_equal(results[0][name], results[1][name])


def test_each_axis_keeps_the_columns_it_depends_on_and_that_are_drawn():
    """axis_rows of a regressor with zero columns per axis and a parameter not drawn: the
    columns listed by hand, the rows those columns in single precision."""
    rng = np.random.default_rng(9)
    phi = rng.standard_normal((40, 3, 5))
    phi[:, 0, [1, 2]] = 0.0
    phi[:, 2, :4] = 0.0  # only parameter 4, which is not drawn
    phi[7, 1, 3] = 0.0  # one zero sample: the column stays
    drawn = np.array([True, True, True, True, False])
    rows = coverage.axis_rows(phi, drawn)
    assert [columns.tolist() for columns, _ in rows] == [[0, 3], [0, 1, 2, 3], []]
    for axis, (columns, regressor) in enumerate(rows):
        assert regressor.dtype == np.float32 and regressor.flags.c_contiguous
        np.testing.assert_array_equal(regressor, phi[:, axis, columns].astype(np.float32))
