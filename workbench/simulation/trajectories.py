"""Reference trajectories of the paper's simulation study (Section IV, Table I).

- T1, :class:`SinusoidalTrajectory`: q_ref,j(t) = q0_j + E0_j sin(2π f0_j t).
- T2, :class:`FilteredTriangularTrajectory`: triangular waves of the same amplitude and
  frequency, q0_j + E0_j (2/π) asin(sin(2π f0_j t)), passed through a critically damped
  second-order low-pass filter of natural frequency ω_f (exact zero-order-hold discretization), so
  that the velocity reversals become short acceleration peaks that excite the inertia errors.
- the Fourier series of exciting trajectories for identification are
  :class:`identification.excitation.FourierTrajectory` (same ``sample`` interface).

Each returns positions, velocities and accelerations on a time grid ``timepts`` (s).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy import signal

from filters.errors import ConfigError
from identification.samples import TrajectorySamples

PAPER_AMPLITUDE = 0.2
"""E0 of the paper (rad), every axis."""
PAPER_FREQUENCIES = (0.7, 0.6, 0.5, 0.4, 0.3, 0.2)
"""f0 of the paper (Hz), axes 1…6."""


def _per_axis(value, n: int, name: str) -> np.ndarray:
    array = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()
    if not np.all(np.isfinite(array)):
        raise ConfigError(f"{name} must be finite, got {value}")
    return array


@dataclass(frozen=True)
class SinusoidalTrajectory:
    """T1: q0 + E0 sin(2π f0 t) per axis.

    Parameters
    ----------
    amplitude : array_like
        E0 per axis (rad), or one value for every axis.
    frequency : array_like
        f0 per axis (Hz).
    offset : array_like
        q0 per axis (rad).
    """

    amplitude: object = PAPER_AMPLITUDE
    frequency: object = PAPER_FREQUENCIES
    offset: object = 0.0

    def at_speed(self, speed: float) -> SinusoidalTrajectory:
        """The same path run ``speed`` times faster, q_s(t) = q(speed·t).

        Velocities scale by ``speed``, accelerations by ``speed``².

        Parameters
        ----------
        speed : float
            Speed factor (> 0).

        Returns
        -------
        SinusoidalTrajectory
            The trajectory with every f0 times ``speed``.
        """
        return replace(self, frequency=speed * np.asarray(self.frequency, dtype=float))

    def sample(self, timepts: np.ndarray) -> TrajectorySamples:
        """Positions, velocities and accelerations at ``timepts`` (analytic).

        Parameters
        ----------
        timepts : numpy.ndarray
            (N,) times (s).

        Returns
        -------
        TrajectorySamples
            q (rad), q̇ (rad/s), q̈ (rad/s²), each (N, n).
        """
        n = np.size(self.frequency)
        e0 = _per_axis(self.amplitude, n, "amplitude")
        omega = 2 * np.pi * _per_axis(self.frequency, n, "frequency")
        phase = np.outer(timepts, omega)
        q = _per_axis(self.offset, n, "offset") + e0 * np.sin(phase)
        return TrajectorySamples(
            np.asarray(timepts), q, e0 * omega * np.cos(phase), -e0 * omega**2 * np.sin(phase)
        )


@dataclass(frozen=True)
class FilteredTriangularTrajectory:
    """T2: triangular waves of amplitude E0 and frequency f0, low-pass filtered (module doc).

    Parameters
    ----------
    amplitude, frequency, offset : array_like
        As :class:`SinusoidalTrajectory`.
    filter_frequency : float
        Natural frequency of the critically damped filter (Hz); the velocity reversals then last
        about 1/filter_frequency.
    """

    amplitude: object = PAPER_AMPLITUDE
    frequency: object = PAPER_FREQUENCIES
    offset: object = 0.0
    filter_frequency: float = 5.0

    def at_speed(self, speed: float) -> FilteredTriangularTrajectory:
        """The same path run ``speed`` times faster, q_s(t) = q(speed·t).

        The wave's and the filter's frequencies are both multiplied by ``speed`` (exact for the
        continuous filter).

        Parameters
        ----------
        speed : float
            Speed factor (> 0).

        Returns
        -------
        FilteredTriangularTrajectory
            The faster trajectory.
        """
        return replace(
            self,
            frequency=speed * np.asarray(self.frequency, dtype=float),
            filter_frequency=speed * self.filter_frequency,
        )

    def sample(self, timepts: np.ndarray) -> TrajectorySamples:
        """Filter the triangle wave on the grid ``timepts`` (uniform, as the filter assumes).

        Parameters
        ----------
        timepts : numpy.ndarray
            (N,) uniform times (s).

        Returns
        -------
        TrajectorySamples
            q (rad), q̇ (rad/s), q̈ (rad/s²) of the filter's output, each (N, n).
        """
        timepts = np.asarray(timepts, dtype=float)
        n = np.size(self.frequency)
        e0 = _per_axis(self.amplitude, n, "amplitude")
        phase = 2 * np.pi * np.outer(timepts, _per_axis(self.frequency, n, "frequency"))
        triangle = e0 * (2 / np.pi) * np.arcsin(np.sin(phase))
        ts = timepts[1] - timepts[0] if timepts.size > 1 else 1e-3
        wf = 2 * np.pi * self.filter_frequency
        # State x = (y, ẏ) of ÿ = wf²(u − y) − 2 wf ẏ; outputs y, ẏ, ÿ.
        a = np.array([[0.0, 1.0], [-(wf**2), -2 * wf]])
        b = np.array([[0.0], [wf**2]])
        c = np.array([[1.0, 0.0], [0.0, 1.0], [-(wf**2), -2 * wf]])
        d = np.array([[0.0], [0.0], [wf**2]])
        ad, bd, cd, dd, _ = signal.cont2discrete((a, b, c, d), ts, method="zoh")
        states = np.empty((triangle.shape[0], 2, n))  # dlsim's recursion, all axes at once
        state = np.zeros((2, n))
        for k, u in enumerate(triangle):
            states[k] = state
            state = ad @ state + bd * u
        outputs = np.einsum("oi,kij->okj", cd, states) + dd[:, :, None] * triangle[None]
        offset = _per_axis(self.offset, n, "offset")
        return TrajectorySamples(timepts, offset + outputs[0], outputs[1], outputs[2])


PAPER_TRAJECTORIES = {"T1": SinusoidalTrajectory(), "T2": FilteredTriangularTrajectory()}
"""The paper's reference trajectories by name: T1 sinusoids, T2 filtered triangles."""
