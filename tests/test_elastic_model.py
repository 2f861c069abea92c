"""The elastic-joint model (2)–(4), (6)."""

from __future__ import annotations

import numpy as np

from tests.helpers import assert_relative_close, random_states


def _elastic_states(model, count, seed):
    q, qd, qdd = random_states(model.robot, count, seed=seed)
    rng = np.random.default_rng(seed + 1000)
    theta = q + rng.uniform(-1e-3, 1e-3, size=q.shape)
    thetad, thetadd = qd + rng.normal(size=q.shape), qdd + rng.normal(size=q.shape)
    return q, qd, qdd, theta, thetad, thetadd


def test_summed_equation_equals_link_plus_motor(elastic_model):
    """(4) = (2) + (3), with (4) assembled from M, C, G, τ_fa, J_mot, τ_fm independently of the
    link and motor equations; rounding only: 1e-12 relative."""
    model = elastic_model
    q, qd, qdd, theta, thetad, thetadd = _elastic_states(model, 20, seed=30)
    inertia, _ = model.drive_constants()
    summed = (
        np.einsum("kij,kj->ki", model.mass_matrix(q), qdd)
        + np.einsum("kij,kj->ki", model.coriolis_matrix(q, qd), qd)
        + model.gravity(q)
        + model.friction(qd)
        + inertia * thetadd
        + model.motor_friction(thetad)
    )
    parts = model.link_torque(q, qd, qdd, theta) + model.motor_torque(q, theta, thetad, thetadd)
    assert_relative_close(parts, summed, rtol=1e-12, scale_axis=1)
    assert_relative_close(
        model.total_torque(q, qd, qdd, theta, thetad, thetadd), summed, rtol=1e-12, scale_axis=1
    )


def test_flexible_regressor_gives_link_and_motor_equations(elastic_model):
    """φ_fl χ_fl = [(2) lhs; (3) lhs] (6); rounding only: 1e-12 relative."""
    model = elastic_model
    states = _elastic_states(model, 20, seed=31)
    q, qd, qdd, theta, thetad, thetadd = states
    stacked = model.regressor(*states) @ model.base_values
    assert_relative_close(
        stacked[:, :6], model.link_torque(q, qd, qdd, theta), rtol=1e-12, scale_axis=1
    )
    assert_relative_close(
        stacked[:, 6:], model.motor_torque(q, theta, thetad, thetadd), rtol=1e-12, scale_axis=1
    )
    assert model.n_b == 72  # 36 link + 6 × (Ia, Fva, Fsa, K, Fvm, Fsm)


def test_rigid_limit_of_the_summed_equation_is_the_rigid_model(elastic_model, tx40_model):
    """K → ∞ means θ = q, and (4) becomes (1) with F_v = F_va + F_vm (paper, end of II-A).
    tx40-elastic is tx40 with split friction, so the two models must agree to 1e-12."""
    q, qd, qdd = random_states(tx40_model.robot, 20, seed=32)
    total = elastic_model.total_torque(q, qd, qdd, q, qd, qdd)
    assert_relative_close(total, tx40_model.inverse_dynamics(q, qd, qdd), rtol=1e-12, scale_axis=1)


def _without_coulomb(model):
    """Base values with Coulomb friction removed (its sign(0) chatter would hide the 1/K trend)."""
    params = model.base_values.copy()
    params[[i for i, name in enumerate(model.base_names) if name.startswith("Fs")]] = 0.0
    return params


def test_elastic_motion_tends_to_rigid_motion_as_stiffness_grows(elastic_model, tx40_model):
    """Same torque, same start: the elastic trajectory approaches the rigid one as K grows, the
    gap shrinking at least 30× for each 100× in stiffness (deflections scale as 1/K).
    Both integrated with the same fine fixed-step RK4 (dt = 5e-6 s) over 20 ms, without Coulomb
    friction."""
    model = elastic_model
    q0 = np.array([0.1, -0.3, 0.4, 0.2, -0.5, 0.3])
    tau_m = tx40_model.gravity(q0) + 0.5
    rigid_params = _without_coulomb(tx40_model)
    stiffness_index = [i for i, name in enumerate(model.base_names) if name.startswith("K")]
    dt, steps, n = 5e-6, 4_000, 6

    def rk4(rhs, state):
        for _ in range(steps):
            k1 = rhs(state)
            k2 = rhs(state + 0.5 * dt * k1)
            k3 = rhs(state + 0.5 * dt * k2)
            k4 = rhs(state + dt * k3)
            state = state + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        return state

    def rigid_rhs(state):
        qdd = tx40_model.forward_dynamics(state[:n], state[n:], tau_m, rigid_params)
        return np.concatenate([state[n:], qdd])

    rigid = rk4(rigid_rhs, np.concatenate([q0, np.zeros(n)]))[:n]
    gaps = []
    for scale in (1e1, 1e3):
        params = _without_coulomb(model)
        params[stiffness_index] *= scale
        stiffness = model.drive_constants(params)[1]

        def elastic_rhs(state, params=params):
            q, qd, theta, thetad = np.split(state, 4)
            qdd, thetadd = model.forward_dynamics_elastic(
                q, qd, theta, thetad, tau_m, params=params
            )
            return np.concatenate([qd, qdd, thetad, thetadd])

        # Start at the static deflection of gravity, as the rigid arm starts at rest.
        theta0 = q0 + model.gravity(q0) / stiffness
        start = np.concatenate([q0, np.zeros(n), theta0, np.zeros(n)])
        gaps.append(np.max(np.abs(rk4(elastic_rhs, start)[:n] - rigid)))
    assert gaps[1] < gaps[0] / 30.0
