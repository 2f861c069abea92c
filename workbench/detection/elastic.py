"""Residuals of elastic-joint robots and their envelopes: the fl1 and fl2 formulations (22), (23).

With joint encoders q* and motor encoders θ* (both quantized) and their filtered derivatives:

- fl1, from the link equation (2): r = M*(q*) q̈* + C* q̇* + G* + τ_fa*(q̇*) + K*(q* − θ*), which is
  τ_ext in the ideal case; δτ^p = φ_link δχ, δτ^d = M* δq̈ + (C* + F_va*) δq̇ (22). The position
  term K*(δq − δθ) — quantization of both encoders through the stiffness — is not in (22); it is
  kept apart here (bounded by K*(κ_q + κ_θ)/2), because with harmonic-drive stiffnesses it is not
  small (K κ ≈ 0.6 N·m for K = 1e5 N·m/rad and κ = 6e-6 rad).
- fl2, from the summed equation (4): r = (2) + (3) − τ_m with estimated quantities, where K
  cancels; δτ^p = (φ_link + φ_motor) δχ, δτ^d adds J_mot* δθ̈ + F_vm* δθ̇ (23).

Coulomb friction is left out of δτ (as the paper does) and reported apart, like the rigid case.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from filters import DiscreteFilter, derivative_bounds, quantization_variance
from workbench.detection.envelopes import Envelopes, filter_memory, parametric_sigma, reversal_zone
from workbench.detection.residuals import (
    EstimatedStates,
    ResidualAnalysis,
    coulomb_indices,
    estimate_states,
    without_coulomb,
)
from workbench.detection.uncertainty import ParameterUncertainty

Formulation = Literal["fl1", "fl2"]


@dataclass(frozen=True)
class ElasticStates:
    """Estimated joint-side and motor-side states."""

    joint: EstimatedStates
    motor: EstimatedStates

    def model_states(self) -> tuple[np.ndarray, ...]:
        """(q, q̇, q̈, θ, θ̇, θ̈) in the order of the elastic regressor (6)."""
        j, m = self.joint, self.motor
        return (j.q, j.qd, j.qdd, m.q, m.qd, m.qdd)


def _torque(model, states, params, formulation: Formulation) -> np.ndarray:
    q, qd, qdd, theta, thetad, thetadd = states
    link = model.link_torque(q, qd, qdd, theta, params)
    if formulation == "fl1":
        return link
    return link + model.motor_torque(q, theta, thetad, thetadd, params)


def _rows(model, states, formulation: Formulation) -> np.ndarray:
    """The formulation's rows of φ_fl (6): link rows, or link + motor rows."""
    phi = model.regressor(*states)
    n = model.n
    return phi[:, :n] if formulation == "fl1" else phi[:, :n] + phi[:, n:]


def _viscous(model, params, motor: bool) -> np.ndarray:
    names = model.base_names
    eye = np.eye(model.n)
    friction = model.motor_friction if motor else model.friction
    return np.diag(friction(eye, without_coulomb(params, names)))


def elastic_residual(
    model,
    record,
    uncertainty: ParameterUncertainty,
    scheme: DiscreteFilter,
    formulation: Formulation,
    *,
    with_truth: bool = True,
) -> tuple[ResidualAnalysis, ElasticStates, np.ndarray | None]:
    """Residual and error terms of formulation fl1 (22) or fl2 (23).

    Returns
    -------
    analysis : ResidualAnalysis
        As for the rigid residual; ``gap`` is ε after the position term is taken out.
    states : ElasticStates
        The estimated states.
    position_error : numpy.ndarray or None
        K*(δq − δθ) for fl1 (zero for fl2), None without the truth.
    """
    estimated = ElasticStates(
        estimate_states(record.q_meas, scheme), estimate_states(record.theta_meas, scheme)
    )
    star = estimated.model_states()
    chi_star = uncertainty.estimate
    tau_star = _torque(model, star, chi_star, formulation)
    residual = tau_star if formulation == "fl1" else tau_star - record.tau_m
    terms = dict.fromkeys(("exact", "parametric", "differentiation", "gap", "coulomb"))
    position = None
    if with_truth:
        truth = (record.q, record.qd, record.qdd, record.theta, record.thetad, record.thetadd)
        terms, position = _error_terms(model, star, truth, chi_star, formulation)
    analysis = ResidualAnalysis(
        timepts=np.asarray(record.timepts),
        residual=residual,
        estimated_torque=tau_star,
        exact_error=terms["exact"],
        parametric_error=terms["parametric"],
        differentiation_error=terms["differentiation"],
        gap=terms["gap"],
        coulomb_error=terms["coulomb"],
        states=estimated.joint,
    )
    return analysis, estimated, position


