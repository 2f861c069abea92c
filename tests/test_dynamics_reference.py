"""The rigid dynamics against Pinocchio, built independently from the same robot files.

Reference: Pinocchio (``pin``) RNEA, CRBA, generalized gravity and Coriolis matrix, plus the
files' rotor inertia and friction (:class:`workbench.bench.pinocchio_peer.PinocchioPeer`, which
reads the TOML itself with Pinocchio's own SE3 placements and inertia transforms).
Tolerance: 1e-10 relative to the largest entry; both are double-precision recursions, agreement
is measured near 1e-15.
"""

from __future__ import annotations

import numpy as np
import pytest

from identification import catalog_path
from tests.helpers import assert_relative_close, random_states
from workbench.bench.pinocchio_peer import PinocchioPeer

RTOL = 1e-10


@pytest.fixture(params=["tx40", "puma560"])
def model_and_peer(request, tx40_model, puma_model):
    model = {"tx40": tx40_model, "puma560": puma_model}[request.param]
    return model, PinocchioPeer(catalog_path(request.param))


def test_inverse_dynamics_matches_pinocchio(model_and_peer):
    model, peer = model_and_peer
    q, qd, qdd = random_states(model.robot, 50, seed=1)
    expected = np.array([peer.inverse_dynamics(*s) for s in zip(q, qd, qdd, strict=True)])
    assert_relative_close(model.inverse_dynamics(q, qd, qdd), expected, rtol=RTOL, scale_axis=1)


def test_mass_matrix_matches_pinocchio(model_and_peer):
    model, peer = model_and_peer
    q, _, _ = random_states(model.robot, 50, seed=2)
    expected = np.array([peer.mass_matrix(row) for row in q])
    assert_relative_close(model.mass_matrix(q), expected, rtol=RTOL, scale_axis=(1, 2))


def test_gravity_matches_pinocchio(model_and_peer):
    model, peer = model_and_peer
    q, _, _ = random_states(model.robot, 50, seed=3)
    expected = np.array([peer.gravity(row) for row in q])
    assert_relative_close(model.gravity(q), expected, rtol=RTOL, scale_axis=1)


def test_coriolis_torque_matches_pinocchio(model_and_peer):
    """C q̇ is unique (C itself is not): compare it with Pinocchio's C q̇."""
    model, peer = model_and_peer
    q, qd, _ = random_states(model.robot, 50, seed=4)
    ours = np.einsum("kij,kj->ki", model.coriolis_matrix(q, qd), qd)
    expected = np.array([peer.coriolis_matrix(a, b) @ b for a, b in zip(q, qd, strict=True)])
    assert_relative_close(ours, expected, rtol=RTOL, scale_axis=1)


def test_one_sample_calls_drop_the_sample_axis(tx40_model):
    q, qd, qdd = random_states(tx40_model.robot, 3, seed=5)
    np.testing.assert_array_equal(
        tx40_model.inverse_dynamics(q[1], qd[1], qdd[1]), tx40_model.inverse_dynamics(q, qd, qdd)[1]
    )
    assert tx40_model.mass_matrix(q[0]).shape == (6, 6)
    assert tx40_model.regressor(q[0], qd[0], qdd[0]).shape == (6, tx40_model.n_b)
