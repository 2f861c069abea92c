"""A linear time-varying Kalman filter of the external torque (the stochastic detector's core).

After the paper's deterministic bounds, its authors estimate τ_ext with a Kalman filter whose
noise model is the characterized uncertainty (Briquet-Kerestedjian et al., IFAC 2017). Here the
rigid model (1), M(q) q̈ + h(q, q̇) = τ_m + τ_ext with h = C q̇ + G + τ_f, is discretized at T
with τ_m held over each step (the co-simulation's zero-order hold) and the state

    x = [q, q̇, τ_ext]            (``"random-walk"``: τ_ext,k+1 = τ_ext,k + w_τ)
    x = [q, q̇, τ_ext, τ̇_ext]     (``"integrated"``: τ̈_ext = w, white)

so that, with a_k = M̂⁻¹(τ_m,k − ĥ_k) the model's free acceleration and M̂⁻¹ = M̂(q*_k)⁻¹,

    q_k+1 = q_k + T q̇_k + T²/2 (a_k + M̂⁻¹ τ_ext,k) [+ T³/6 M̂⁻¹ τ̇_ext,k]
    q̇_k+1 = q̇_k + T (a_k + M̂⁻¹ τ_ext,k)          [+ T²/2 M̂⁻¹ τ̇_ext,k],

measured by the encoders y_k = q_k + ξ_k, ξ ~ N(0, κ²/12) (24). M̂ and ĥ are evaluated along the
measured motion (q*, q̇*), as the momentum observer evaluates its terms: the filter is then
linear in its state (a Kalman filter, not an extended one), its gains and covariance do not
depend on the data's noise, and its response to any input is the same linear map, which the
error split and the Monte Carlo coverage use (:mod:`workbench.detection.kalman_analysis`).

Noise model, per step: a torque noise w_u ~ N(0, Σ_u,k) entering as τ_ext does (G_k = [T²/2;
T] M̂⁻¹), with Σ_u = φ Σ_χ* φᵀ along the motion plus the Coulomb uncertainty of the reversal zone;
the random walk of intensity q_τ ((N·m)²/s): Q_ττ = q_τ T; the integrated one of intensity q_τ
((N·m/s)²/s): Q = q_τ [[T³/3, T²/2], [T²/2, T]] on (τ_ext, τ̇_ext).

The recursion (textbook, Joseph form of the update for a covariance spanning 10 decades):

    x⁻_k = F_k−1 x̂_k−1 + b_k−1,  P⁻_k = F_k−1 P_k−1 F_k−1ᵀ + Q_k−1,
    S_k = H P⁻_k Hᵀ + R,  K_k = P⁻_k Hᵀ S_k⁻¹,  x̂_k = x⁻_k + K_k (y_k − H x⁻_k),
    P_k = (I − K_k H) P⁻_k (I − K_k H)ᵀ + K_k R K_kᵀ.

``gain="steady-state"`` keeps one gain: the discrete algebraic Riccati equation's, at the
record's mean M̂⁻¹ and Σ_u.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.linalg

from filters.errors import ConfigError
from workbench.detection import kalman_kernel
from workbench.detection.envelopes import sample_chunks

KalmanModel = Literal["random-walk", "integrated"]
KalmanGain = Literal["time-varying", "steady-state"]

INITIAL_VELOCITY_STD = 0.1
"""Standard deviation (rad/s) of q̇ at the first sample: the arm starts near rest."""

INITIAL_TORQUE_STD = 1.0
"""Standard deviation (N·m, and N·m/s for τ̇_ext) of the external torque at the first sample."""


class KalmanDesignError(ConfigError):
    """A random-walk intensity, model or gain the Kalman filter cannot be built with."""


@dataclass(frozen=True)
class KalmanDesign:
    """What is chosen of the filter, beside the characterized noise.

    Parameters
    ----------
    intensity : float
        q_τ: the random walk's ((N·m)²/s) or the integrated random walk's ((N·m/s)²/s)
        intensity; the larger, the faster and noisier the estimate.
    ts : float
        Sampling time T (s).
    model : {"random-walk", "integrated"}
        How τ_ext evolves.
    gain : {"time-varying", "steady-state"}
        The Riccati recursion's gain at every sample, or the algebraic Riccati equation's.

    Raises
    ------
    KalmanDesignError
        An intensity that is not a positive finite number, or an unknown model or gain.
    """

    intensity: float
    ts: float = 1e-3
    model: KalmanModel = "random-walk"
    gain: KalmanGain = "time-varying"

    def __post_init__(self):
        value = self.intensity
        if isinstance(value, bool) or not isinstance(value, int | float | np.number):
            raise KalmanDesignError(f"Kalman intensity q_τ = {value!r}: must be a number")
        if not (math.isfinite(value) and value > 0.0):
            raise KalmanDesignError(f"Kalman intensity q_τ = {value!r}: must be positive, finite")
        if self.model not in ("random-walk", "integrated"):
            raise KalmanDesignError(f"Kalman model {self.model!r}: use random-walk or integrated")
        if self.gain not in ("time-varying", "steady-state"):
            raise KalmanDesignError(f"Kalman gain {self.gain!r}: use time-varying or steady-state")
        if not (math.isfinite(self.ts) and self.ts > 0.0):
            raise KalmanDesignError(f"Kalman ts = {self.ts!r} s: must be positive and finite")
        object.__setattr__(self, "intensity", float(value))

    @property
    def label(self) -> str:
        """``kalman-rw-Q100``, ``kalman-irw-Q1e+04``; ``-ss`` appended for the steady gain."""
        kind = "rw" if self.model == "random-walk" else "irw"
        steady = "-ss" if self.gain == "steady-state" else ""
        return f"kalman-{kind}-Q{self.intensity:g}{steady}"

    @property
    def blocks(self) -> int:
        """State blocks of n: 3 (q, q̇, τ_ext) or 4 (and τ̇_ext)."""
        return 3 if self.model == "random-walk" else 4

    def transition(self, minv: np.ndarray) -> np.ndarray:
        """F_k of the module docstring, for one M̂⁻¹ or a stack of them.

        Parameters
        ----------
        minv : numpy.ndarray
            (n, n) or (N, n, n) M̂(q*_k)⁻¹.

        Returns
        -------
        numpy.ndarray
            (b n, b n) or (N, b n, b n) state transitions.
        """
        n, t = minv.shape[-1], self.ts
        eye = np.eye(n)
        size = self.blocks * n
        f = np.broadcast_to(np.eye(size), (*minv.shape[:-2], size, size)).copy()
        f[..., :n, n : 2 * n] = t * eye
        f[..., :n, 2 * n : 3 * n] = t * t / 2 * minv
        f[..., n : 2 * n, 2 * n : 3 * n] = t * minv
        if self.blocks == 4:
            f[..., :n, 3 * n :] = t**3 / 6 * minv
            f[..., n : 2 * n, 3 * n :] = t * t / 2 * minv
            f[..., 2 * n : 3 * n, 3 * n :] = t * eye
        return f

    def process_noise(self, minv: np.ndarray, input_covariance: np.ndarray) -> np.ndarray:
        """Q_k = G_k Σ_u,k G_kᵀ + the random walk's block, G_k = [T²/2; T] M̂⁻¹ (and zeros).

        Parameters
        ----------
        minv : numpy.ndarray
            (n, n) or (N, n, n) M̂⁻¹.
        input_covariance : numpy.ndarray
            Σ_u,k (N·m)², shaped as ``minv``.

        Returns
        -------
        numpy.ndarray
            (b n, b n) or (N, b n, b n).
        """
        n, t, q = minv.shape[-1], self.ts, self.intensity
        size = self.blocks * n
        w = minv @ input_covariance @ np.swapaxes(minv, -1, -2)
        noise = np.zeros((*minv.shape[:-2], size, size))
        c = (t * t / 2, t)
        for i in range(2):
            for j in range(2):
                noise[..., i * n : (i + 1) * n, j * n : (j + 1) * n] = c[i] * c[j] * w
        eye = np.eye(n)
        if self.blocks == 3:
            noise[..., 2 * n :, 2 * n :] += q * t * eye
        else:
            noise[..., 2 * n : 3 * n, 2 * n : 3 * n] += q * t**3 / 3 * eye
            noise[..., 2 * n : 3 * n, 3 * n :] += q * t * t / 2 * eye
            noise[..., 3 * n :, 2 * n : 3 * n] += q * t * t / 2 * eye
            noise[..., 3 * n :, 3 * n :] += q * t * eye
        return noise

    def initial_covariance(self, n: int, measurement_variance: np.ndarray) -> np.ndarray:
        """P_0: the encoder's variance on q, then the starting spreads of q̇ and τ_ext.

        Parameters
        ----------
        n : int
            Number of axes.
        measurement_variance : numpy.ndarray
            (n,) κ²/12 (rad²).

        Returns
        -------
        numpy.ndarray
            (b n, b n) diagonal.
        """
        parts = [
            measurement_variance,
            np.full(n, INITIAL_VELOCITY_STD**2),
            *[np.full(n, INITIAL_TORQUE_STD**2)] * (self.blocks - 2),
        ]
        return np.diag(np.concatenate(parts))


@dataclass(frozen=True)
class KalmanGains:
    """The gains and covariances of one covariance pass (:func:`kalman_gains`).

    Parameters
    ----------
    gains : numpy.ndarray
        (N, b n, n) K_k (K_0 = 0: the first sample only sets the state).
    covariance_diagonal : numpy.ndarray
        (N, b n) diag(P_k), the posterior variances.
    state_covariance : numpy.ndarray or None
        (N, b n, b n) P_k, when kept (for the NEES).
    innovation_covariance : numpy.ndarray
        (N, n, n) S_k (S_0 = R).
    design : KalmanDesign
        The design that made them.
    """

    gains: np.ndarray
    covariance_diagonal: np.ndarray
    state_covariance: np.ndarray | None
    innovation_covariance: np.ndarray
    design: KalmanDesign

    def torque_sigma(self, n: int) -> np.ndarray:
        """sqrt(P_ττ): the filter's own standard deviation of the τ_ext estimate.

        Parameters
        ----------
        n : int
            Number of axes.

        Returns
        -------
        numpy.ndarray
            (N, n) N·m.
        """
        return np.sqrt(self.covariance_diagonal[:, 2 * n : 3 * n])


def _update(prior: np.ndarray, r: np.ndarray, n: int):
    """S, K and the Joseph-form posterior of a prior covariance (measurement H = [I 0 …]).

    With A = I − K H: A P⁻ = P⁻ − K P⁻[:n], (A P⁻) Aᵀ = X − X[:, :n] Kᵀ, plus K R Kᵀ.
    """
    s = prior[:n, :n] + np.diag(r)
    gain = prior[:, :n] @ np.linalg.inv(s)
    x = prior - gain @ prior[:n]
    posterior = x - x[:, :n] @ gain.T + (gain * r) @ gain.T
    return s, gain, 0.5 * (posterior + posterior.T)


def steady_state(
    design: KalmanDesign, minv: np.ndarray, input_covariance: np.ndarray, r: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The algebraic Riccati equation's prior covariance, gain, posterior covariance.

    Parameters
    ----------
    design : KalmanDesign
        Model and intensity.
    minv : numpy.ndarray
        (n, n) M̂⁻¹ of the nominal point.
    input_covariance : numpy.ndarray
        (n, n) Σ_u of the nominal point.
    r : numpy.ndarray
        (n,) measurement variances κ²/12.

    Returns
    -------
    tuple of numpy.ndarray
        (S, K, P): (n, n), (b n, n), (b n, b n).
    """
    n = minv.shape[0]
    f = design.transition(minv)
    h = np.zeros((n, f.shape[0]))
    h[:, :n] = np.eye(n)
    q = design.process_noise(minv, input_covariance)
    prior = scipy.linalg.solve_discrete_are(f.T, h.T, q, np.diag(r))
    return _update(0.5 * (prior + prior.T), r, n)


