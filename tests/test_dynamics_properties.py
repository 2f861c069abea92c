"""Structural properties of the dynamic model, each against an analytic or independent reference."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from identification import catalog_path
from tests.helpers import assert_relative_close, random_states
from workbench.bench.pinocchio_peer import PinocchioPeer


def test_base_regressor_times_base_values_equals_standard_regressor_times_standard(tx40_model):
    """φ_rig χ_b = Y X (5): the regrouping loses nothing. Rounding only: 1e-12 relative."""
    q, qd, qdd = random_states(tx40_model.robot, 40, seed=10)
    base = tx40_model.regressor(q, qd, qdd) @ tx40_model.base_values
    standard = tx40_model.standard_regressor(q, qd, qdd) @ tx40_model.standard_values
    assert_relative_close(base, standard, rtol=1e-12, scale_axis=1)
    assert_relative_close(base, tx40_model.inverse_dynamics(q, qd, qdd), rtol=1e-12, scale_axis=1)


def test_estimated_parameters_enter_every_matrix(tx40_model):
    """With χ* ≠ χ, τ* = M* q̈ + C* q̇ + G* + τ_f* = φ χ* (17): all built from the same χ*."""
    rng = np.random.default_rng(11)
    params = tx40_model.base_values * (1.0 + 0.2 * rng.uniform(-1, 1, tx40_model.n_b))
    q, qd, qdd = random_states(tx40_model.robot, 20, seed=12)
    assembled = (
        np.einsum("kij,kj->ki", tx40_model.mass_matrix(q, params), qdd)
        + np.einsum("kij,kj->ki", tx40_model.coriolis_matrix(q, qd, params), qd)
        + tx40_model.gravity(q, params)
        + tx40_model.friction(qd, params)
    )
    assert_relative_close(
        assembled, tx40_model.regressor(q, qd, qdd) @ params, rtol=1e-12, scale_axis=1
    )
    assert_relative_close(
        tx40_model.inverse_dynamics(q, qd, qdd, params),
        tx40_model.regressor(q, qd, qdd) @ params,
        rtol=1e-12,
        scale_axis=1,
    )


@settings(max_examples=40, deadline=None, derandomize=True)
@given(st.integers(min_value=0, max_value=2**32 - 1))
def test_mass_matrix_is_symmetric_positive_definite(tx40_model, seed):
    """M_rig(q) = M_rigᵀ ≻ 0 at any posture (property test; symmetry to rounding, 1e-14)."""
    q, _, _ = random_states(tx40_model.robot, 1, seed=seed)
    mass = tx40_model.mass_matrix(q[0])
    np.testing.assert_allclose(mass, mass.T, rtol=0, atol=1e-14 * np.max(np.abs(mass)))
    assert np.linalg.eigvalsh(mass)[0] > 0.0


@pytest.mark.parametrize("name", ["tx40", "puma560"])
def test_mass_derivative_minus_twice_coriolis_is_skew(name, tx40_model, puma_model):
    """Ṁ − 2C is skew-symmetric. Ṁ by central difference along q̇ with h = 1e-6: its error is
    O(h²)·|∂³M| ≈ 1e-12, and rounding ε|M|/h ≈ 1e-10; tolerance 1e-7 relative to |C|."""
    model = {"tx40": tx40_model, "puma560": puma_model}[name]
    q, qd, _ = random_states(model.robot, 10, seed=13)
    h = 1e-6
    mass_dot = (model.mass_matrix(q + h * qd) - model.mass_matrix(q - h * qd)) / (2 * h)
    skew = mass_dot - 2.0 * model.coriolis_matrix(q, qd)
    scale = np.max(np.abs(model.coriolis_matrix(q, qd)))
    np.testing.assert_allclose(skew, -np.transpose(skew, (0, 2, 1)), rtol=0, atol=1e-7 * scale)


def test_coriolis_matrix_gives_the_velocity_terms_of_the_inverse_dynamics(tx40_model):
    """C(q, q̇) q̇ = τ(q, q̇, 0) − G(q) − τ_f(q̇) (1). Rounding only: 1e-12 relative."""
    q, qd, _ = random_states(tx40_model.robot, 30, seed=14)
    velocity_terms = (
        tx40_model.inverse_dynamics(q, qd, np.zeros_like(qd))
        - tx40_model.gravity(q)
        - tx40_model.friction(qd)
    )
    ours = np.einsum("kij,kj->ki", tx40_model.coriolis_matrix(q, qd), qd)
    assert_relative_close(ours, velocity_terms, rtol=1e-12, scale_axis=1)


def test_forward_dynamics_inverts_inverse_dynamics(tx40_model):
    """q̈ = FD(q, q̇, ID(q, q̇, q̈)). Conditioning of M_rig (≈1e3) times ε: 1e-11 relative."""
    q, qd, qdd = random_states(tx40_model.robot, 30, seed=15)
    tau = tx40_model.inverse_dynamics(q, qd, qdd)
    assert_relative_close(tx40_model.forward_dynamics(q, qd, tau), qdd, rtol=1e-11, scale_axis=1)


def test_free_frictionless_motion_conserves_energy(tx40_model):
    """Free motion without friction keeps T + V constant.

    Reference: conservation of mechanical energy, with T = ½ q̇ᵀ M_rig q̇ from the model and V from
    Pinocchio's potential energy (independent). Integrated with scipy's DOP853 at rtol 1e-11 over
    0.5 s; the drift must stay below 1e-7 of the energy exchanged (the range of T along the run).
    """
    model = tx40_model
    params = model.base_values.copy()
    friction = [i for i, name in enumerate(model.base_names) if name[:2] in ("Fv", "Fs")]
    params[friction] = 0.0
    peer = PinocchioPeer(catalog_path("tx40"))
    q0, qd0, _ = random_states(model.robot, 1, seed=16, speed=1.0)
    n = model.n

    def rhs(_, state):
        q, qd = state[:n], state[n:]
        return np.concatenate([qd, model.forward_dynamics(q, qd, np.zeros(n), params)])

    solution = solve_ivp(
        rhs,
        (0.0, 0.5),
        np.concatenate([q0[0], qd0[0]]),
        method="DOP853",
        rtol=1e-11,
        atol=1e-12,
        dense_output=False,
        t_eval=np.linspace(0, 0.5, 26),
    )
    q, qd = solution.y[:n].T, solution.y[n:].T
    kinetic = 0.5 * np.einsum("ki,kij,kj->k", qd, model.mass_matrix(q, params), qd)
    potential = np.array([peer.pin.computePotentialEnergy(peer.model, peer.data, row) for row in q])
    energy = kinetic + potential
    exchanged = np.ptp(kinetic)
    assert exchanged > 1.0  # the motion really moves energy between T and V
    np.testing.assert_allclose(energy, energy[0], rtol=0, atol=1e-7 * exchanged)
