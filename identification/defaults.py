"""Study defaults that fit any robot: a home posture, T1/T2 parameters, collision amplitudes.

One rule for every robot, chosen so that the paper's values come out unchanged for the TX40
(and the Puma 560), whose ranges hold the paper's trajectories with room to spare:

- **home posture**: the robot file's ``home`` when it gives one, else per joint 0 when 0 lies
  inside the position range with a margin of :data:`HOME_MARGIN` of the range on each side, else
  the middle of the range. The rule knows nothing of the kinematics: where it lands on aligned
  axes (the Panda and the UR5 at 0), the decoupled PID gains on M_jj make the coupled loop far
  faster than its design, so such robots say ``home`` in their file;
- **T1/T2 frequencies**: the paper's f0 = 0.7, 0.6, …, 0.2 Hz for axes 1…6, then
  0.65, 0.55, … 0.25 Hz for axes 7…11 (distinct, within the paper's band);
- **T1/T2 amplitudes**: E0_j = min(0.2 rad, half the room from home to the nearer limit,
  the amplitude whose peak velocity 2π f0_j E0_j is half of ``qd_max``);
- **collision amplitude**: the paper's 1 N·m on an axis without a torque limit, else
  :data:`COLLISION_FRACTION` of ``tau_max`` when that is smaller.
"""

from __future__ import annotations

import numpy as np

from identification.robot import Robot

HOME_MARGIN = 0.1
"""Fraction of a joint's range that 0 must clear on both sides to be its home position."""
PAPER_AMPLITUDE = 0.2
"""E0 of the paper (rad)."""
PAPER_FREQUENCIES = (0.7, 0.6, 0.5, 0.4, 0.3, 0.2)
"""f0 of the paper (Hz), axes 1…6."""
EXTRA_FREQUENCIES = (0.65, 0.55, 0.45, 0.35, 0.25)
"""f0 (Hz) of axes 7…11, between the paper's."""
ROOM_FRACTION = 0.5
"""Largest amplitude as a fraction of the room from home to the nearer limit."""
VELOCITY_FRACTION = 0.5
"""Largest peak velocity of T1 as a fraction of ``qd_max``."""
PAPER_COLLISION = 1.0
"""Collision amplitude of the paper (N·m)."""
COLLISION_FRACTION = 0.02
"""Collision amplitude as a fraction of ``tau_max`` on an axis with a torque limit."""


def home_posture(robot: Robot) -> np.ndarray:
    """The home posture: the robot's own, else 0 where it is well inside the range, else mid-range.

    Parameters
    ----------
    robot : Robot
        The robot, for its ``home`` or its position ranges.

    Returns
    -------
    numpy.ndarray
        (n,) joint positions (rad).
    """
    if robot.home is not None:
        return np.array(robot.home, dtype=float)
    limits = robot.q_limits
    margin = HOME_MARGIN * (limits[:, 1] - limits[:, 0])
    inside = (limits[:, 0] + margin <= 0.0) & (limits[:, 1] - margin >= 0.0)
    return np.where(inside, 0.0, 0.5 * (limits[:, 0] + limits[:, 1]))


def study_frequencies(n: int) -> tuple[float, ...]:
    """f0 of T1/T2 per axis (Hz): the paper's six, then those of :data:`EXTRA_FREQUENCIES`.

    Parameters
    ----------
    n : int
        Number of axes, 1 to 11.

    Returns
    -------
    tuple of float
        (n,) frequencies.

    Raises
    ------
    ValueError
        For more axes than the rule has frequencies.
    """
    frequencies = PAPER_FREQUENCIES + EXTRA_FREQUENCIES
    if not 1 <= n <= len(frequencies):
        raise ValueError(f"T1/T2 defaults are defined for 1 to {len(frequencies)} axes, not {n}")
    return frequencies[:n]


def study_amplitudes(robot: Robot) -> np.ndarray:
    """E0 of T1/T2 per axis (rad), inside the position and velocity limits (module rule).

    Parameters
    ----------
    robot : Robot
        The robot, for its ranges and velocity limits.

    Returns
    -------
    numpy.ndarray
        (n,) amplitudes; 0.2 rad on every axis of the TX40.
    """
    home, limits = home_posture(robot), robot.q_limits
    room = np.minimum(home - limits[:, 0], limits[:, 1] - home)
    omega = 2.0 * np.pi * np.array(study_frequencies(robot.n))
    by_speed = VELOCITY_FRACTION * robot.qd_max / omega
    return np.minimum(np.minimum(PAPER_AMPLITUDE, ROOM_FRACTION * room), by_speed)


def collision_amplitudes(robot: Robot) -> np.ndarray:
    """Collision amplitude per axis (N·m): 1 N·m, or 2 % of ``tau_max`` when smaller.

    Parameters
    ----------
    robot : Robot
        The robot, for its torque limits.

    Returns
    -------
    numpy.ndarray
        (n,) amplitudes; 1 N·m on every axis of the TX40 (no torque limits).
    """
    tau_max = np.array([joint.tau_max for joint in robot.joints], dtype=float)
    return np.minimum(PAPER_COLLISION, COLLISION_FRACTION * tau_max)


def study_defaults(robot: Robot) -> dict[str, list[float]]:
    """The defaults of this module for ``robot``, as plain lists (for ``robots --json``).

    Parameters
    ----------
    robot : Robot
        The robot.

    Returns
    -------
    dict
        ``home`` (rad), ``trajectory_amplitude`` (rad), ``trajectory_frequency`` (Hz),
        ``collision_amplitude`` (N·m), each per axis.
    """
    return {
        "home": home_posture(robot).tolist(),
        "trajectory_amplitude": study_amplitudes(robot).tolist(),
        "trajectory_frequency": list(study_frequencies(robot.n)),
        "collision_amplitude": collision_amplitudes(robot).tolist(),
    }
