"""Residuals of elastic-joint robots: the fl1 and fl2 formulations (22), (23).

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

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from filters import DiscreteFilter
from identification import DynamicModel
from workbench.detection.chunks import sample_chunks
from workbench.detection.residuals import (
    EstimatedStates,
    ResidualAnalysis,
    estimate_states,
    without_coulomb,
)
from workbench.detection.uncertainty import ParameterUncertainty
from workbench.simulation.recording import Recording

Formulation = Literal["fl1", "fl2"]


@dataclass(frozen=True)
class ElasticStates:
    """Estimated joint-side and motor-side states.

    Parameters
    ----------
    joint : EstimatedStates
        q*, q̇*, q̈* of the joint encoders.
    motor : EstimatedStates
        θ*, θ̇*, θ̈* of the motor encoders.
    """

    joint: EstimatedStates
    motor: EstimatedStates

    def model_states(self) -> tuple[np.ndarray, ...]:
        """The states in the order of the elastic regressor (6).

        Returns
        -------
        tuple of numpy.ndarray
            (q, q̇, q̈, θ, θ̇, θ̈), each (N, n).
        """
        j, m = self.joint, self.motor
        return (j.q, j.qd, j.qdd, m.q, m.qd, m.qdd)


def _torque(model, states, params, formulation: Formulation) -> np.ndarray:
    q, qd, qdd, theta, thetad, thetadd = states
    link = model.link_torque(q, qd, qdd, theta, params)
    if formulation == "fl1":
        return link
    return link + model.motor_torque(q, theta, thetad, thetadd, params)


def formulation_rows(
    model: DynamicModel, states: Sequence[np.ndarray], formulation: Formulation
) -> np.ndarray:
    """The formulation's rows of φ_fl (6): link rows for fl1 (22), link + motor rows for fl2 (23).

    Parameters
    ----------
    model : identification.DynamicModel
        The elastic model.
    states : sequence of numpy.ndarray
        (q, q̇, q̈, θ, θ̇, θ̈), each (N, n), in rad, rad/s, rad/s².
    formulation : {"fl1", "fl2"}
        Which rows.

    Returns
    -------
    numpy.ndarray
        (N, n, n_b) regressor rows.
    """
    phi = model.regressor(*states)
    n = model.n
    return phi[:, :n] if formulation == "fl1" else phi[:, :n] + phi[:, n:]


def viscous_levels(model: DynamicModel, params: np.ndarray, motor: bool) -> np.ndarray:
    """Viscous friction coefficients per axis of a parameter vector, Coulomb left out.

    Parameters
    ----------
    model : identification.DynamicModel
        The elastic model.
    params : numpy.ndarray
        (n_b,) base parameters.
    motor : bool
        F_vm of the motor side instead of F_va of the joint side.

    Returns
    -------
    numpy.ndarray
        (n,) viscous coefficients (N·m·s/rad).
    """
    names = model.base_names
    eye = np.eye(model.n)
    friction = model.motor_friction if motor else model.friction
    return np.diag(friction(eye, without_coulomb(params, names)))


def elastic_residual(
    model: DynamicModel,
    record: Recording,
    uncertainty: ParameterUncertainty,
    scheme: DiscreteFilter,
    formulation: Formulation,
    *,
    with_truth: bool = True,
) -> tuple[ResidualAnalysis, ElasticStates, np.ndarray | None]:
    """Residual and error terms of formulation fl1 (22) or fl2 (23).

    Parameters
    ----------
    model : identification.DynamicModel
        The elastic model (true parameters ``base_values``).
    record : Recording
        Signals with both encoders (``q_meas``, ``theta_meas``) and ``tau_m``; for the error
        terms the plant's ``q, qd, qdd, theta, thetad, thetadd``.
    uncertainty : ParameterUncertainty
        χ*.
    scheme : filters.DiscreteFilter
        The differentiation filter G of both encoders.
    formulation : {"fl1", "fl2"}
        Link equation (2) or summed equation (4).
    with_truth : bool
        Compute the error terms (simulation only).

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
    q, qd = star[0], star[1]
    dqd, dqdd = star[1] - truth[1], star[2] - truth[2]
    parametric, link = np.empty_like(exact), np.empty_like(exact)
    for chunk in sample_chunks(len(exact)):
        rows = formulation_rows(model, [state[chunk] for state in truth], formulation)
        parametric[chunk] = rows @ (star_nc - true_nc)
        link[chunk] = np.einsum(
            "kij,kj->ki", model.mass_matrix(q[chunk], star_nc), dqdd[chunk]
        ) + np.einsum("kij,kj->ki", model.coriolis_matrix(q[chunk], qd[chunk], star_nc), dqd[chunk])
    differentiation = link + dqd * viscous_levels(model, chi_star, motor=False)
    inertia, stiffness = model.drive_constants(chi_star)
    if formulation == "fl1":
        position = stiffness * ((star[0] - star[3]) - (truth[0] - truth[3]))
    else:
        position = np.zeros_like(exact)
        differentiation = differentiation + inertia * (star[5] - truth[5])
        differentiation = differentiation + viscous_levels(model, chi_star, motor=True) * (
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
