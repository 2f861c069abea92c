"""The model terms of the Kalman filter: the rigid model (1), or the link side (2) if elastic.

Rigid: the free acceleration a = M̂⁻¹(τ_m − ĥ) of (1), with τ_m held over each step as the plant
holds it. Elastic (the link-side form, docs/kalman.md): a = M̂⁻¹(K̂ (θ* − q*) − Ĉ q̇* − Ĝ − τ̂_fa)
of (2), the spring torque of both encoders in place of τ_m, the filter's input over each step
its trapezoid (:func:`step_inputs`); its input noise holds φ Σ_χ* φᵀ of the link rows of (6)
and the joint-side Coulomb terms only, the motor equation (3) being unused.
"""

from __future__ import annotations

import numpy as np

from identification import DynamicModel
from workbench.detection import kalman_kernel
from workbench.detection.elastic_envelopes import side_coulomb_constants
from workbench.detection.envelopes import coulomb_constants, sample_chunks
from workbench.detection.residuals import covariance_without_coulomb
from workbench.detection.uncertainty import ParameterUncertainty


def free_drive(model, q, qd, tau_m, params, theta=None) -> np.ndarray:
    """τ_m − h_χ(q, q̇) (rigid) or −τ_link, K_χ (θ − q) − C q̇ − G − τ_fa (elastic, (2)).

    The torque that accelerates the arm when no external torque acts (:func:`free_acceleration`).

    Parameters
    ----------
    model : identification.DynamicModel
        The rigid or elastic model.
    q, qd, tau_m : numpy.ndarray
        (N, n) positions (rad), velocities (rad/s), motor torques (N·m; unused if elastic).
    params : numpy.ndarray
        (n_b,) the parameters χ of h.
    theta : numpy.ndarray, optional
        (N, n) motor positions after the reduction (rad); required for an elastic model.

    Returns
    -------
    numpy.ndarray
        (N, n) N·m.
    """
    rest = np.zeros_like(qd)
    if model.elastic:
        return -model.link_torque(q, qd, rest, theta, params)
    return tau_m - model.inverse_dynamics(q, qd, rest, params)


def free_acceleration(model, q, qd, tau_m, params, theta=None) -> np.ndarray:
    """a = M_χ(q)⁻¹ (τ_m − h_χ(q, q̇)): the model's acceleration without external torque.

    For an elastic model, the link equation (2): a = M_χ(q)⁻¹ (K_χ (θ − q) − C q̇ − G − τ_fa),
    driven by the spring torque of the encoders, not by τ_m (the link-side form).

    Parameters
    ----------
    model, q, qd, tau_m
        As :func:`free_drive`.
    params : numpy.ndarray
        (n_b,) the parameters χ of h and M.
    theta : numpy.ndarray, optional
        As :func:`free_drive`.

    Returns
    -------
    numpy.ndarray
        (N, n) rad/s².
    """
    drive = free_drive(model, q, qd, tau_m, params, theta)
    return np.linalg.solve(model.mass_matrix(q, params), drive[..., None])[..., 0]


