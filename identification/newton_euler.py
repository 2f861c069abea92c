"""Symbolic recursive Newton–Euler algorithm on a chain of placements (CasADi SX).

The recursion of Khalil & Dombre ([15], ch. 9), written with the standard inertial parameters
about each body frame's origin so that the joint torques are linear in them, which makes the
inverse dynamic model a linear regression (5). Joint j rotates about the z axis of its body
frame; the body frame sits in the previous one at the fixed placement (R_j, p_j) of the robot.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from identification.robot import Robot

Z_AXIS = ca.DM([0.0, 0.0, 1.0])


def _rotation_z(angle: ca.SX) -> ca.SX:
    c, s = ca.cos(angle), ca.sin(angle)
    rotation = ca.SX.eye(3)
    rotation[0, 0], rotation[0, 1], rotation[1, 0], rotation[1, 1] = c, -s, s, c
    return rotation


def _inertia_tensor(inertial: ca.SX) -> ca.SX:
    xx, xy, xz, yy, yz, zz = (inertial[i] for i in range(6))
    return ca.vertcat(ca.horzcat(xx, xy, xz), ca.horzcat(xy, yy, yz), ca.horzcat(xz, yz, zz))


def link_torques(
    robot: Robot,
    q: ca.SX,
    qd: ca.SX,
    qdd: ca.SX,
    inertial: ca.SX,
    gravity: ca.SX | np.ndarray,
) -> ca.SX:
    """Joint torques that the links alone need: M(q) q̈ + C(q, q̇) q̇ + G(q) of (1)/(2).

    Rotor inertias and friction are not included (they are diagonal drive terms).

    Parameters
    ----------
    robot : Robot
        The chain (placements only are used).
    q, qd, qdd : casadi.SX
        (n,) joint positions (rad), velocities (rad/s), accelerations (rad/s²).
    inertial : casadi.SX
        (10 n,) standard inertial parameters ``XX … M`` of every link, joint by joint.
    gravity : casadi.SX or numpy.ndarray
        (3,) gravity acceleration in the base frame (m/s²); zero to leave gravity out.

    Returns
    -------
    casadi.SX
        (n,) joint torques (N·m).
    """
    n = robot.n
    omega = ca.SX.zeros(3)
    omega_dot = ca.SX.zeros(3)
    # A base accelerating upwards at −g is equivalent to gravity acting on every link.
    accel = -ca.SX(gravity)
    rotations, translations, forces, moments = [], [], [], []
    for j, joint in enumerate(robot.joints):
        rotation = ca.SX(joint.rotation) @ _rotation_z(q[j])
        p = ca.SX(joint.translation)
        accel = rotation.T @ (accel + ca.cross(omega_dot, p) + ca.cross(omega, ca.cross(omega, p)))
        omega_parent = rotation.T @ omega
        omega = omega_parent + qd[j] * Z_AXIS
        omega_dot = (
            rotation.T @ omega_dot + qdd[j] * Z_AXIS + ca.cross(omega_parent, qd[j] * Z_AXIS)
        )
        params = inertial[10 * j : 10 * j + 10]
        tensor, first_moment, mass = _inertia_tensor(params[:6]), params[6:9], params[9]
        forces.append(
            mass * accel
            + ca.cross(omega_dot, first_moment)
            + ca.cross(omega, ca.cross(omega, first_moment))
        )
        moments.append(
            tensor @ omega_dot + ca.cross(first_moment, accel) + ca.cross(omega, tensor @ omega)
        )
        rotations.append(rotation)
        translations.append(p)
    torques = [None] * n
    force, moment = ca.SX.zeros(3), ca.SX.zeros(3)
    for j in reversed(range(n)):
        if j + 1 < n:
            child_force = rotations[j + 1] @ force
            moment = rotations[j + 1] @ moment + ca.cross(translations[j + 1], child_force)
            force = child_force
        force = forces[j] + force
        moment = moments[j] + moment
        torques[j] = moment[2]
    return ca.vertcat(*torques)
