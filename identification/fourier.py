"""Fourier-series exciting trajectories (Swevers et al. 1997) and their fit to joint limits.

Each joint follows q_j(t) = q0_j + Σ_l [a_jl sin(l ω_f t) − b_jl cos(l ω_f t)]/(l ω_f), so that
q̇_j = Σ_l a_jl cos(l ω_f t) + b_jl sin(l ω_f t): periodic, smooth, and linear in the
coefficients c = (q0, a, b), which makes position, velocity and acceleration limits at sample
times linear constraints. :mod:`identification.excitation` optimizes c for identification.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from identification.samples import TrajectorySamples

DEFAULT_ACCELERATION_LIMIT = 10.0
"""rad/s², per joint, when no acceleration limits are given (robot files carry none)."""


@dataclass(frozen=True)
class FourierTrajectory:
    """A periodic Fourier-series joint trajectory (see the module docstring for the series).

    Parameters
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

        Parameters
        ----------
        timepts : numpy.ndarray
            (K,) times (s).

        Returns
        -------
        position, velocity, acceleration : numpy.ndarray
            Each of shape (2, K, L): index 0 the weights of a_jl, index 1 those of b_jl, in s,
            1 and 1/s (rad, rad/s, rad/s² per rad/s of coefficient).
        """
        omega = 2.0 * np.pi * self.base_frequency * np.arange(1, self.harmonics + 1)
        phase = np.outer(np.asarray(timepts, dtype=float), omega)
        sin, cos = np.sin(phase), np.cos(phase)
        position = np.stack([sin / omega, -cos / omega])
        velocity = np.stack([cos, sin])
        acceleration = np.stack([-sin * omega, cos * omega])
        return position, velocity, acceleration

    def evaluate(self, timepts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return (q, q̇, q̈) at the times ``timepts``.

        Parameters
        ----------
        timepts : numpy.ndarray
            (K,) times (s).

        Returns
        -------
        q, qd, qdd : numpy.ndarray
            Each (K, n): positions (rad), velocities (rad/s), accelerations (rad/s²).
        """
        position, velocity, acceleration = self.basis(timepts)

        def combine(basis):
            return basis[0] @ self.sine.T + basis[1] @ self.cosine.T

        return self.offsets + combine(position), combine(velocity), combine(acceleration)

    def sample(self, timepts: np.ndarray) -> TrajectorySamples:
        """The trajectory on ``timepts`` as a record (the closed loop's trajectory interface).

        Parameters
        ----------
        timepts : numpy.ndarray
            (K,) times (s).

        Returns
        -------
        TrajectorySamples
            The times with q, q̇, q̈ at them.
        """
        timepts = np.asarray(timepts, dtype=float)
        return TrajectorySamples(timepts, *self.evaluate(timepts))

    def sample_times(self, count: int) -> np.ndarray:
        """Return ``count`` equally spaced times over one period, from 0.

        Parameters
        ----------
        count : int
            Number of times.

        Returns
        -------
        numpy.ndarray
            (count,) times k·period/count (s).
        """
        return np.arange(count) * self.period / count

    def coefficients(self) -> np.ndarray:
        """Return the flat vector c = (q0, a, b).

        Returns
        -------
        numpy.ndarray
            (n + 2 n L,) offsets, then the sine and the cosine coefficients row by row.
        """
        return np.concatenate([self.offsets, self.sine.ravel(), self.cosine.ravel()])

    def with_coefficients(self, vector: np.ndarray) -> FourierTrajectory:
        """Return the same trajectory shape with coefficients c = (q0, a, b).

        Parameters
        ----------
        vector : numpy.ndarray
            (n + 2 n L,) coefficients, laid out as :meth:`coefficients` returns them.

        Returns
        -------
        FourierTrajectory
            The same base frequency and numbers of joints and harmonics.
        """
        n, count = self.offsets.size, self.sine.size
        return replace(
            self,
            offsets=vector[:n].copy(),
            sine=vector[n : n + count].reshape(self.sine.shape).copy(),
            cosine=vector[n + count :].reshape(self.cosine.shape).copy(),
        )


