"""PID position control per axis, with torque saturation and anti-windup.

Per axis j, sampled at ts, with the error e_k = q_ref,k − q_meas,k (Åström & Hägglund, *Advanced
PID Control*, 2006, sections 3.3–3.5: derivative filter, back-calculation):

    D_k = a D_k−1 + b (e_k − e_k−1)/ts,       a = T_f/(T_f + ts), b = 1 − a
    v_k = k_p e_k + I_k + k_d D_k
    τ_k = sat(v_k) = clip(v_k, −τ_max, τ_max)
    I_k+1 = I_k + k_i ts e_k + (ts/T_t)(τ_k − v_k)

The back-calculation term (tracking time T_t) discharges the integrator while the torque is
saturated. :func:`gains_from_model` gives default gains from the robot's mass matrix and
:func:`gains_for_motion` lowers their bandwidth where the coupled loop would be too fast for the
sampling along the motion it is to follow.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from filters.errors import ConfigError
from identification import DynamicModel

DEFAULT_BANDWIDTH_HZ = 10.0
"""Closed-loop bandwidth of the default gains: a triple pole at −2π·10 rad/s per axis, 14 times
the paper's highest trajectory frequency (0.7 Hz) and 100 times below the 1 kHz sampling. On tx40
and T1 it keeps the tracking error below 8·10⁻³ rad (4 % of E0) on every axis after the 1 s
start-up, the wrist axes being limited by their Coulomb friction against small inertias."""

FASTEST_POLE_FRACTION_OF_NYQUIST = 0.5
"""The default gains' coupled closed loop may have no pole faster than this fraction of the
Nyquist frequency π/ts anywhere on the motion (see :func:`gains_for_motion`)."""

POSTURES_CHECKED = 256
"""Postures, equally spaced in time along the motion, at which the coupled loop is checked."""


@dataclass(frozen=True)
class PIDGains:
    """Per-axis PID gains and limits.

    Parameters
    ----------
    kp : numpy.ndarray
        (n,) proportional gains (N·m/rad).
    ki : numpy.ndarray
        (n,) integral gains (N·m/(rad·s)).
    kd : numpy.ndarray
        (n,) derivative gains (N·m·s/rad).
    tau_max : numpy.ndarray
        (n,) torque saturation (N·m); ``inf`` for none.
    derivative_time : float
        T_f of the derivative filter (s).
    tracking_time : numpy.ndarray
        (n,) T_t of the back-calculation anti-windup (s).
    """

    kp: np.ndarray
    ki: np.ndarray
    kd: np.ndarray
    tau_max: np.ndarray
    derivative_time: float
    tracking_time: np.ndarray

    @property
    def n(self) -> int:
        """Number of axes."""
        return self.kp.size


def gains_from_model(
    model: DynamicModel,
    *,
    bandwidth_hz: float = DEFAULT_BANDWIDTH_HZ,
    q: np.ndarray | None = None,
    derivative_time: float = 2e-3,
) -> PIDGains:
    """Default gains by pole placement on the decoupled axes m_j s² (m_j = M_jj(q)).

    With a triple closed-loop pole at −ω (ω = 2π·bandwidth_hz), m s³ + k_d s² + k_p s + k_i =
    m (s + ω)³ gives k_d = 3 m ω, k_p = 3 m ω², k_i = m ω³. For the elastic model m_j is the
    link inertia plus the motor inertia (the rigid limit). T_t = √(T_i T_d), T_i = k_p/k_i,
    T_d = k_d/k_p (Åström & Hägglund's rule). Saturation from the robot's ``tau_max``.

    Parameters
    ----------
    model : DynamicModel
        The robot's model (rigid or elastic).
    bandwidth_hz : float
        ω/2π (Hz).
    q : numpy.ndarray, optional
        Configuration at which M is taken (default zeros).
    derivative_time : float
        T_f of the derivative filter (s).

    Returns
    -------
    PIDGains
        Gains, saturation and anti-windup times for every axis.
    """
    q = np.zeros(model.n) if q is None else np.asarray(q, dtype=float)
    inertia = np.diag(model.mass_matrix(q)).copy()
    if model.elastic:
        inertia += np.array([joint.Ia for joint in model.robot.joints])
    omega = 2 * np.pi * bandwidth_hz
    kp, ki, kd = 3 * inertia * omega**2, inertia * omega**3, 3 * inertia * omega
    tracking = np.sqrt((kp / ki) * (kd / kp))
    tau_max = np.array([joint.tau_max for joint in model.robot.joints], dtype=float)
    return PIDGains(kp, ki, kd, tau_max, float(derivative_time), tracking)


def gains_from_robot(model: DynamicModel, **options) -> PIDGains:
    """The robot file's ``[controller]`` gains when it has them, else :func:`gains_from_model`.

    Parameters
    ----------
    model : DynamicModel
        The robot's model; ``model.robot.pid_gains`` holds the file's ``kp``, ``ki``, ``kd``.
    **options
        Keyword arguments of :func:`gains_from_model`, which also gives the saturation and the
        derivative time when the file has gains.

    Returns
    -------
    PIDGains
        The gains.
    """
    table = model.robot.pid_gains
    if not table:
        return gains_from_model(model, **options)
    base = gains_from_model(model, **options)
    missing = [key for key in ("kp", "ki", "kd") if key not in table]
    if missing:
        raise ConfigError(
            f"{model.robot.source or model.robot.name}: [controller] gives "
            f"{', '.join(k for k in ('kp', 'ki', 'kd') if k in table) or 'no gain'} but not "
            f"{', '.join(missing)}: give kp, ki and kd together, or none for the derived gains"
        )
    kp, ki, kd = (np.asarray(table[key], dtype=float) for key in ("kp", "ki", "kd"))
    tracking = np.sqrt(np.divide(kd, ki, out=np.ones_like(kd), where=ki > 0))
    return PIDGains(kp, ki, kd, base.tau_max, base.derivative_time, tracking)


def fastest_closed_loop_pole(model: DynamicModel, gains: PIDGains, q) -> float:
    """|s| of the fastest pole of the coupled loop M(q) s³ + K_d s² + K_p s + K_i.

    The default gains place a triple pole at −ω on each axis as if the axes were decoupled
    (M diagonal); with strong coupling (aligned axes, light rotors) the coupled loop is faster,
    and at the 1 kHz sampling possibly too fast: this says how much (TX40 at home: 263 rad/s).
    For an elastic model M is the rigid limit, link inertia plus the motor inertias.

    Parameters
    ----------
    model : DynamicModel
        The robot's model.
    gains : PIDGains
        The PID gains.
    q : array_like
        (n,) posture, or (N, n) postures (rad): the fastest pole over all of them.

    Returns
    -------
    float
        The largest pole magnitude (rad/s), the derivative filter and the sampling left out.
    """
    mass = model.mass_matrix(np.atleast_2d(np.asarray(q, dtype=float)))
    if model.elastic:
        mass = mass + np.diag([joint.Ia for joint in model.robot.joints])
    inverse = np.linalg.inv(mass)
    count, n = inverse.shape[0], model.n
    companion = np.zeros((count, 3 * n, 3 * n))
    companion[:, : 2 * n, n:] = np.eye(2 * n)
    for block, gain in enumerate((gains.ki, gains.kp, gains.kd)):  # −M⁻¹ diag(k)
        companion[:, 2 * n :, block * n : (block + 1) * n] = -inverse * gain
    return float(np.abs(np.linalg.eigvals(companion)).max())


def gains_for_motion(
    model: DynamicModel,
    trajectory,
    *,
    duration: float,
    ts: float,
    bandwidth_hz: float = DEFAULT_BANDWIDTH_HZ,
    q: np.ndarray | None = None,
) -> PIDGains:
    """The robot's gains (:func:`gains_from_robot`), the derived ones slowed for the motion.

    The derived gains are designed on the diagonal of M at ``q``; on an arm whose axes are
    strongly coupled (light links, no rotor inertia) the coupled loop of
    :func:`fastest_closed_loop_pole` is many times faster than ω in some postures, and beyond
    the sampling's reach it rings. Every pole of the loop scales with ω (k_p ∝ ω², k_i ∝ ω³,
    k_d ∝ ω), so where the fastest pole over :data:`POSTURES_CHECKED` postures of the motion
    exceeds :data:`FASTEST_POLE_FRACTION_OF_NYQUIST` · π/ts, ω is lowered by that ratio, which
    puts the fastest pole on the limit. The same rule for every robot; the TX40, Puma 560,
    Panda and UR5 stay at their bandwidth (fastest poles 262–891 rad/s against 1571 rad/s at
    1 kHz). Gains of the robot file's ``[controller]`` are used as they are.

    Parameters
    ----------
    model : DynamicModel
        The robot's model.
    trajectory : object
        The reference, with ``sample(timepts)`` giving its positions ``q``.
    duration : float
        Length of the motion (s).
    ts : float
        Sampling time of the controller (s).
    bandwidth_hz : float
        ω/2π (Hz) before the check.
    q : numpy.ndarray, optional
        Configuration at which the gains are designed (default zeros).

    Returns
    -------
    PIDGains
        The gains.
    """
    gains = gains_from_robot(model, bandwidth_hz=bandwidth_hz, q=q)
    if model.robot.pid_gains:
        return gains
    postures = trajectory.sample(np.linspace(0.0, duration, POSTURES_CHECKED)).q
    fastest = fastest_closed_loop_pole(model, gains, postures)
    limit = FASTEST_POLE_FRACTION_OF_NYQUIST * np.pi / ts
    if fastest <= limit:
        return gains
    return gains_from_model(model, bandwidth_hz=bandwidth_hz * limit / fastest, q=q)


class PIDController:
    """The discrete PID of the module docstring, for all axes at once, allocation-free.

    The linear part is one matrix product per step: with x = (I_k, D_k−1, e_k−1, e_k) stacked
    over the axes, W x = (v_k, I_k+1, D_k, e_k) (before anti-windup). :meth:`update` writes τ_k
    into a given row and keeps the state between calls.

    Parameters
    ----------
    gains : PIDGains
        Gains and limits.
    ts : float
        Sampling time (s).
    """

    def __init__(self, gains: PIDGains, *, ts: float):
        self.gains = gains
        self.ts = float(ts)
        n = gains.n
        self._matrix = _pid_matrix(gains, self.ts)
        self._aw = self.ts / gains.tracking_time
        self._saturated = bool(np.any(np.isfinite(gains.tau_max)))
        self._x = np.zeros(4 * n)
        self._y = np.zeros(4 * n)
        self._v = self._y[:n]
        self._next_state = self._y[n:]
        self._state = self._x[: 3 * n]
        self._error = self._x[3 * n :]
        self._tmp = np.zeros(n)
        self._started = False

    @property
    def integral(self) -> np.ndarray:
        """I_k per axis (N·m), a view of the state."""
        return self._x[: self.gains.n]

    def reset(self, *, integral: np.ndarray | None = None) -> None:
        """Clear the state; optionally preload the integrator.

        Parameters
        ----------
        integral : numpy.ndarray, optional
            (n,) initial I_0 per axis (N·m); zeros by default.
        """
        self._x[:] = 0.0
        if integral is not None:
            self.integral[:] = integral
        self._started = False

    def update(self, reference: np.ndarray, measured: np.ndarray, out: np.ndarray) -> None:
        """Write τ_k into ``out`` from q_ref,k and q_meas,k; advance the state.

        Parameters
        ----------
        reference : numpy.ndarray
            (n,) q_ref,k (rad).
        measured : numpy.ndarray
            (n,) q_meas,k (rad).
        out : numpy.ndarray
            (n,) row that receives the saturated torque τ_k (N·m).
        """
        np.subtract(reference, measured, out=self._error)
        if not self._started:
            self._x[2 * self.gains.n : 3 * self.gains.n] = self._error
            self._started = True
        np.matmul(self._matrix, self._x, out=self._y)
        self._state[:] = self._next_state
        if self._saturated:
            np.clip(self._v, -self.gains.tau_max, self.gains.tau_max, out=out)
            np.subtract(out, self._v, out=self._tmp)
            self._tmp *= self._aw
            self.integral[:] += self._tmp
        else:
            out[:] = self._v


def derivative_coefficients(gains: PIDGains, ts: float) -> tuple[float, float]:
    """(a, c) of the derivative filter D_k = a D_k−1 + c (e_k − e_k−1) (module docstring).

    Parameters
    ----------
    gains : PIDGains
        Its derivative time T_f.
    ts : float
        Sampling time (s).

    Returns
    -------
    tuple of float
        a = T_f/(T_f + ts) and c = (1 − a)/ts.
    """
    a = gains.derivative_time / (gains.derivative_time + ts)
    return a, (1.0 - a) / ts


def _pid_matrix(gains: PIDGains, ts: float) -> np.ndarray:
    """W of :class:`PIDController`: blocks of diagonal n×n matrices (module docstring)."""
    a, c = derivative_coefficients(gains, ts)
    kp, ki, kd = gains.kp, gains.ki, gains.kd
    one = np.ones_like(kp)
    rows = {  # output block -> coefficients of (I, D_prev, e_prev, e)
        "v": (one, kd * a, -kd * c, kp + kd * c),
        "I": (one, 0 * one, 0 * one, ki * ts),
        "D": (0 * one, a * one, -c * one, c * one),
        "e": (0 * one, 0 * one, 0 * one, one),
    }
    return np.block([[np.diag(coefficient) for coefficient in row] for row in rows.values()])
