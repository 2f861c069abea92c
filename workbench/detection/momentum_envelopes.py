"""Envelopes of the momentum observer's errors, bounded like the direct residual's (III-C).

Every error enters the observer through r_k = a r_{k−1} + g Δp_k − c0 u_k − c1 u_{k−1}
(:mod:`workbench.detection.momentum`), so it is a sum of two first-order filters:
F_p = g(1 − z⁻¹)/(1 − az⁻¹) on the momentum error δp and F_u = (c0 + c1 z⁻¹)/(1 − az⁻¹) on the
input error δu. For a filter with impulse response h and |x_k| ≤ X_k,
|Σ h_m x_{k−m}| ≤ Σ |h_m| X_{k−m}; the |h| of a first-order filter is again first order
(:func:`absolute_filter`), so each worst case is one first-order filter per axis.

- Parametric: δr^p = Φ_O δχ, δχ ~ N(0, Σ_χ*) (full covariance): ±k σ_p with
  σ_p = sqrt(diag(Φ_O Σ Φ_Oᵀ)), Φ_O at the estimated states, Coulomb columns left out.
- Differentiation: only |δq̇_j| ≤ b_d,j = A_d,j + kσ_d,j enters (no q̈*): δp = (∂p/∂v) δv with
  ∂p/∂q̇ = M̂ (and ∂p/∂θ̇ = Ĵ_mot), δβ = (Jᵀ − F̂_v) δq̇ (− F̂_vm δθ̇); the envelope is
  |F_p|[|∂p/∂v| b] + |F_u|[|∂β/∂v| b]. Note |F_p| has the gain Σ|h_m| = 2g ≈ 2K_O per unit
  of δp (h_0 = g, then g(a − 1)a^{m−1}): the observer's differentiation envelope grows with K_O.
- Coulomb, as the direct residual does it: |F_u|[kσ_Fs + 2|F̂_s| z] with z the reversal zone
  (|q̇*| ≤ b_d, widened by the filter's memory), plus the velocity error of the friction's
  acceleration jump 2F_s/M at a reversal, δq̇ ≈ 2|F̂_s| τ_g / M̂_jj (τ_g the velocity filter's
  lag, :func:`velocity_lag`), through |F_p| M̂.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from filters import (
    DiscreteFilter,
    derivative_bounds,
    quantization_variance,
    velocity_from_position,
)
from identification import DynamicModel
from identification.momentum import MomentumTerms
from workbench.detection import observer_regressor
from workbench.detection.chunks import kept_whole
from workbench.detection.envelopes import (
    Envelopes,
    filter_memory,
    parametric_sigma,
    reversal_zone,
    sample_chunks,
)
from workbench.detection.first_order_kernel import first_order_filters
from workbench.detection.momentum import VelocityStates, momentum_model
from workbench.detection.observer import MomentumObserver
from workbench.detection.residuals import coulomb_indices, without_coulomb
from workbench.detection.uncertainty import ParameterUncertainty


def absolute_filter(b0: float, b1: float, a: float) -> tuple[list[float], list[float]]:
    """(b, a) of the filter whose impulse response is |h| for h of (b0 + b1 z⁻¹)/(1 − a z⁻¹).

    h_0 = b0 and h_m = a^{m−1}(a b0 + b1) for m ≥ 1, so |h| is the response of
    (|b0| + (|a b0 + b1| − |a||b0|) z⁻¹)/(1 − |a| z⁻¹).

    Parameters
    ----------
    b0, b1 : float
        Numerator coefficients of h.
    a : float
        Pole of h.

    Returns
    -------
    tuple of list of float
        (b, a), as ``scipy.signal.lfilter`` takes them.
    """
    return [abs(b0), abs(a * b0 + b1) - abs(a) * abs(b0)], [1.0, -abs(a)]


class _WorstCase:
    """Σ |h_m| X_{k−m} of F_p (``part="p"``) or F_u (``"u"``), per axis, for X (N, n) ≥ 0,
    chunk after chunk of samples: each axis's filter state is carried to the next chunk, so
    the rows equal those of one pass over the whole record (every axis in one compiled pass,
    :mod:`workbench.detection.first_order_kernel`)."""

    def __init__(self, observer: MomentumObserver, part: str, n: int):
        c = observer.coefficients(n)
        filters = [
            absolute_filter(*((c.g[j], -c.g[j]) if part == "p" else (c.c0[j], c.c1[j])), c.a[j])
            for j in range(n)
        ]
        numerators, denominators = zip(*filters, strict=True)
        self.b0, self.b1 = np.array(numerators).T
        self.a1 = np.array([denominator[1] for denominator in denominators])
        self.state = np.zeros(n)

    def __call__(self, bound: np.ndarray) -> np.ndarray:
        return first_order_filters(self.b0, self.b1, self.a1, bound, self.state)


@functools.lru_cache(maxsize=64)  # a study asks for it in every run of each filter
def velocity_lag(scheme: DiscreteFilter, *, samples: int = 400) -> float:
    """τ_g: the steady velocity error of the scheme on a unit velocity ramp (q = t²/2).

    Parameters
    ----------
    scheme : filters.DiscreteFilter
        The velocity filter.
    samples : int
        Length of the ramp (samples), long enough for the filter to settle.

    Returns
    -------
    float
        τ_g (s).
    """
    t = np.arange(samples) * scheme.ts
    estimate = velocity_from_position(scheme, 0.5 * t**2)
    return float(t[-1] - estimate[-1])


def observer_phi(
    model: DynamicModel, observer: MomentumObserver, states: VelocityStates
) -> np.ndarray:
    """The observer regressor Φ_O along the states (see :mod:`workbench.detection.momentum`).

    The chunks of :func:`observer_phi_chunks`, joined.

    Parameters
    ----------
    model : identification.DynamicModel
        Rigid or elastic model.
    observer : MomentumObserver
        Gain and discrete form.
    states : VelocityStates
        q, q̇ (θ̇) where Y_p and Y_u are evaluated.

    Returns
    -------
    numpy.ndarray
        (N, n, n_b) Φ_O, with δr^p = Φ_O δχ.
    """
    return np.concatenate([phi for _, phi, _ in observer_phi_chunks(model, observer, states)])


def observer_phi_chunks(
    model: DynamicModel,
    observer: MomentumObserver,
    states: VelocityStates,
    params=None,
    columns=None,
):
    """Φ_O along the states chunk by chunk, with the momentum terms of each chunk.

    Each chunk of :func:`workbench.detection.envelopes.sample_chunks` is evaluated from one
    sample before it (the recursion's last row carried over), so the rows equal those of
    one pass over the whole record; only a chunk's Y_p, Y_u and Φ_O are held. Without
    a C compiler, one chunk: the whole record.

    Parameters
    ----------
    model : identification.DynamicModel
        Rigid or elastic model.
    observer : MomentumObserver
        Gain and discrete form.
    states : VelocityStates
        q, q̇ (θ̇) where Y_p and Y_u are evaluated.
    params : numpy.ndarray, optional
        χ* of the Jacobians (default the model's).
    columns : array_like of int, optional
        Base columns of Φ_O (default all).

    Yields
    ------
    window : slice
        The chunk's samples.
    phi : numpy.ndarray
        (m, n, len(columns)) Φ_O on the window.
    terms : identification.momentum.MomentumTerms
        ``momentum_model(model).nonzero_terms(...)`` on the window.
    """
    arrays = (states.q, states.qd, states.thetad)
    count = len(states.q)
    chunks = sample_chunks(count) if observer_regressor.available() else [slice(0, count)]
    whole = kept_whole(chunks)  # a record's terms serve every gain; a long record's chunks not
    last = None
    for chunk in chunks:
        start = max(chunk.start - 1, 0)  # the previous chunk's last sample, again
        window = slice(start, chunk.stop)
        inputs = [None if a is None else a[window] for a in arrays]
        terms = momentum_model(model).nonzero_terms(*inputs, params, keep=whole)
        phi = observer.filter_terms(terms, columns, initial=last)
        last = phi[-1]
        drop = chunk.start - start
        yield chunk, phi[drop:], terms.window(slice(drop, None))


def _uncertain_columns(model, uncertainty) -> np.ndarray:
    """Columns that can contribute to σ_p: uncertain, not Coulomb, and not structurally zero
    in Y_p or Y_u (the others are left out of Φ_O only to save time; σ_p is unchanged)."""
    used = np.zeros(model.n_b, dtype=bool)
    used[momentum_model(model).regressor_columns] = True
    uncertain = np.any(uncertainty.covariance != 0.0, axis=0)
    used[coulomb_indices(model.base_names)] = False
    return np.flatnonzero(used & uncertain)


def _input_jacobian(model, momentum_jacobian, position_jacobian, params) -> np.ndarray:
    """∂β/∂v = [Jᵀ − F_v (, −F_vm)] (N, n, n_v), Coulomb aside (identification.momentum), from
    ∂p/∂v (for its shape) and J = ∂p/∂q."""
    eye = np.eye(model.n)
    plain = without_coulomb(params, model.base_names)
    viscous = [np.diag(model.friction(eye, plain, shared=True))]
    if model.elastic:
        viscous.append(np.diag(model.motor_friction(eye, plain, shared=True)))
    jacobian = np.zeros_like(momentum_jacobian)
    jacobian[:, :, : model.n] = np.swapaxes(position_jacobian, 1, 2)
    return jacobian - np.hstack([np.diag(v) for v in viscous])[None]


def _coulomb_levels(model, params) -> np.ndarray:
    """|F̂_s| per joint (and per motor, stacked, for elastic models): (n_v,)."""
    eye = np.eye(model.n)
    plain = without_coulomb(params, model.base_names)
    friction = model.friction(eye, params, shared=True) - model.friction(eye, plain, shared=True)
    levels = [np.diag(friction)]
    if model.elastic:
        motor = model.motor_friction(eye, params, shared=True)
        levels.append(np.diag(motor - model.motor_friction(eye, plain, shared=True)))
    return np.abs(np.concatenate(levels))


def _coulomb_std(model, uncertainty) -> np.ndarray:
    names = model.base_names
    std = np.zeros(2 * model.n if model.elastic else model.n)
    for index in coulomb_indices(names):
        joint = int("".join(ch for ch in names[index] if ch.isdigit())) - 1
        offset = model.n if names[index].startswith("Fsm") else 0
        std[offset + joint] = np.sqrt(uncertainty.covariance[index, index])
    return std


def observer_envelopes(
    model: DynamicModel,
    states: VelocityStates,
    uncertainty: ParameterUncertainty,
    scheme: DiscreteFilter,
    observer: MomentumObserver,
    *,
    timepts: np.ndarray,
    v_max: np.ndarray,
    a_max: np.ndarray,
    kappa: float | np.ndarray,
    k: float = 3.0,
    motor_bounds: tuple[np.ndarray, np.ndarray] | None = None,
    kappa_motor: float | np.ndarray | None = None,
) -> Envelopes:
    """Parametric, differentiation and Coulomb envelopes of the observer residual.

    Parameters
    ----------
    model : identification.DynamicModel
        Rigid or elastic model.
    states : VelocityStates
        q*, q̇* (θ̇*) where Φ_O, M̂ and J are evaluated.
    uncertainty : ParameterUncertainty
        χ* and Σ_χ*.
    scheme : filters.DiscreteFilter
        The velocity filter (its A_d and σ_d enter; A_dd, σ_dd do not).
    observer : MomentumObserver
        Gain and discrete form.
    timepts : numpy.ndarray
        (N,) time (s).
    v_max, a_max : numpy.ndarray
        (n,) joint velocity and acceleration bounds of the trajectory.
    kappa : float or numpy.ndarray
        Joint encoder resolution κ (rad); noise variance κ²/12.
    k : float
        Coverage factor (3 in the paper).
    motor_bounds : tuple, optional
        (v_max, a_max) of the motor side (elastic models; default the joint bounds).
    kappa_motor : float or numpy.ndarray, optional
        Motor encoder resolution (elastic; default ``kappa``).

    Returns
    -------
    Envelopes
        ±kσ_p, the differentiation worst case and the Coulomb bound of δr (N·m).
    """
    bounds = derivative_bounds(
        scheme, v_max=v_max, a_max=a_max, noise_variance=quantization_variance(kappa), k=k
    )
    velocity_bound = bounds.total_d
    zone_states = [states.qd]
    if model.elastic:
        motor_v, motor_a = motor_bounds or (v_max, a_max)
        motor = derivative_bounds(
            scheme,
            v_max=motor_v,
            a_max=motor_a,
            noise_variance=quantization_variance(kappa if kappa_motor is None else kappa_motor),
            k=k,
        )
        velocity_bound = np.concatenate([velocity_bound, motor.total_d])
        zone_states.append(states.thetad)
    star = uncertainty.estimate
    keep = _uncertain_columns(model, uncertainty)
    covariance = uncertainty.covariance[np.ix_(keep, keep)]
    memory = filter_memory(scheme)
    zone = reversal_zone(np.hstack(zone_states), velocity_bound, memory)
    coulomb_constants = _CoulombConstants.of(model, uncertainty, velocity_lag(scheme), k)
    worst_p, worst_u, coulomb_p, coulomb_u = (
        _WorstCase(observer, part, model.n) for part in ("p", "u", "p", "u")
    )
    # What enters the gain's filters is the same for every gain: kept beside the terms of a
    # whole record, for its next observer (its states, χ*, bounds and constants as the key).
    key = [
        *(array for array in (states.q, states.qd, states.thetad) if array is not None),
        star, velocity_bound, [memory, k], *coulomb_constants.arrays(),
    ]  # fmt: skip
    sigma_p, differentiation, coulomb = (np.empty(states.q.shape) for _ in range(3))
    for window, phi, terms in observer_phi_chunks(model, observer, states, star, keep):
        sigma_p[window] = parametric_sigma(phi, covariance)

        def gain_free(_, terms=terms, window=window) -> list[np.ndarray]:
            return _gain_free_bounds(
                model, terms, star, velocity_bound, zone[window], coulomb_constants
            )

        whole = window == slice(0, len(states.q))
        momentum, inputs, coulomb_input, coulomb_momentum = (
            momentum_model(model).derived("observer_bounds", key, gain_free)
            if whole
            else gain_free(key)
        )
        differentiation[window] = worst_p(momentum) + worst_u(inputs)
        coulomb[window] = coulomb_u(coulomb_input) + coulomb_p(coulomb_momentum)
    return Envelopes(
        timepts=np.asarray(timepts),
        k=k,
        sigma_p=sigma_p,
        parametric=k * sigma_p,
        differentiation=differentiation,
        coulomb=coulomb,
        derivative_bounds=bounds,
    )


@dataclass(frozen=True)
class _CoulombConstants:
    """The Coulomb envelope's constants (module docstring): |F̂_s| (n_v,), kσ_Fs (n_v,) and the
    velocity error's numerator 2|F̂_s| τ_g (n,)."""

    levels: np.ndarray
    std: np.ndarray
    jump: np.ndarray

    @classmethod
    def of(
        cls, model: DynamicModel, uncertainty: ParameterUncertainty, lag: float, k: float
    ) -> _CoulombConstants:
        levels = _coulomb_levels(model, uncertainty.estimate)
        return cls(levels, k * _coulomb_std(model, uncertainty), 2.0 * levels[: model.n] * lag)

    def arrays(self) -> tuple[np.ndarray, ...]:
        return self.levels, self.std, self.jump


def _gain_free_bounds(
    model: DynamicModel,
    terms: MomentumTerms,
    star: np.ndarray,
    velocity_bound: np.ndarray,
    zone: np.ndarray,
    coulomb: _CoulombConstants,
) -> list[np.ndarray]:
    """A chunk's bounds before the observer's filters, the same for every gain (module
    docstring), each (m, n): |∂p/∂v| b and |∂β/∂v| b of the differentiation envelope; the
    Coulomb envelope's input bound kσ_Fs + 2|F̂_s| z (joint and motor summed) and its
    momentum bound |∂p/∂v| δq̇ with δq̇_j = 2|F̂_s| τ_g z_j / M̂_jj (zero on the motor side)."""
    n = model.n
    momentum_jacobian = np.abs(terms.momentum_jacobian)
    input_jacobian = np.abs(
        _input_jacobian(model, terms.momentum_jacobian, terms.position_jacobian, star)
    )
    input_bound = coulomb.std + 2.0 * coulomb.levels * zone
    joint_input = input_bound[:, :n] + (input_bound[:, n:] if model.elastic else 0.0)
    diagonal = np.diagonal(momentum_jacobian[:, :, :n], axis1=1, axis2=2)
    velocity = np.zeros_like(input_bound)
    velocity[:, :n] = coulomb.jump * zone[:, :n] / np.maximum(diagonal, 1e-12)
    return [
        momentum_jacobian @ velocity_bound,
        input_jacobian @ velocity_bound,
        joint_input,
        np.einsum("kij,kj->ki", momentum_jacobian, velocity),
    ]