@dataclass(frozen=True)
class JointLimits:
    """Limits an exciting trajectory must respect, per joint.

    Parameters
    ----------
    q_min, q_max : numpy.ndarray
        (n,) position limits (rad).
    qd_max : numpy.ndarray
        (n,) velocity limits (rad/s).
    qdd_max : numpy.ndarray
        (n,) acceleration limits (rad/s²).
    """

    q_min: np.ndarray
    q_max: np.ndarray
    qd_max: np.ndarray
    qdd_max: np.ndarray

    @classmethod
    def from_robot(cls, robot, *, qdd_max=DEFAULT_ACCELERATION_LIMIT, margin: float = 0.9):
        """Return the robot's limits shrunk by ``margin``.

        The position ranges shrink about their centres; an infinite velocity limit becomes
        2 rad/s (a documented default for files without one).

        Parameters
        ----------
        robot : Robot
            The robot, for its position and velocity limits.
        qdd_max : float or array_like, optional
            Acceleration limits (rad/s²), scalar or per joint (robot files carry none); by
            default :data:`DEFAULT_ACCELERATION_LIMIT`.
        margin : float, optional
            Factor applied to every limit.

        Returns
        -------
        JointLimits
            The shrunk limits.
        """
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
    """A seeded random Fourier trajectory, centred in the position ranges and fitted to limits.

    Parameters
    ----------
    n : int
        Number of joints.
    harmonics : int, optional
        Number of harmonics L.
    base_frequency : float, optional
        ω_f/2π (Hz).
    limits : JointLimits
        The limits the trajectory is fitted to (:func:`fit_to_limits`).
    seed : int
        Seed of the coefficients, drawn uniformly in [−1, 1] rad/s before the fit.

    Returns
    -------
    FourierTrajectory
        The fitted trajectory.
    """
    rng = np.random.default_rng(seed)
    trajectory = FourierTrajectory(
        base_frequency=base_frequency,
        offsets=0.5 * (limits.q_min + limits.q_max),
        sine=rng.uniform(-1.0, 1.0, size=(n, harmonics)),
        cosine=rng.uniform(-1.0, 1.0, size=(n, harmonics)),
    )
    return fit_to_limits(trajectory, limits)


def fit_to_limits(
    trajectory: FourierTrajectory, limits: JointLimits, *, samples: int = 400
) -> FourierTrajectory:
    """Centre each joint in its range and scale its coefficients to reach the nearest limit.

    The scale makes the largest of position swing, velocity and acceleration (checked on
    ``samples`` points of a period) equal to its limit.

    Parameters
    ----------
    trajectory : FourierTrajectory
        The trajectory to fit.
    limits : JointLimits
        The limits.
    samples : int, optional
        Points per period where the limits are checked.

    Returns
    -------
    FourierTrajectory
        The same base frequency, with offsets at the centres of the ranges.
    """
    q, qd, qdd = trajectory.evaluate(trajectory.sample_times(samples))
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
    """Scale each joint's coefficients about its offset by the largest factor ≤ 1 within limits.

    The factor keeps position, velocity and acceleration within the limits on ``samples`` points
    of a period. The optimization enforces the limits at its sample points only; this closes
    the gaps between them. Scaling keeps q̇(0) = q̈(0) = 0.

    Parameters
    ----------
    trajectory : FourierTrajectory
        The trajectory to shrink.
    limits : JointLimits
        The limits.
    samples : int, optional
        Points per period where the limits are checked.

    Returns
    -------
    FourierTrajectory
        The same offsets, with coefficients scaled down where needed.
    """
    q, qd, qdd = trajectory.evaluate(trajectory.sample_times(samples))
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
