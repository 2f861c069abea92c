"""The elastic-joint model (2)–(4), (6)."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest

from identification import catalog_path
from tests.helpers import assert_relative_close, random_states
from workbench.bench.pinocchio_peer import PinocchioPeer


def _elastic_states(model, count, seed):
    q, qd, qdd = random_states(model.robot, count, seed=seed)
    rng = np.random.default_rng(seed + 1000)
    theta = q + rng.uniform(-1e-3, 1e-3, size=q.shape)
    thetad, thetadd = qd + rng.normal(size=q.shape), qdd + rng.normal(size=q.shape)
    return q, qd, qdd, theta, thetad, thetadd


@pytest.fixture(scope="module")
def elastic_peer():
    """Pinocchio's model of tx40-elastic and the file's drive data (K, J_mot, friction split),
    read from the TOML here."""
    path = catalog_path("tx40-elastic")
    with path.open("rb") as stream:
        joints = tomllib.load(stream)["joint"]
    drive = {
        key: np.array([joint["elastic"][key] for joint in joints])
        for key in ("K", "Fva", "Fsa", "Fvm", "Fsm")
    }
    drive["Ia"] = np.array([joint["Ia"] for joint in joints])
    return PinocchioPeer(path), drive


def test_link_and_motor_equations_match_pinocchio(elastic_model, elastic_peer):
    """(2) and (3) against a reference written here: Pinocchio's RNEA of the links (no rotor
    inertia) + F_va q̇ + F_sa sign(q̇) + K (q − θ) for the link equation, and
    J_mot θ̈ + F_vm θ̇ + F_sm sign(θ̇) − K (q − θ) for the motor equation, with K, J_mot and the
    friction split of the robot file. Double-precision recursions on both sides: 1e-10 of each
    sample's largest torque (measured ~1e-15)."""
    peer, drive = elastic_peer
    q, qd, qdd, theta, thetad, thetadd = _elastic_states(elastic_model, 40, seed=33)
    deflection = drive["K"] * (q - theta)
    link = np.array([
        peer.pin.rnea(peer.model, peer.data, *state) for state in zip(q, qd, qdd, strict=True)
    ])  # fmt: skip
    link += drive["Fva"] * qd + drive["Fsa"] * np.sign(qd) + deflection
    motor = drive["Ia"] * thetadd + drive["Fvm"] * thetad + drive["Fsm"] * np.sign(thetad)
    motor -= deflection
    assert_relative_close(
        elastic_model.link_torque(q, qd, qdd, theta), link, rtol=1e-10, scale_axis=1
    )
    assert_relative_close(
        elastic_model.motor_torque(q, theta, thetad, thetadd), motor, rtol=1e-10, scale_axis=1
    )
    # The spring is not lost in the rounding: K (q − θ) is over 1e6 tolerances on each side.
    assert np.all(np.abs(deflection).max(axis=1) > 1e6 * 1e-10 * np.abs(link).max(axis=1))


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


@pytest.mark.slow  # 48 000 single-sample model calls of RK4 (about 25 s)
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