def kalman_gains(
    design: KalmanDesign,
    minv: np.ndarray,
    input_covariance: np.ndarray,
    measurement_variance: np.ndarray,
    *,
    keep_covariance: bool = False,
    nominal: tuple[np.ndarray, np.ndarray] | None = None,
    initial: np.ndarray | None = None,
) -> KalmanGains:
    """The covariance pass: K_k, P_k and S_k along the record (module docstring).

    Parameters
    ----------
    design : KalmanDesign
        Model, intensity, gain kind and T.
    minv : numpy.ndarray
        (N, n, n) M̂(q*_k)⁻¹.
    input_covariance : numpy.ndarray
        (N, n, n) Σ_u,k (N·m)².
    measurement_variance : numpy.ndarray
        (n,) κ²/12 (rad²).
    keep_covariance : bool
        Also keep every P_k (memory N (b n)²).
    nominal : tuple of numpy.ndarray, optional
        (M̂⁻¹, Σ_u) of the steady-state gain; default their means over the samples.
    initial : numpy.ndarray, optional
        P of sample 0, for a chunk that continues another (its sample 0 being the previous
        chunk's last); default P_0 (:meth:`KalmanDesign.initial_covariance`).

    Returns
    -------
    KalmanGains
    """
    count, n = minv.shape[0], minv.shape[1]
    size = design.blocks * n
    r = np.asarray(measurement_variance, dtype=float)
    gains = np.zeros((count, size, n))
    diagonal = np.empty((count, size))
    innovation = np.empty((count, n, n))
    kept = np.empty((count, size, size)) if keep_covariance else None
    p = design.initial_covariance(n, r) if initial is None else initial
    diagonal[0], innovation[0] = np.diag(p), np.diag(r)
    if kept is not None:
        kept[0] = p
    steady = None
    if design.gain == "steady-state":
        if nominal is None:
            nominal = (minv.mean(axis=0), input_covariance.mean(axis=0))
        steady = steady_state(design, *nominal, r)
    if steady is not None:
        s, gain, p = steady
        gains[1:], diagonal[1:], innovation[1:] = gain, np.diag(p), s
        if kept is not None:
            kept[1:] = p
        return KalmanGains(gains, diagonal, kept, innovation, design)
    p = np.array(p, dtype=float)
    if kalman_kernel.available():
        kalman_kernel.covariance_pass(
            design, minv[:-1], input_covariance[:-1], r, p, gains, diagonal, innovation, kept
        )
        return KalmanGains(gains, diagonal, kept, innovation, design)
    for chunk in sample_chunks(count - 1):  # the transitions and noises of k − 1 = chunk
        transitions = design.transition(minv[chunk])
        noises = design.process_noise(minv[chunk], input_covariance[chunk])
        for f, q, k in zip(
            transitions, noises, range(chunk.start + 1, chunk.stop + 1), strict=True
        ):
            s, gain, p = _update(f @ p @ f.T + q, r, n)
            gains[k], diagonal[k], innovation[k] = gain, p.diagonal(), s
            if kept is not None:
                kept[k] = p
    return KalmanGains(gains, diagonal, kept, innovation, design)


