"""Motion bounds v_max, a_max per axis, behind the derivative bounds A_d, A_dd (Section III-C-b).

The paper approximates a trajectory of velocities bounded by v_max and accelerations bounded by
a_max by a sinusoid of amplitude E_eq = v_max²/a_max and pulsation ω_eq = a_max/v_max; the
bounds here give v_max, a_max from the reference, the plant's motion or the estimates
(:func:`motion_bounds`), for the joint and, on elastic joints, the motor side
(:class:`MotionBounds`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from filters import DiscreteFilter
from filters.errors import ConfigError
from workbench.detection.residuals import EstimatedStates, estimate_states
from workbench.detection.settings import AnalysisSettings
from workbench.simulation.recording import Recording


def trajectory_bounds(q_ref: np.ndarray, ts: float) -> tuple[np.ndarray, np.ndarray]:
    """v_max, a_max per axis of a reference trajectory (central differences of q_ref).

    Parameters
    ----------
    q_ref : numpy.ndarray
        (N, n) reference positions (rad).
    ts : float
        Sampling time (s).

    Returns
    -------
    tuple of numpy.ndarray
        (v_max, a_max), each (n,), in rad/s and rad/s².
    """
    velocity = np.gradient(q_ref, ts, axis=0)
    acceleration = np.gradient(velocity, ts, axis=0)
    return np.max(np.abs(velocity), axis=0), np.max(np.abs(acceleration), axis=0)


def motion_bounds(
    record: Recording,
    qd: np.ndarray,
    qdd: np.ndarray,
    *,
    skip: int,
    source: str,
    ts: float,
    side: Literal["joint", "motor"] = "joint",
) -> tuple[np.ndarray, np.ndarray]:
    """v_max, a_max per axis for the bounds A_d, A_dd.

    Parameters
    ----------
    record : Recording
        The signals: ``q_ref`` for ``"reference"``, the plant's motion for ``"motion"``.
    qd : numpy.ndarray
        (N, n) velocity estimates (rad/s), for ``"estimated"``.
    qdd : numpy.ndarray
        (N, n) acceleration estimates (rad/s²), for ``"estimated"``.
    skip : int
        Samples left out at the start (``"motion"``, ``"estimated"``).
    source : {"estimated", "reference", "motion"}
        ``"reference"``: the reference trajectory ``record.q_ref``, which both sides of an
        elastic joint follow; ``"motion"``: the plant's true velocity and acceleration of the
        joint, or of the motor with ``side="motor"``; ``"estimated"``: ``qd``, ``qdd`` (the
        closed loop's motion has accelerations the reference lacks).
    ts : float
        Sampling time (s), for ``"reference"``.
    side : {"joint", "motor"}
        Which side's true motion ``"motion"`` reads.

    Returns
    -------
    tuple of numpy.ndarray
        (v_max, a_max), each (n,), in rad/s and rad/s².
    """
    if source == "reference":
        return trajectory_bounds(record.q_ref, ts)
    if source == "motion":
        qd, qdd = (record.qd, record.qdd) if side == "joint" else (record.thetad, record.thetadd)
    return np.abs(qd[skip:]).max(axis=0), np.abs(qdd[skip:]).max(axis=0)


@dataclass(frozen=True)
class MotionBounds:
    """v_max, a_max per axis of the joint motion and, for elastic joints, of the motor's.

    Parameters
    ----------
    joint : tuple of numpy.ndarray
        (v_max, a_max), each (n,), rad/s and rad/s².
    motor : tuple of numpy.ndarray or None
        The same for the motor side θ; None for rigid models.
    """

    joint: tuple[np.ndarray, np.ndarray]
    motor: tuple[np.ndarray, np.ndarray] | None = None

    @classmethod
    def of(
        cls,
        record: Recording,
        joint: EstimatedStates,
        motor: EstimatedStates | None,
        settings: AnalysisSettings,
    ) -> MotionBounds:
        """The bounds of ``settings.bounds_from`` for the estimated joint (and motor) states.

        See :func:`motion_bounds`.

        Parameters
        ----------
        record : Recording
            The signals (``q_ref`` and the plant's motion for the other sources).
        joint : EstimatedStates
            q̇*, q̈* of the joint encoders.
        motor : EstimatedStates or None
            q̇*, q̈* of the motor encoders (elastic joints).
        settings : AnalysisSettings
            The source, the sampling time and the settle samples.

        Returns
        -------
        MotionBounds
            The joint bounds and, with ``motor``, the motor's.
        """

        if settings.bounds_from in ("limits", "axes"):  # fixed before the first sample
            fixed = settings.fixed_bounds(joint.q.shape[1])
            return cls(fixed, None if motor is None else fixed)

        def bounds(states: EstimatedStates, side: Literal["joint", "motor"]):
            return motion_bounds(
                record, states.qd, states.qdd, skip=settings.settle_samples,
                source=settings.bounds_from, ts=settings.ts, side=side,
            )  # fmt: skip

        return cls(bounds(joint, "joint"), None if motor is None else bounds(motor, "motor"))


def estimated_bounds(
    record: Recording, scheme: DiscreteFilter, settings: AnalysisSettings, *, motor: bool
) -> MotionBounds:
    """:meth:`MotionBounds.of` the estimates of ``scheme`` on ``record``'s encoders.

    Parameters
    ----------
    record : Recording
        The signals (``q_meas``, and ``theta_meas`` with ``motor``).
    scheme : filters.DiscreteFilter
        The differentiation filter of the estimates.
    settings : AnalysisSettings
        The bounds' source, sampling time and settle samples.
    motor : bool
        Also the motor side (elastic joints).

    Returns
    -------
    MotionBounds
        The joint bounds and, with ``motor``, the motor's.
    """
    joint = estimate_states(record.q_meas, scheme)
    motor_states = estimate_states(record.theta_meas, scheme) if motor else None
    return MotionBounds.of(record, joint, motor_states, settings)


def velocity_limits(robot, *, source: str, key: str, robot_name: str) -> np.ndarray:
    """The robot's joint velocity limits ``qd_max``: v_max of the ``"limits"`` bounds.

    Parameters
    ----------
    robot : identification.Robot
        The robot.
    source : str
        The configuration file, named in the error.
    key : str
        The key that chose ``"limits"`` (``"detector.bounds"``, ``"study.bounds_from"``).
    robot_name : str
        The robot as the configuration names it, when it has no file.

    Returns
    -------
    numpy.ndarray
        (n,) rad/s.

    Raises
    ------
    ConfigError
        A joint without a velocity limit (a robot file may leave ``qd_max`` out): the message
        names the file, the key, the robot, the joints and the field.
    """
    limits = np.asarray(robot.qd_max, dtype=float)
    missing = [j.name for j, v in zip(robot.joints, limits, strict=True) if not np.isfinite(v)]
    if missing:
        where = robot.source or robot_name
        raise ConfigError(
            f"{source}: {key} = 'limits' takes v_max from the robot's qd_max, and {where} gives "
            f"no qd_max for joint(s) {', '.join(map(repr, missing))}: add qd_max there, or use "
            '"axes" (v_max, a_max lists) or the trajectory\'s bounds'
        )
    return limits


def check_fixed_bounds(source: str, table: str, mode_key: str, mode: str, v_max, a_max) -> None:
    """Refuse fixed motion bounds without the per-axis lists they need, or with bad values.

    ``"limits"`` takes q̇ from the robot's limits and needs ``a_max``; ``"axes"`` needs both
    ``v_max`` and ``a_max``; every value given must be positive and finite.

    Parameters
    ----------
    source : str
        The configuration file, named in the error.
    table : str
        The keys' table (``"study"``, ``"detector"``).
    mode_key : str
        The key that chooses the bounds (``"bounds_from"``, ``"bounds"``).
    mode : str
        Its value.
    v_max, a_max : sequence of float
        The per-axis lists (rad/s, rad/s²), possibly empty.

    Raises
    ------
    ConfigError
        Naming the file, the key and the value.
    """
    lists = {"v_max": v_max, "a_max": a_max}
    for key in {"limits": ("a_max",), "axes": ("v_max", "a_max")}.get(mode, ()):
        if not lists[key]:
            why = " (v_max is the robot's qd_max; robots carry no acceleration limits)"
            raise ConfigError(
                f"{source}: {table}.{mode_key} = {mode!r} needs {table}.{key}, one value per axis"
                + (why if mode == "limits" else "")
            )
    for key, values in lists.items():
        if any(not (np.isfinite(v) and v > 0) for v in values):
            raise ConfigError(
                f"{source}: {table}.{key} = {list(values)!r}: every value must be positive and "
                "finite"
            )