def _error_terms(model, star, truth, chi_star, formulation):
    names = model.base_names
    chi = model.base_values
    star_nc, true_nc = without_coulomb(chi_star, names), without_coulomb(chi, names)
    exact = _torque(model, star, star_nc, formulation) - _torque(model, truth, true_nc, formulation)
    parametric = _rows(model, truth, formulation) @ (star_nc - true_nc)
    q, qd = star[0], star[1]
    dqd, dqdd = star[1] - truth[1], star[2] - truth[2]
    differentiation = (
        np.einsum("kij,kj->ki", model.mass_matrix(q, star_nc), dqdd)
        + np.einsum("kij,kj->ki", model.coriolis_matrix(q, qd, star_nc), dqd)
        + dqd * _viscous(model, chi_star, motor=False)
    )
    inertia, stiffness = model.drive_constants(chi_star)
    if formulation == "fl1":
        position = stiffness * ((star[0] - star[3]) - (truth[0] - truth[3]))
    else:
        position = np.zeros_like(exact)
        differentiation = differentiation + inertia * (star[5] - truth[5])
        differentiation = differentiation + _viscous(model, chi_star, motor=True) * (
            star[4] - truth[4]
        )
    coulomb = (
        _torque(model, star, chi_star, formulation) - _torque(model, star, star_nc, formulation)
    ) - (_torque(model, truth, chi, formulation) - _torque(model, truth, true_nc, formulation))
    gap = np.abs(exact - parametric - differentiation - position)
    return {
        "exact": exact,
        "parametric": parametric,
        "differentiation": differentiation,
        "gap": gap,
        "coulomb": coulomb,
    }, position


def elastic_envelopes(
    model,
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
    """Envelopes of formulation fl1 or fl2 (see the module docstring).

    ``joint_bounds`` and ``motor_bounds`` are (v_max, a_max) of q and θ per axis.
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
    phi = _rows(model, states.model_states(), formulation)
    phi[:, :, coulomb_indices(names)] = 0.0
    sigma_p = parametric_sigma(phi, uncertainty.covariance)
    joint = states.joint
    nc = without_coulomb(chi_star, names)
    damping = model.coriolis_matrix(joint.q, joint.qd, nc) + np.diag(
        _viscous(model, chi_star, motor=False)
    )
    differentiation = (
        np.abs(model.mass_matrix(joint.q, nc)) @ bounds_q.total_dd
        + np.abs(damping) @ bounds_q.total_d
    )
    inertia, stiffness = model.drive_constants(chi_star)
    memory = filter_memory(scheme)
    coulomb = _coulomb_levels(model, uncertainty, "a", k, joint.qd, bounds_q.total_d, memory)
    position = None
    if formulation == "fl1":
        position = np.broadcast_to(
            np.abs(stiffness) * 0.5 * (kappa_joint + kappa_motor), differentiation.shape
        ).copy()
    else:
        motor_viscous = _viscous(model, chi_star, motor=True)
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


def _coulomb_levels(model, uncertainty, side, k, velocity, bound_d, memory) -> np.ndarray:
    """k σ_Fs + 4|F_s*| in the reversal zone, for the joint (``"a"``) or motor (``"m"``) side."""
    names = model.base_names
    star = uncertainty.estimate
    levels, stds = np.zeros(model.n), np.zeros(model.n)
    for index, name in enumerate(names):
        if name.startswith(f"Fs{side}"):
            joint = int(name[3:]) - 1
            levels[joint] = abs(star[index])
            stds[joint] = np.sqrt(uncertainty.covariance[index, index])
    return k * stds + 4.0 * levels * reversal_zone(velocity, bound_d, memory)