@dataclass(frozen=True)
class KalmanStates:
    """One state pass: estimates and innovations for one or more input columns.

    Parameters
    ----------
    states : numpy.ndarray
        (N, b n, D) x̂_k per column.
    innovations : numpy.ndarray
        (N, n, D) y_k − H x⁻_k (zero at k = 0).
    """

    states: np.ndarray
    innovations: np.ndarray

    def torque(self, n: int) -> np.ndarray:
        """The τ_ext estimates.

        Parameters
        ----------
        n : int
            Number of axes.

        Returns
        -------
        numpy.ndarray
            (N, n, D) N·m.
        """
        return self.states[:, 2 * n : 3 * n]


def kalman_states(
    gains: KalmanGains,
    minv: np.ndarray,
    acceleration: np.ndarray,
    measurements: np.ndarray,
    *,
    initial: np.ndarray | None = None,
) -> KalmanStates:
    """The state pass: x̂_k for each column of free accelerations and measurements.

    The filter starts at x̂_0 = [y_0, 0, 0 …]; it is linear in (a, y), so that columns with
    other model accelerations (other parameter vectors, velocities) give the error split.

    Parameters
    ----------
    gains : KalmanGains
        The covariance pass.
    minv : numpy.ndarray
        (N, n, n) M̂⁻¹ (those of the gains).
    acceleration : numpy.ndarray
        (N, n, D) free accelerations a_k = M̂⁻¹(τ_m,k − ĥ_k) (rad/s²).
    measurements : numpy.ndarray
        (N, n) or (N, n, D) encoder positions y_k (rad).
    initial : numpy.ndarray, optional
        (b n, D) x̂ of sample 0, for a chunk that continues another; default [y_0, 0 …].

    Returns
    -------
    KalmanStates
    """
    design = gains.design
    count, n, columns = acceleration.shape
    t = design.ts
    y = measurements if measurements.ndim == 3 else measurements[:, :, None]
    y = np.broadcast_to(y, (count, n, columns))
    out = np.zeros((count, design.blocks * n, columns))
    innovations = np.zeros((count, n, columns))
    x = out[0]
    if initial is None:
        x[:n] = y[0]
    else:
        x[:] = initial
    if kalman_kernel.available():
        kalman_kernel.state_pass(
            minv, acceleration, y, gains.gains, out, innovations, blocks=design.blocks, ts=t
        )
        return KalmanStates(out, innovations)
    for k in range(1, count):
        m = minv[k - 1]
        drive = acceleration[k - 1] + m @ x[2 * n : 3 * n]
        prior = x.copy()
        if design.blocks == 4:
            rate = m @ x[3 * n :]
            drive_q = drive + t / 3 * rate
            drive = drive + t / 2 * rate
            prior[2 * n : 3 * n] += t * x[3 * n :]
        else:
            drive_q = drive
        prior[:n] += t * x[n : 2 * n] + t * t / 2 * drive_q
        prior[n : 2 * n] += t * drive
        nu = y[k] - prior[:n]
        innovations[k] = nu
        x = out[k]
        np.add(prior, gains.gains[k] @ nu, out=x)
    return KalmanStates(out, innovations)
