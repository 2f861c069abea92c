"""Evaluations kept and shared for equal inputs (identification.recent_calls, the models'
``shared=True``)."""

from __future__ import annotations

import gc
import threading
import weakref

import numpy as np
import pytest

from identification import DynamicModel
from identification.recent_calls import RecentCalls
from workbench.detection.coverage import chunked_excursion_rates
from workbench.detection.envelopes import parametric_sigma
from workbench.detection.momentum import momentum_model
from workbench.detection.residuals import covariance_without_coulomb


def _counting():
    calls = []

    def evaluate(inputs):
        calls.append(inputs)
        return [inputs[0] * 2.0]

    return calls, evaluate


def test_equal_inputs_give_the_kept_read_only_outputs():
    """Reference: the evaluation counted; equal values (a new array) are the same call, a changed
    value is another; the caller's later change to its array changes nothing kept."""
    recent = RecentCalls({"f": 4}, {"f": 2**20})
    calls, evaluate = _counting()
    x = np.arange(6.0).reshape(3, 2)
    first = recent.evaluated("f", [x], evaluate)
    again = recent.evaluated("f", [x.copy()], evaluate)
    assert again[0] is first[0] and len(calls) == 1
    assert not first[0].flags.writeable
    with pytest.raises(ValueError, match="read-only"):
        first[0][0, 0] = 1.0
    x[0, 0] = 100.0  # the kept copy of the inputs is not the caller's array
    other = recent.evaluated("f", [x], evaluate)
    assert other[0] is not first[0] and len(calls) == 2 and other[0][0, 0] == 200.0
    np.testing.assert_array_equal(first[0], np.arange(6.0).reshape(3, 2) * 2.0)


def test_inputs_equal_at_their_end_are_compared_whole():
    """Reference: the evaluation counted. Two long inputs with the same last values (the
    fingerprint) but another first value are two calls; the same values again are one."""
    recent = RecentCalls({"f": 4}, {"f": 2**20})
    calls, evaluate = _counting()
    x = np.linspace(0.0, 1.0, 100)
    y = x.copy()
    y[0] = -1.0
    first = recent.evaluated("f", [x], evaluate)
    other = recent.evaluated("f", [y], evaluate)
    assert other[0] is not first[0] and len(calls) == 2 and other[0][0] == -2.0
    assert recent.evaluated("f", [x.copy()], evaluate)[0] is first[0] and len(calls) == 2


def test_the_oldest_calls_go_first_and_the_limits_hold():
    """Reference: counted evaluations. Two calls kept: a third pushes the oldest out (the one
    asked again stays); a call larger than the byte limit is returned and not kept, and pushes
    nothing out."""
    recent = RecentCalls({"f": 2}, {"f": 4 * 8 * 4})  # four 4-value arrays
    calls, evaluate = _counting()
    a, b, c = (np.full(4, value) for value in (1.0, 2.0, 3.0))
    recent.evaluated("f", [a], evaluate)
    recent.evaluated("f", [b], evaluate)
    recent.evaluated("f", [a], evaluate)  # a is now the most recent
    recent.evaluated("f", [c], evaluate)  # b goes
    assert len(calls) == 3
    recent.evaluated("f", [a], evaluate)
    assert len(calls) == 3
    recent.evaluated("f", [b], evaluate)
    assert len(calls) == 4
    kept = recent.kept_bytes("f")
    assert kept <= 4 * 8 * 4
    recent.evaluated("f", [np.ones(100)], evaluate)  # too large to keep
    assert recent.kept_bytes("f") == kept
    recent.evaluated("f", [np.ones(100)], evaluate)
    assert len(calls) == 6


def test_a_shared_evaluation_equals_a_fresh_one(tx40_model):
    """Reference: the same model's evaluation without ``shared``; tolerance none. The shared
    result is read-only, the fresh one is the caller's; ``out`` and ``shared`` exclude each
    other."""
    rng = np.random.default_rng(5)
    q, qd, qdd = (rng.uniform(-1.0, 1.0, (50, tx40_model.n)) for _ in range(3))
    chi = tx40_model.base_values * 1.1
    pairs = [
        (tx40_model.regressor(q, qd, qdd), tx40_model.regressor(q, qd, qdd, shared=True)),
        (tx40_model.mass_matrix(q, chi), tx40_model.mass_matrix(q, chi, shared=True)),
        (
            tx40_model.coriolis_matrix(q, qd, chi),
            tx40_model.coriolis_matrix(q, qd, chi, shared=True),
        ),
        (
            tx40_model.inverse_dynamics(q, qd, qdd, chi),
            tx40_model.inverse_dynamics(q, qd, qdd, chi, shared=True),
        ),
        (tx40_model.mass_matrix(q[0]), tx40_model.mass_matrix(q[0], shared=True)),
        (tx40_model.friction(np.eye(6), chi), tx40_model.friction(np.eye(6), chi, shared=True)),
    ]
    for fresh, shared in pairs:
        np.testing.assert_array_equal(shared, fresh)
        assert fresh.flags.writeable and not shared.flags.writeable
    again = tx40_model.regressor(q, qd, qdd, shared=True)
    assert np.shares_memory(again, pairs[0][1])
    other = tx40_model.mass_matrix(q, chi * 1.5, shared=True)  # χ* is part of the inputs
    np.testing.assert_array_equal(other, tx40_model.mass_matrix(q, chi * 1.5))
    assert not np.array_equal(other, pairs[1][1])
    with pytest.raises(ValueError, match="takes no out"):
        tx40_model.regressor(q, qd, qdd, out=np.empty((50, tx40_model.n, tx40_model.n_b)),
                             shared=True)  # fmt: skip


