"""Exciting trajectories for identification: Fourier series (Swevers et al. 1997), fitted to the
joint limits and optimized with CasADi/IPOPT for the conditioning of the observation matrix.

Each joint follows q_j(t) = q0_j + Σ_l [a_jl sin(l ω_f t) − b_jl cos(l ω_f t)]/(l ω_f), so that
q̇_j = Σ_l a_jl cos(l ω_f t) + b_jl sin(l ω_f t): periodic, smooth, and linear in the
coefficients c = (q0, a, b), which makes position, velocity and acceleration limits at sample
times linear constraints. The criterion is nonlinear in c through the base regressor.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Literal

import casadi as ca
import numpy as np

from filters.errors import ConfigError
from identification.samples import TrajectorySamples

Criterion = Literal["condition", "d-optimality"]

DEFAULT_ACCELERATION_LIMIT = 10.0
"""rad/s², per joint, when no acceleration limits are given (robot files carry none)."""


@dataclass(frozen=True)
class FourierTrajectory:
    """A periodic Fourier-series joint trajectory.

    Attributes
    ----------
    base_frequency : float
        ω_f / 2π (Hz); the period is 1/base_frequency.
    offsets : numpy.ndarray
        (n,) q0 (rad).
    sine, cosine : numpy.ndarray
        (n, L) coefficients a_jl, b_jl (rad/s).
    """

    base_frequency: float
    offsets: np.ndarray
    sine: np.ndarray
    cosine: np.ndarray

    @property
    def harmonics(self) -> int:
        """Number of harmonics L."""
        return self.sine.shape[1]

    @property
    def period(self) -> float:
        """Period 1/f (s)."""
        return 1.0 / self.base_frequency

    def basis(self, timepts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per-harmonic basis (K, L) of q, q̇, q̈ for the sine and the cosine coefficients.

        Returns ``(position, velocity, acceleration)``, each of shape (2, K, L): index 0 the
        weights of a_jl, index 1 those of b_jl.
        """
        omega = 2.0 * np.pi * self.base_frequency * np.arange(1, self.harmonics + 1)
        phase = np.outer(np.asarray(timepts, dtype=float), omega)
        sin, cos = np.sin(phase), np.cos(phase)
        position = np.stack([sin / omega, -cos / omega])
        velocity = np.stack([cos, sin])
        acceleration = np.stack([-sin * omega, cos * omega])
        return position, velocity, acceleration

    def evaluate(self, timepts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, q̇, q̈) at the times ``timepts`` (s), each (K, n)."""
        position, velocity, acceleration = self.basis(timepts)

        def combine(basis):
            return basis[0] @ self.sine.T + basis[1] @ self.cosine.T

        return self.offsets + combine(position), combine(velocity), combine(acceleration)

    def sample(self, timepts: np.ndarray) -> TrajectorySamples:
        """The trajectory on ``timepts`` as a record (the closed loop's trajectory interface)."""
        timepts = np.asarray(timepts, dtype=float)
        return TrajectorySamples(timepts, *self.evaluate(timepts))

    def coefficients(self) -> np.ndarray:
        """The flat vector c = (q0, a, b)."""
        return np.concatenate([self.offsets, self.sine.ravel(), self.cosine.ravel()])

    def with_coefficients(self, vector: np.ndarray) -> FourierTrajectory:
        """The same trajectory shape with coefficients c = (q0, a, b)."""
        n, count = self.offsets.size, self.sine.size
        return replace(
            self,
            offsets=vector[:n].copy(),
            sine=vector[n : n + count].reshape(self.sine.shape).copy(),
            cosine=vector[n + count :].reshape(self.cosine.shape).copy(),
        )


@dataclass(frozen=True)
class JointLimits:
    """Limits an exciting trajectory must respect, per joint (rad, rad/s, rad/s²)."""

    q_min: np.ndarray
    q_max: np.ndarray
    qd_max: np.ndarray
    qdd_max: np.ndarray

    @classmethod
    def from_robot(cls, robot, *, qdd_max=DEFAULT_ACCELERATION_LIMIT, margin: float = 0.9):
        """The robot's position and velocity limits shrunk by ``margin``; an infinite velocity
        limit becomes 2 rad/s (a documented default for files without one)."""
        qd_max = np.where(np.isfinite(robot.qd_max), robot.qd_max, 2.0)
        centre = robot.q_limits.mean(axis=1)
        half = 0.5 * np.diff(robot.q_limits, axis=1)[:, 0] * margin
        return cls(
            q_min=centre - half,
            q_max=centre + half,
            qd_max=margin * qd_max,
            qdd_max=margin * np.broadcast_to(np.asarray(qdd_max, dtype=float), centre.shape),
        )


def random_fourier_trajectory(
    n: int, *, harmonics: int = 5, base_frequency: float = 0.1, limits: JointLimits, seed: int
) -> FourierTrajectory:
    """A seeded random Fourier trajectory, centred in the position ranges and fitted to limits."""
    rng = np.random.default_rng(seed)
    trajectory = FourierTrajectory(
        base_frequency=base_frequency,
        offsets=0.5 * (limits.q_min + limits.q_max),
        sine=rng.uniform(-1.0, 1.0, size=(n, harmonics)),
        cosine=rng.uniform(-1.0, 1.0, size=(n, harmonics)),
    )
    return fit_to_limits(trajectory, limits)


def _sample_times(trajectory: FourierTrajectory, count: int) -> np.ndarray:
    return np.arange(count) * trajectory.period / count


def fit_to_limits(
    trajectory: FourierTrajectory, limits: JointLimits, *, samples: int = 400
) -> FourierTrajectory:
    """Shift each joint to the centre of its range and scale its coefficients so that position,
    velocity and acceleration stay within the limits (checked on ``samples`` points a period)."""
    q, qd, qdd = trajectory.evaluate(_sample_times(trajectory, samples))
    centre = 0.5 * (limits.q_min + limits.q_max)
    swing = np.max(np.abs(q - trajectory.offsets), axis=0)
    ratios = np.stack(
        [
            swing / (0.5 * (limits.q_max - limits.q_min)),
            np.max(np.abs(qd), axis=0) / limits.qd_max,
            np.max(np.abs(qdd), axis=0) / limits.qdd_max,
        ]
    )
    scale = 1.0 / np.maximum(np.max(ratios, axis=0), 1e-12)
    return replace(
        trajectory,
        offsets=centre,
        sine=trajectory.sine * scale[:, None],
        cosine=trajectory.cosine * scale[:, None],
    )


def shrink_to_limits(
    trajectory: FourierTrajectory, limits: JointLimits, *, samples: int = 4000
) -> FourierTrajectory:
    """Scale each joint's coefficients about its offset, by the largest factor ≤ 1 that keeps
    position, velocity and acceleration within the limits on ``samples`` points of a period.

    The optimization enforces the limits at its sample points only; this closes the gaps between
    them. Scaling keeps q̇(0) = q̈(0) = 0.
    """
    q, qd, qdd = trajectory.evaluate(_sample_times(trajectory, samples))
    swing = q - trajectory.offsets
    with np.errstate(divide="ignore", invalid="ignore"):
        room = np.where(
            swing > 0, limits.q_max - trajectory.offsets, limits.q_min - trajectory.offsets
        )
        ratios = np.where(swing != 0, room / swing, np.inf)
    scale = np.minimum.reduce(
        [
            np.ones(q.shape[1]),
            np.min(ratios, axis=0),
            limits.qd_max / np.max(np.abs(qd), axis=0),
            limits.qdd_max / np.max(np.abs(qdd), axis=0),
        ]
    )
    return replace(
        trajectory,
        sine=trajectory.sine * scale[:, None],
        cosine=trajectory.cosine * scale[:, None],
    )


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

    Attributes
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
    """cond of the base observation matrix (columns scaled to unit norm) along one period."""
    q, qd, qdd = trajectory.evaluate(_sample_times(trajectory, samples))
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
    """
    if samples * model.n <= model.n_b:
        raise ConfigError(f"samples = {samples}: need more than {model.n_b / model.n:.0f}")
    limits = limits or JointLimits.from_robot(model.robot)
    start = random_fourier_trajectory(
        model.n, harmonics=harmonics, base_frequency=base_frequency, limits=limits, seed=seed
    )
    timepts = _sample_times(start, samples)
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
