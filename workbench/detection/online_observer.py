"""The momentum observer in causal form: the observer's integrator and every first-order filter of
its envelopes kept between chunks (:mod:`workbench.detection.momentum_envelopes`).

Per chunk: q̇* (and θ̇*) from the velocity filter's taps; p̂, β̂ at the estimated states; the
residual r_k = a r_{k−1} + g Δp̂_k − c0 u_k − c1 u_{k−1} with the previous sample's p̂, β̂, τ_m
kept; the observer regressor Φ_O through the same recursion (so σ_p² = row sums of (Φ_O L)²,
L a factor of Σ_χ* on the uncertain columns); the worst cases of F_p, F_u
(:func:`workbench.detection.momentum_envelopes.absolute_filter`) with their one state per axis.
"""

from __future__ import annotations

import numpy as np

from filters import derivative_bounds, quantization_variance
from workbench.detection.bounds import MotionBounds
from workbench.detection.envelopes import filter_memory
from workbench.detection.momentum import momentum_model
from workbench.detection.momentum_envelopes import (
    _coulomb_levels,
    _coulomb_std,
    _input_jacobian,
    _uncertain_columns,
    absolute_filter,
    velocity_lag,
)
from workbench.detection.observer import MomentumObserver
from workbench.detection.online import (
    DerivativeStream,
    ReversalZone,
    StreamOutput,
    factor_rows,
    lfilter_chunk,
    sigma_from_factor,
)


class FirstOrderStream:
    """Per axis, (b0 + b1 z⁻¹)/(1 − a z⁻¹) chunk by chunk from rest (as ``lfilter`` without zi).

    Parameters
    ----------
    numerators : list of list of float
        Per axis [b0, b1] (or [b0] for the observer's own recursion).
    poles : numpy.ndarray
        (n,) a per axis.
    """

    def __init__(self, numerators, poles):
        self.filters = [(np.asarray(b, float), np.array([1.0, -p])) for b, p in zip(
            numerators, poles, strict=True
        )]  # fmt: skip
        self.reset()

    def reset(self) -> None:
        """Back to rest."""
        self._states = [np.zeros(1) for _ in self.filters]

    def run(self, x: np.ndarray) -> np.ndarray:
        """Filter a chunk, axis j of ``x`` (its second axis) by filter j.

        Parameters
        ----------
        x : numpy.ndarray
            (N, n) or (N, n, m) input.

        Returns
        -------
        numpy.ndarray
            The output, shaped as ``x``.
        """
        out = np.empty_like(x)
        for j, (b, a) in enumerate(self.filters):
            column = x[:, j]
            state = self._states[j]
            if state.shape[1:] != column.shape[1:]:
                state = np.zeros((1, *column.shape[1:]))
            out[:, j], self._states[j] = lfilter_chunk(b, a, column, state)
        return out


def _absolute_stream(filters) -> FirstOrderStream:
    """The per-axis filters of |h| (:func:`absolute_filter` results) as one stream."""
    return FirstOrderStream([b for b, _ in filters], [-a[1] for _, a in filters])


