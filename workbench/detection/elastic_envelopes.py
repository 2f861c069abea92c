"""Envelopes of the elastic formulations fl1 (22) and fl2 (23) (:mod:`workbench.detection.elastic`).

Parametric: ±kσ_p with σ_p from the formulation's rows of φ_fl (6). Differentiation: the rigid
worst case on the link side, plus J_mot* δθ̈ + F_vm* δθ̇ on the motor side for fl2. fl1 adds
the position-quantization term K*(δq − δθ), bounded by K*(κ_q + κ_θ)/2; Coulomb friction is
bounded on each side that the formulation holds, as for the rigid residual.
"""

from __future__ import annotations

import numpy as np

from filters import DiscreteFilter, derivative_bounds, quantization_variance
from identification import DynamicModel
from workbench.detection.chunks import sample_chunks
from workbench.detection.elastic import (
    ElasticStates,
    Formulation,
    formulation_rows,
    viscous_levels,
)
from workbench.detection.envelopes import Envelopes, filter_memory, parametric_sigma, reversal_zone
from workbench.detection.residuals import (
    covariance_without_coulomb,
    without_coulomb,
)
from workbench.detection.uncertainty import ParameterUncertainty


def elastic_envelopes(
    model: DynamicModel,
    states: ElasticStates,
    uncertainty: ParameterUncertainty,
    scheme: DiscreteFilter,
    formulation: Formulation,
    *,
    timepts,
    joint_bounds,
    motor_bounds,
    kappa_joint: float,
    kappa_motor: float,
    k: float = 3.0,
) -> Envelopes:
    """Envelopes of formulation fl1 (22) or fl2 (23) (see the module docstring).

    Parameters
    ----------
    model : identification.DynamicModel
        The elastic model.
    states : ElasticStates
        Estimated joint and motor states, where φ_fl, M* and C* are evaluated.
    uncertainty : ParameterUncertainty
        χ* and Σ_χ*.
    scheme : filters.DiscreteFilter
        The differentiation filter of both encoders.
    formulation : {"fl1", "fl2"}
        Which equation the residual is written on.
    timepts : numpy.ndarray
        (N,) time (s).
    joint_bounds : tuple of numpy.ndarray
        (v_max, a_max) of q per axis (rad/s, rad/s²).
    motor_bounds : tuple of numpy.ndarray
        (v_max, a_max) of θ per axis (rad/s, rad/s²).
    kappa_joint : float
        Joint encoder resolution κ_q (rad).
    kappa_motor : float
        Motor encoder resolution κ_θ (rad).
    k : float
        Coverage factor (3 in the paper).

    Returns
    -------
    Envelopes
        Parametric, differentiation and Coulomb envelopes, and for fl1 the position term.
    """
    bounds_q = derivative_bounds(
        scheme,
        v_max=joint_bounds[0],
        a_max=joint_bounds[1],
        noise_variance=quantization_variance(kappa_joint),
        k=k,
    )
    bounds_t = derivative_bounds(
        scheme,
        v_max=motor_bounds[0],
        a_max=motor_bounds[1],
        noise_variance=quantization_variance(kappa_motor),
        k=k,
    )
    chi_star = uncertainty.estimate
    names = model.base_names
    model_states = states.model_states()
    sigma_p = np.empty(np.shape(model_states[0]))
    covariance = covariance_without_coulomb(uncertainty.covariance, names)  # (21)
    for chunk in sample_chunks(len(sigma_p)):
        phi = formulation_rows(model, [state[chunk] for state in model_states], formulation)
        sigma_p[chunk] = parametric_sigma(phi, covariance)
    joint = states.joint
    differentiation = link_halfwidth(model, joint.q, joint.qd, chi_star, bounds_q)
    inertia, stiffness = model.drive_constants(chi_star)
    memory = filter_memory(scheme)
    coulomb = _coulomb_levels(model, uncertainty, "a", k, joint.qd, bounds_q.total_d, memory)
    position = None
    if formulation == "fl1":
        position = np.broadcast_to(
            np.abs(stiffness) * 0.5 * (kappa_joint + kappa_motor), differentiation.shape
        ).copy()
    else:
        motor_viscous = viscous_levels(model, chi_star, motor=True)
        differentiation = (
            differentiation
            + np.abs(inertia) * bounds_t.total_dd
            + np.abs(motor_viscous) * bounds_t.total_d
        )
        coulomb = coulomb + _coulomb_levels(
            model, uncertainty, "m", k, states.motor.qd, bounds_t.total_d, memory
        )
    return Envelopes(
        timepts=np.asarray(timepts),
        k=k,
        sigma_p=sigma_p,
        parametric=k * sigma_p,
        differentiation=differentiation,
        coulomb=coulomb,
        derivative_bounds=bounds_q,
        position=position,
    )


def link_halfwidth(model: DynamicModel, q, qd, chi_star, bounds_q) -> np.ndarray:
    """Worst case of the link side's δτ^d: Σ_j |M*_ij| b_dd,j + |C*_ij + F_va*,ij| b_d,j.

    Parameters
    ----------
    model : identification.DynamicModel
        The elastic model.
    q, qd : numpy.ndarray
        (N, n) estimated joint positions (rad) and velocities (rad/s).
    chi_star : numpy.ndarray
        (n_b,) χ* (its Coulomb part is left out).
    bounds_q : filters.DerivativeBounds
        b_d, b_dd of the joint encoders.

    Returns
    -------
    numpy.ndarray
        (N, n) half-width (N·m).
    """
    nc = without_coulomb(chi_star, model.base_names)
    viscous = np.diag(viscous_levels(model, chi_star, motor=False))
    halfwidth = np.empty(np.shape(q))
    for chunk in sample_chunks(len(halfwidth)):
        damping = model.coriolis_matrix(q[chunk], qd[chunk], nc) + viscous
        mass = model.mass_matrix(q[chunk], nc)
        halfwidth[chunk] = np.abs(mass) @ bounds_q.total_dd + np.abs(damping) @ bounds_q.total_d
    return halfwidth


def side_coulomb_constants(
    model: DynamicModel, uncertainty: ParameterUncertainty, side: str
) -> tuple[np.ndarray, np.ndarray]:
    """|F_s*| and σ_Fs per axis of the joint (``"a"``) or motor (``"m"``) side.

    Parameters
    ----------
    model : identification.DynamicModel
        The elastic model.
    uncertainty : ParameterUncertainty
        χ* and Σ_χ*.
    side : {"a", "m"}
        Which friction: F_sa of the joints or F_sm of the motors.

    Returns
    -------
    tuple of numpy.ndarray
        (|F_s*|, σ_Fs), each (n,) in N·m.
    """
    names = model.base_names
    star = uncertainty.estimate
    levels, stds = np.zeros(model.n), np.zeros(model.n)
    for index, name in enumerate(names):
        if name.startswith(f"Fs{side}"):
            joint = int(name[3:]) - 1
            levels[joint] = abs(star[index])
            stds[joint] = np.sqrt(uncertainty.covariance[index, index])
    return levels, stds


def _coulomb_levels(model, uncertainty, side, k, velocity, bound_d, memory) -> np.ndarray:
    """k σ_Fs + 4|F_s*| in the reversal zone, for the joint (``"a"``) or motor (``"m"``) side."""
    levels, stds = side_coulomb_constants(model, uncertainty, side)
    return k * stds + 4.0 * levels * reversal_zone(velocity, bound_d, memory)