def test_the_momentum_model_lives_as_long_as_its_model(tx40_model):
    """Reference: weak references. The same momentum model for the same dynamic model; once
    the dynamic model is let go, it, its momentum model and what they keep are freed at once
    (no cache holds them, and no reference cycle waits for the collector)."""
    model = DynamicModel(tx40_model.robot)
    momentum = momentum_model(model)
    assert momentum_model(model) is momentum
    rng = np.random.default_rng(4)
    momentum.terms(*(rng.uniform(-1.0, 1.0, (20, model.n)) for _ in range(2)))
    gone = [weakref.ref(model), weakref.ref(momentum)]
    gc.disable()  # freed by their reference counts, not by the collector of cycles
    try:
        del model, momentum
        assert [ref() for ref in gone] == [None, None]
    finally:
        gc.enable()


def test_two_threads_asking_at_once_keep_one_copy():
    """Reference: counted evaluations and the bytes kept. Two threads ask for the same new
    inputs while the first evaluation is under way: both evaluate (none waits), both get the
    outputs kept first, and the call is kept once."""
    recent = RecentCalls({"f": 4}, {"f": 2**20})
    calls, slow = [], threading.Barrier(2)

    def evaluate(inputs):
        calls.append(1)
        slow.wait(timeout=5)  # both evaluations under way at once
        return [inputs[0] + 1.0]

    x, got = np.arange(10.0), []
    threads = [
        threading.Thread(target=lambda: got.append(recent.evaluated("f", [x], evaluate)[0]))
        for _ in range(2)
    ]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert len(calls) == 2 and got[0] is got[1]
    assert recent.kept_bytes("f") == 2 * x.nbytes  # one copy of the inputs, one output


@pytest.mark.parametrize("diagonal", [False, True])
def test_left_out_parameters_count_as_zero_columns(diagonal):
    """Reference: the Monte Carlo rates and σ with the left-out columns of φ set to zero;
    tolerance none, for a full Σ and a diagonal one (each its own branch of σ_p). Leaving them out
    instead (φ unchanged, Σ's rows and columns zeroed for σ) changes no count, and the others'
    draws stay those of the same seed."""
    rng = np.random.default_rng(11)
    m, n, n_b = 300, 3, 7
    phi = rng.standard_normal((m, n, n_b))
    root = rng.standard_normal((n_b, n_b))
    covariance = root @ root.T * 0.01  # full, or its diagonal (the U configurations)
    if diagonal:
        covariance = np.diag(np.diag(covariance))
    names = ("XX1", "Fs1", "ZZ2", "Fv2", "Fs2", "ZZ3", "MX3")  # Fs…: Coulomb
    left_out = [1, 4]
    zeroed = phi.copy()
    zeroed[:, :, left_out] = 0.0
    sigma = parametric_sigma(zeroed, covariance)
    plain = covariance_without_coulomb(covariance, names)
    np.testing.assert_array_equal(parametric_sigma(phi, plain), sigma)
    online = 3.0 * sigma * 0.9
    expected = chunked_excursion_rates(
        [(zeroed, online, 3.0 * sigma)], covariance, draws=64, seed=2
    )
    found = chunked_excursion_rates(
        [(phi, online, 3.0 * sigma)], covariance, draws=64, seed=2, left_out=left_out
    )
    for key in expected:
        np.testing.assert_array_equal(found[key], expected[key])
    assert expected["online"][0].max() > 0  # some excursions counted


def test_a_call_not_to_keep_is_evaluated_and_changes_nothing_kept(tx40_model):
    """Reference: counted evaluations and the bytes kept. ``keep=False`` neither finds an equal
    call nor keeps its own (a long record's chunk); its outputs are read-only as a kept one's.
    The momentum terms of a chunk asked not to be kept leave the model's kept bytes as they
    were."""
    recent = RecentCalls({"f": 4}, {"f": 2**20})
    calls, evaluate = _counting()
    x = np.ones(5)
    recent.evaluated("f", [x], evaluate)
    kept = recent.kept_bytes("f")
    again = recent.evaluated("f", [x], evaluate, keep=False)
    assert len(calls) == 2 and not again[0].flags.writeable
    recent.evaluated("f", [x * 3.0], evaluate, keep=False)
    assert recent.kept_bytes("f") == kept
    momentum = momentum_model(tx40_model)
    rng = np.random.default_rng(8)
    q, qd = (rng.uniform(-1.0, 1.0, (40, tx40_model.n)) for _ in range(2))
    before = momentum._recent.kept_bytes("momentum_terms")
    chunk = momentum.terms(q, qd, keep=False)
    assert momentum._recent.kept_bytes("momentum_terms") == before
    np.testing.assert_array_equal(chunk[0], momentum.terms(q, qd)[0])  # tolerance none


def test_the_elastic_model_shares_its_motor_friction(elastic_model):
    """Reference: the same evaluation without ``shared``; tolerance none. Asked again with equal
    values, the same read-only array."""
    chi = elastic_model.base_values * 0.9
    fresh = elastic_model.motor_friction(np.eye(elastic_model.n), chi)
    shared = elastic_model.motor_friction(np.eye(elastic_model.n), chi, shared=True)
    np.testing.assert_array_equal(shared, fresh)
    again = elastic_model.motor_friction(np.eye(elastic_model.n), chi.copy(), shared=True)
    assert np.shares_memory(again, shared) and not shared.flags.writeable