class ObserverStream:
    """The momentum observer's residual and threshold, sample k from the samples ≤ k.

    Parameters
    ----------
    model : identification.DynamicModel
        Rigid or elastic model.
    uncertainty : ParameterUncertainty
        χ* and Σ_χ*.
    scheme : filters.DiscreteFilter
        The velocity filter of both encoders.
    observer : MomentumObserver
        Gain, sampling time and discrete form.
    bounds : MotionBounds
        v_max, a_max of the joints (and of the motors, elastic).
    kappa : float
        Encoder resolution κ (rad).
    k : float
        Coverage factor.
    """

    def __init__(self, model, uncertainty, scheme, observer: MomentumObserver, *,
                 bounds: MotionBounds, kappa: float, k: float):  # fmt: skip
        self.model, self.uncertainty, self.observer, self.k = model, uncertainty, observer, k
        self.momentum = momentum_model(model)
        noise = quantization_variance(kappa)
        sides = [bounds.joint] + ([bounds.motor or bounds.joint] if model.elastic else [])
        self.side_bounds = [
            derivative_bounds(scheme, v_max=v, a_max=a, noise_variance=noise, k=k) for v, a in sides
        ]
        self.velocity_bound = np.concatenate([b.total_d for b in self.side_bounds])
        self.coulomb_levels = _coulomb_levels(model, uncertainty.estimate)
        self.coulomb_std = _coulomb_std(model, uncertainty)
        self.columns = _uncertain_columns(model, uncertainty)
        self.factor = factor_rows(model, uncertainty.covariance, self.columns)
        self.coefficients = c = observer.coefficients(model.n)
        self.filters = [DerivativeStream(scheme, accelerations=False) for _ in sides]
        self.memory = filter_memory(scheme)
        self.zone = ReversalZone(self.velocity_bound, self.memory)
        self.lag = velocity_lag(scheme)
        absolute_p = [absolute_filter(g, -g, a) for g, a in zip(c.g, c.a, strict=True)]
        absolute_u = [absolute_filter(*b, a) for *b, a in zip(c.c0, c.c1, c.a, strict=True)]
        self._worst_p = [_absolute_stream(absolute_p) for _ in range(2)]
        self._worst_u = [_absolute_stream(absolute_u) for _ in range(2)]
        self._recursion = FirstOrderStream([[1.0]] * model.n, c.a)
        self._regressor = FirstOrderStream([[1.0]] * model.n, c.a)
        self.reset()

    def reset(self) -> None:
        """Back to the state before the first sample: filters at rest, r_0 = 0."""
        for item in (*self.filters, self.zone, *self._worst_p, *self._worst_u,
                     self._recursion, self._regressor):  # fmt: skip
            item.reset()
        self._previous: tuple[np.ndarray, ...] | None = None

    def _drive(self, p, beta, tau_m, previous) -> np.ndarray:
        """g Δp_k − c0 u_k − c1 u_{k−1} on the chunk, in the order of
        :meth:`MomentumObserver.drive`, from the previous chunk's last sample (none at k = 0)."""
        c = self.coefficients
        shape = (1, -1) + (1,) * (p.ndim - 2)
        g, c0, c1 = (v.reshape(shape) for v in (c.g, c.c0, c.c1))
        if previous is None:
            p_prev, beta_prev = p[:-1], beta[:-1]
            tau_prev = None if tau_m is None else tau_m[:-1]
            p, beta, tau_m, head = p[1:], beta[1:], None if tau_m is None else tau_m[1:], True
        else:
            p_prev = np.concatenate([previous[0][None], p[:-1]])
            beta_prev = np.concatenate([previous[1][None], beta[:-1]])
            tau_prev = None if tau_m is None else np.concatenate([previous[2][None], tau_m[:-1]])
            head = False
        body = (p - p_prev) * g
        body -= beta * c0
        body -= beta_prev * c1
        if tau_m is not None:
            if self.observer.torque_hold == "zoh":
                body -= (c0 + c1) * tau_prev
            else:
                body -= c0 * tau_m + c1 * tau_prev
        return np.concatenate([np.zeros((1, *body.shape[1:])), body]) if head else body

    def run(self, q_meas, tau_m, theta_meas=None) -> StreamOutput:
        """The observer's residual and its threshold on the next chunk of samples.

        Parameters
        ----------
        q_meas : numpy.ndarray
            (N, n) joint encoders (rad).
        tau_m : numpy.ndarray
            (N, n) motor torques (N·m).
        theta_meas : numpy.ndarray, optional
            (N, n) motor encoders (rad), elastic models.

        Returns
        -------
        StreamOutput
        """
        model, chi_star, n = self.model, self.uncertainty.estimate, self.model.n
        qd, _ = self.filters[0].run(q_meas)
        thetad = self.filters[1].run(theta_meas)[0] if model.elastic else None
        # A block's terms are never asked for again: not looked for nor kept.
        p, beta = self.momentum.values(q_meas, qd, thetad, chi_star, keep=False)
        terms = self.momentum.nonzero_terms(q_meas, qd, thetad, chi_star, keep=False)
        y_p, y_u = terms.regressors(self.columns)
        momentum_jacobian = terms.momentum_jacobian
        previous = self._previous
        tau_m = np.asarray(tau_m, dtype=float)
        residual = self._recursion.run(self._drive(p, beta, tau_m, previous and previous[:3]))
        phi = self._regressor.run(self._drive(y_p, y_u, None, previous and previous[3:]))
        self._previous = (p[-1], beta[-1], tau_m[-1], y_p[-1], y_u[-1])
        sigma_p = sigma_from_factor(phi, self.factor)
        bound = self.velocity_bound
        input_jacobian = _input_jacobian(
            model, momentum_jacobian, terms.position_jacobian, chi_star
        )
        differentiation = self._worst_p[0].run(np.abs(momentum_jacobian) @ bound) + self._worst_u[
            0
        ].run(np.abs(input_jacobian) @ bound)
        velocities = np.hstack([qd] + ([thetad] if model.elastic else []))
        zone = self.zone.run(velocities)
        levels = self.coulomb_levels
        input_bound = self.k * self.coulomb_std + 2.0 * levels * zone
        joint_input = input_bound[:, :n] + (input_bound[:, n:] if model.elastic else 0.0)
        diagonal = np.abs(np.diagonal(momentum_jacobian[:, :, :n], axis1=1, axis2=2))
        jump = np.zeros_like(input_bound)
        jump[:, :n] = 2.0 * levels[:n] * self.lag * zone[:, :n] / np.maximum(diagonal, 1e-12)
        momentum_bound = np.einsum("kij,kj->ki", np.abs(momentum_jacobian), jump)
        coulomb = self._worst_u[1].run(joint_input) + self._worst_p[1].run(momentum_bound)
        threshold = self.k * sigma_p + differentiation + coulomb
        return StreamOutput(residual, threshold, sigma_p, differentiation, coulomb)
