"""Exciting trajectories for identification, optimized with CasADi/IPOPT for the conditioning of
the observation matrix.

The trajectories are Fourier series (:mod:`identification.fourier`, Swevers et al. 1997), linear
in their coefficients c = (q0, a, b), so that position, velocity and acceleration limits at
sample times are linear constraints. The criterion is nonlinear in c through the base
regressor (5).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import casadi as ca
import numpy as np

from filters.errors import ConfigError
from identification.fourier import (
    FourierTrajectory,
    JointLimits,
    random_fourier_trajectory,
    shrink_to_limits,
)

Criterion = Literal["condition", "d-optimality"]


def _criterion_and_gradient(matrix: np.ndarray, criterion: Criterion):
    """Criterion of the column-normalized W and its gradient with respect to W."""
    norms = np.linalg.norm(matrix, axis=0)
    scaled = matrix / norms
    u, sigma, vt = np.linalg.svd(scaled, full_matrices=False)
    if criterion == "condition":
        value = np.log(sigma[0] / sigma[-1])
        gradient_scaled = (
            np.outer(u[:, 0], vt[0]) / sigma[0] - np.outer(u[:, -1], vt[-1]) / sigma[-1]
        )
    else:
        value = -2.0 * np.sum(np.log(sigma))
        gradient_scaled = -2.0 * (u / sigma) @ vt
    # Through the normalization W_s = W D⁻¹, D = diag(‖w_i‖).
    projection = np.sum(gradient_scaled * matrix, axis=0) / norms**3
    return value, gradient_scaled / norms - matrix * projection


class _Criterion(ca.Callback):
    """f(c) for IPOPT, with its gradient as a second callback (CasADi's Callback protocol)."""

    def __init__(self, name, evaluate, size, opts=None):
        ca.Callback.__init__(self)
        self._evaluate, self._size = evaluate, size
        self.construct(name, opts or {})

    def get_n_in(self):
        return 1

    def get_n_out(self):
        return 1

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense(self._size, 1)

    def get_sparsity_out(self, i):
        return ca.Sparsity.dense(1, 1)

    def eval(self, arg):
        return [self._evaluate(np.asarray(arg[0]).ravel(), gradient=False)[0]]

    def has_jacobian(self):
        return True

    def get_jacobian(self, name, inames, onames, opts):
        self._gradient = _Gradient(name, self._evaluate, self._size, opts)
        return self._gradient


class _Gradient(ca.Callback):
    def __init__(self, name, evaluate, size, opts):
        ca.Callback.__init__(self)
        self._evaluate, self._size = evaluate, size
        self.construct(name, opts)

    def get_n_in(self):
        return 2

    def get_n_out(self):
        return 1

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense(self._size, 1) if i == 0 else ca.Sparsity.dense(1, 1)

    def get_sparsity_out(self, i):
        return ca.Sparsity.dense(1, self._size)

    def eval(self, arg):
        return [self._evaluate(np.asarray(arg[0]).ravel(), gradient=True)[1][None, :]]


@dataclass(frozen=True)
class ExcitationResult:
    """An optimized exciting trajectory and the criterion before and after.

    Parameters
    ----------
    trajectory, start : FourierTrajectory
        The optimized trajectory and the seeded start.
    criterion : str
        ``"condition"`` (cond of the column-normalized W) or ``"d-optimality"``.
    before, after : float
        Condition number of the column-normalized observation matrix at start and end.
    iterations : int
        Criterion gradient evaluations of IPOPT.
    status : str
        IPOPT's return status.
    """

    trajectory: FourierTrajectory
    start: FourierTrajectory
    criterion: str
    before: float
    after: float
    iterations: int
    status: str


def scaled_condition_number(model, trajectory: FourierTrajectory, *, samples: int = 100) -> float:
    """Return the condition number of the column-normalized base observation matrix.

    Parameters
    ----------
    model : identification.DynamicModel
        A rigid model; W stacks its base regressor (5).
    trajectory : FourierTrajectory
        The trajectory, sampled on one period.
    samples : int, optional
        Points of the period stacked into W.

    Returns
    -------
    float
        cond(W_s), W_s = W with its columns scaled to unit norm.
    """
    q, qd, qdd = trajectory.evaluate(trajectory.sample_times(samples))
    matrix = model.regressor(q, qd, qdd).reshape(-1, model.n_b)
    return float(np.linalg.cond(matrix / np.linalg.norm(matrix, axis=0)))


def optimize_excitation(
    model,
    *,
    harmonics: int = 5,
    base_frequency: float = 0.1,
    limits: JointLimits | None = None,
    criterion: Criterion = "condition",
    samples: int = 100,
    max_iterations: int = 60,
    seed: int = 0,
    progress: Callable[[int, int], None] | None = None,
) -> ExcitationResult:
    """Optimize a Fourier trajectory for identification with IPOPT (through CasADi).

    Minimizes log cond(W_s) (or −log det W_sᵀW_s), W_s the base observation matrix (5) at
    ``samples`` points of a period with unit-norm columns, subject to the joint limits at those
    points and to starting at rest (q̇(0) = 0, q̈(0) = 0), from a seeded random start.

    Parameters
    ----------
    model : identification.DynamicModel
        A rigid model (its base regressor defines the criterion).
    harmonics, base_frequency : int, float
        Shape of the Fourier series (L and ω_f/2π in Hz).
    limits : JointLimits, optional
        Default :meth:`JointLimits.from_robot`.
    criterion : {"condition", "d-optimality"}
        What to minimize.
    samples : int
        Points per period where W and the limits are evaluated.
    max_iterations : int
        IPOPT iteration limit.
    seed : int
        Seed of the random start.
    progress : callable, optional
        Called as ``progress(evaluations, max_iterations)`` after each gradient evaluation.

    Returns
    -------
    ExcitationResult
        The optimized trajectory (or the start, when the optimization ended worse), with the
        criterion before and after.

    Raises
    ------
    ConfigError
        If ``samples`` points give fewer rows than base parameters.
    """
    if samples * model.n <= model.n_b:
        raise ConfigError(f"samples = {samples}: need more than {model.n_b / model.n:.0f}")
    limits = limits or JointLimits.from_robot(model.robot)
    start = random_fourier_trajectory(
        model.n, harmonics=harmonics, base_frequency=base_frequency, limits=limits, seed=seed
    )
    timepts = start.sample_times(samples)
    position, velocity, acceleration = start.basis(timepts)
    maps = _state_maps(model.n, harmonics, position, velocity, acceleration)
    evaluations = [0]

    def evaluate(vector, *, gradient):
        states = [(m @ vector).reshape(samples, model.n) for m in maps]
        phi = model.regressor(*states)
        value, gradient_w = _criterion_and_gradient(phi.reshape(-1, model.n_b), criterion)
        if not gradient:
            return value, None
        by_state = model.regressor_vjp(*states, gradient_w.reshape(phi.shape))
        evaluations[0] += 1
        if progress is not None:
            progress(min(evaluations[0], max_iterations), max_iterations)
        return value, sum(
            m.T @ by_state[:, k * model.n : (k + 1) * model.n].ravel() for k, m in enumerate(maps)
        )

    size = start.coefficients().size
    objective = _Criterion("excitation_criterion", evaluate, size)
    x = ca.MX.sym("c", size)
    rest = _rest_constraints(model.n, harmonics, start)
    lower, upper = _limit_bounds(limits, samples)
    constraints = np.vstack([*maps, rest])
    bounds_low = np.concatenate([lower, np.zeros(rest.shape[0])])
    bounds_high = np.concatenate([upper, np.zeros(rest.shape[0])])
    solver = ca.nlpsol(
        "excitation",
        "ipopt",
        {"x": x, "f": objective(x), "g": ca.mtimes(ca.DM(constraints), x)},
        {
            "ipopt.hessian_approximation": "limited-memory",
            "ipopt.max_iter": max_iterations,
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "print_time": False,
            "ipopt.tol": 1e-6,
            "ipopt.acceptable_tol": 1e-4,
        },
    )
    initial = _at_rest(start, rest)
    solution = solver(x0=initial, lbg=bounds_low, ubg=bounds_high)
    optimized = shrink_to_limits(start.with_coefficients(np.asarray(solution["x"]).ravel()), limits)
    before = scaled_condition_number(model, start, samples=samples)
    after = scaled_condition_number(model, optimized, samples=samples)
    status = solver.stats()["return_status"]
    if after > before:  # a short run, then the shrink to the limits, can end worse than it began
        optimized, after, status = start, before, f"{status} (start kept: it was better)"
    return ExcitationResult(
        trajectory=optimized,
        start=start,
        criterion=criterion,
        before=before,
        after=after,
        iterations=evaluations[0],
        status=status,
    )


def _state_maps(n, harmonics, position, velocity, acceleration):
    """Matrices from c = (q0, a, b) to the stacked (K·n) q, q̇, q̈ at the sample times.

    Row k·n + j is joint j at sample k; column n + j·L + l is a_jl (then the same for b_jl).
    """
    count = position.shape[1]
    eye = np.eye(n)
    maps = []
    for index, basis in enumerate((position, velocity, acceleration)):
        offsets = np.tile(eye, (count, 1)) * (1.0 if index == 0 else 0.0)
        sine, cosine = (
            np.einsum("kl,ji->kjil", part, eye).reshape(count * n, n * harmonics) for part in basis
        )
        maps.append(np.hstack([offsets, sine, cosine]))
    return maps


def _rest_constraints(n, harmonics, trajectory):
    """Rows that give q̇(0) and q̈(0) from c (both must be zero to start at rest)."""
    maps = _state_maps(n, harmonics, *trajectory.basis(np.zeros(1)))
    return np.vstack(maps[1:])


def _at_rest(trajectory, rest):
    """Project the start coefficients onto q̇(0) = q̈(0) = 0 (least change)."""
    vector = trajectory.coefficients()
    correction = np.linalg.lstsq(rest, rest @ vector, rcond=None)[0]
    return vector - correction


def _limit_bounds(limits: JointLimits, samples: int):
    low = np.concatenate(
        [
            np.tile(limits.q_min, samples),
            np.tile(-limits.qd_max, samples),
            np.tile(-limits.qdd_max, samples),
        ]
    )
    high = np.concatenate(
        [
            np.tile(limits.q_max, samples),
            np.tile(limits.qd_max, samples),
            np.tile(limits.qdd_max, samples),
        ]
    )
    return low, high