def inverse_and_acceleration(mass: np.ndarray, drive: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """M⁻¹ and the free acceleration a = M⁻¹ drive of each sample.

    In one compiled pass where a C compiler is there (:func:`kalman_kernel.mass_inverse`), the
    ~1 µs per 6 × 6 matrix of numpy's batched ``inv`` and ``solve`` being call overhead; else,
    or when the pass meets an exactly zero pivot, with numpy.

    Parameters
    ----------
    mass : numpy.ndarray
        (N, n, n) M_χ(q).
    drive : numpy.ndarray
        (N, n) :func:`free_drive` (N·m).

    Returns
    -------
    tuple of numpy.ndarray
        (N, n, n) M⁻¹ and (N, n) a (rad/s²).

    Raises
    ------
    numpy.linalg.LinAlgError
        When numpy finds some M singular.
    """
    if kalman_kernel.available():
        done = kalman_kernel.mass_inverse(mass, drive)
        if done is not None:
            return done
    return np.linalg.inv(mass), np.linalg.solve(mass, drive[..., None])[..., 0]


def step_inputs(model: DynamicModel, acceleration: np.ndarray) -> np.ndarray:
    """The filter's input over each step [t_k, t_k+1] from the free accelerations at the samples.

    Rigid: a_k itself, τ_m being held over the step by the plant. Elastic: the trapezoid
    (a_k + a_k+1)/2, since the spring torque is not held (it follows the joint's fast
    oscillation); causal, as θ*_k+1 and q*_k+1 arrive with the measurement y_k+1 that closes
    the step. The last sample keeps its own a (no step follows it).

    Parameters
    ----------
    model : identification.DynamicModel
        The rigid or elastic model.
    acceleration : numpy.ndarray
        (N, n, ...) free accelerations at the samples (rad/s²).

    Returns
    -------
    numpy.ndarray
        The same shape: the input of each step.
    """
    if not model.elastic:
        return acceleration
    inputs = np.array(acceleration, dtype=float)
    inputs[:-1] = 0.5 * (inputs[:-1] + inputs[1:])
    return inputs


def link_stiffness(model: DynamicModel, params: np.ndarray) -> np.ndarray:
    """The diagonal stiffness K_χ of an elastic model's (2): ∂τ_link/∂(q − θ) (N·m/rad).

    Parameters
    ----------
    model : identification.DynamicModel
        The elastic model.
    params : numpy.ndarray
        (n_b,) base parameters χ.

    Returns
    -------
    numpy.ndarray
        (n,) K_j.
    """
    n = model.n
    rest = np.zeros((n, n))
    spring = model.link_torque(rest, rest, rest, np.eye(n), params)
    return -np.diag(spring - model.link_torque(rest, rest, rest, rest, params))


def link_coulomb_constants(
    model: DynamicModel, uncertainty: ParameterUncertainty
) -> tuple[np.ndarray, np.ndarray]:
    """|F_s*| and σ_Fs per axis of the torque the filter models (N·m).

    Rigid: :func:`workbench.detection.envelopes.coulomb_constants`. Elastic: the joint side
    F_sa of (2) alone, since the link-side form does not use the motor equation (3).

    Parameters
    ----------
    model : identification.DynamicModel
        The rigid or elastic model.
    uncertainty : ParameterUncertainty
        χ* and Σ_χ*.

    Returns
    -------
    tuple of numpy.ndarray
        (|F_s*|, σ_Fs), each (n,).
    """
    if model.elastic:
        return side_coulomb_constants(model, uncertainty, "a")
    return coulomb_constants(model, uncertainty)


def input_covariance(
    model: DynamicModel,
    states: tuple[np.ndarray, ...],
    covariance: np.ndarray,
) -> np.ndarray:
    """φ Σ_χ* φᵀ along (q, q̇, q̈), Coulomb columns left out, chunk by chunk.

    For an elastic model φ is the link rows of (6) (those of (2)), along (q, q̇, q̈, θ): the
    motor velocities do not enter them and are taken zero.

    Parameters
    ----------
    model : identification.DynamicModel
        The rigid or elastic model.
    states : tuple of numpy.ndarray
        q, q̇, q̈ (and θ, elastic), each (N, n).
    covariance : numpy.ndarray
        (n_b, n_b) Σ_χ*.

    Returns
    -------
    numpy.ndarray
        (N, n, n) (N·m)².
    """
    covariance = covariance_without_coulomb(covariance, model.base_names)  # (21)
    diagonal = np.diag(covariance)
    is_diagonal = np.array_equal(covariance, np.diag(diagonal))  # U-configurations
    count, n = np.shape(states[0])
    out = np.empty((count, n, n))
    compiled = kalman_kernel.available()
    for chunk in sample_chunks(count):
        parts = [state[chunk] for state in states]
        if model.elastic:
            rest = np.zeros_like(parts[0])
            phi = model.regressor(*parts, rest, rest)[:, :n]
        else:
            phi = model.regressor(*parts)
        if is_diagonal and compiled:
            kalman_kernel.diagonal_congruence(phi, diagonal, out[chunk])
        elif is_diagonal:
            out[chunk] = (phi * diagonal) @ np.swapaxes(phi, 1, 2)
        else:
            out[chunk] = phi @ covariance @ np.swapaxes(phi, 1, 2)
    return out
