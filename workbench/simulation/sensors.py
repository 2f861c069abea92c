"""What surrounds the plant in the paper's simulation: encoders, torque noise, collisions.

- :class:`EncoderQuantization`: q_meas = κ·round(q/κ), the position noise of variance κ²/12 of
  the paper's Section IV (paper-notes: "position noise from an encoder of resolution κ").
- :class:`TorqueNoise`: white Gaussian torque added to the motor torque, seeded.
- :class:`ExternalTorque`: a collision, a constant joint torque on one axis over a time window,
  fed to the plant's ``tau_ext`` input (several may overlap; they add).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from filters.errors import ConfigError

DEFAULT_RESOLUTION = 2 * math.pi / (2**15 * 32)
"""κ = 2π/(2¹⁵·32) ≈ 5.99·10⁻⁶ rad: a 15-bit motor encoder behind the TX40's 32:1 gears, seen
from the joint side (paper-notes: puts the differentiation envelope of D1 on T1 at the order of
the parametric envelope of U1)."""


@dataclass(frozen=True)
class EncoderQuantization:
    """Encoders of resolution κ on the joint side (q) and the motor side (θ, after the reduction).

    Parameters
    ----------
    joint : float
        κ of the joint encoder (rad); 0 for an ideal sensor.
    motor : float
        κ of the motor encoder (rad); 0 for an ideal sensor.
    """

    joint: float = DEFAULT_RESOLUTION
    motor: float = DEFAULT_RESOLUTION

    def __post_init__(self):
        for name in ("joint", "motor"):
            if not getattr(self, name) >= 0:
                raise ConfigError(f"encoder resolution {name} = {getattr(self, name)}: must be ≥ 0")


def quantize(values: np.ndarray, resolution: float, out: np.ndarray | None = None) -> np.ndarray:
    """Quantize positions: κ·round(x/κ) (round half to even), or a copy of x when κ = 0.

    Parameters
    ----------
    values : numpy.ndarray
        Positions x (rad).
    resolution : float
        κ (rad).
    out : numpy.ndarray, optional
        Array of the shape of ``values`` that receives the result.

    Returns
    -------
    numpy.ndarray
        The quantized positions (``out`` when given).
    """
    if out is None:
        out = np.empty_like(values, dtype=float)
    if resolution == 0:
        out[...] = values
        return out
    np.divide(values, resolution, out=out)
    np.rint(out, out=out)
    out *= resolution
    return out


@dataclass(frozen=True)
class TorqueNoise:
    """White Gaussian noise added to the motor torque sent to the plant.

    Parameters
    ----------
    std : float or sequence of float
        Standard deviation per axis (N·m).
    seed : int
        Seed of ``numpy.random.default_rng``.
    """

    std: float | Sequence[float]
    seed: int = 0

    def draw(self, n_steps: int, n: int) -> np.ndarray:
        """Draw the noise samples, the same for the same seed.

        Parameters
        ----------
        n_steps : int
            Number of steps N.
        n : int
            Number of axes.

        Returns
        -------
        numpy.ndarray
            (n_steps, n) torques (N·m).
        """
        std = np.broadcast_to(np.asarray(self.std, dtype=float), (n,))
        return np.random.default_rng(self.seed).normal(0.0, 1.0, (n_steps, n)) * std


@dataclass(frozen=True)
class ExternalTorque:
    """A collision: ``amplitude`` N·m on axis ``axis`` (1-based) from ``start`` for ``duration`` s.

    The torque acts on the samples t_k with start ≤ t_k < start + duration.

    Parameters
    ----------
    axis : int
        Axis j, 1-based.
    amplitude : float
        Joint torque (N·m).
    start : float
        Start time (s).
    duration : float
        Length of the window (s), ≥ 0.
    """

    axis: int
    amplitude: float
    start: float
    duration: float

    def check(self, n: int) -> None:
        """Raise :class:`ConfigError` unless 1 ≤ axis ≤ n and duration ≥ 0.

        Parameters
        ----------
        n : int
            Number of axes of the plant.

        Raises
        ------
        ConfigError
            When the axis or the duration is out of range.
        """
        if not 1 <= self.axis <= n:
            raise ConfigError(f"external torque axis {self.axis}: the plant has axes 1…{n}")
        if not self.duration >= 0:
            raise ConfigError(f"external torque duration {self.duration}: must be ≥ 0 s")


def external_torque_schedule(
    torques: Sequence[ExternalTorque], timepts: np.ndarray, n: int
) -> np.ndarray:
    """(N, n) τ_ext on the grid ``timepts``: the sum of every active :class:`ExternalTorque`.

    Times are compared with a tolerance of 1e-9 of the step so that a start on the grid, e.g.
    2.0 s with ts = 1 ms, selects exactly the sample t_k = 2.0 s.

    Parameters
    ----------
    torques : sequence of ExternalTorque
        The collisions; they add where they overlap.
    timepts : numpy.ndarray
        (N,) uniform time grid (s).
    n : int
        Number of axes.

    Returns
    -------
    numpy.ndarray
        (N, n) external torque (N·m).

    Raises
    ------
    ConfigError
        When a torque's axis or duration is out of range (:meth:`ExternalTorque.check`).
    """
    schedule = np.zeros((len(timepts), n))
    ts = timepts[1] - timepts[0] if len(timepts) > 1 else 1.0
    tolerance = 1e-9 * ts
    for torque in torques:
        torque.check(n)
        active = (timepts >= torque.start - tolerance) & (
            timepts < torque.start + torque.duration - tolerance
        )
        schedule[active, torque.axis - 1] += torque.amplitude
    return schedule
