"""Rigid-body geometry of robot descriptions: DH rows to placements, inertial-parameter transforms.

All functions are plain numpy and act on one joint or one link at a time. The inertial
parameters are Khalil's standard ones, ``XX XY XZ YY YZ ZZ MX MY MZ M`` about a frame's origin.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from identification.robot import DHRow


def exact_cos_sin(angle: float) -> tuple[float, float]:
    """cos and sin of ``angle``, exactly 0 and ±1 at the multiples of π/2.

    A table's α = π/2 gives ``np.cos`` = 6.1e-17, not 0: a zero that is not one leaves every
    product with it in the symbolic model and its generated code (a rounding-level term each,
    numerically meaningless, which costs time at every evaluation).

    Parameters
    ----------
    angle : float
        Angle (rad).

    Returns
    -------
    tuple of float
        (cos, sin), each set to exactly 0 when below 1e-15 in magnitude (the other then ±1).
    """
    c, s = float(np.cos(angle)), float(np.sin(angle))
    if abs(c) < 1e-15:
        return 0.0, float(np.sign(s))
    if abs(s) < 1e-15:
        return float(np.sign(c)), 0.0
    return c, s


def rotation_about_x(angle: float) -> np.ndarray:
    """Rotation by ``angle`` about the x axis.

    Parameters
    ----------
    angle : float
        Rotation angle (rad).

    Returns
    -------
    numpy.ndarray
        (3, 3) rotation matrix.
    """
    c, s = exact_cos_sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rotation_about_z(angle: float) -> np.ndarray:
    """Rotation by ``angle`` about the z axis.

    Parameters
    ----------
    angle : float
        Rotation angle (rad).

    Returns
    -------
    numpy.ndarray
        (3, 3) rotation matrix.
    """
    c, s = exact_cos_sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rotation_from_rpy(rpy: Sequence[float]) -> np.ndarray:
    """Rotation Rz(yaw) Ry(pitch) Rx(roll) from roll, pitch and yaw angles.

    Parameters
    ----------
    rpy : sequence of float
        ``(roll, pitch, yaw)`` (rad).

    Returns
    -------
    numpy.ndarray
        (3, 3) rotation matrix.
    """
    roll, pitch, yaw = rpy
    cp, sp = exact_cos_sin(pitch)
    about_y = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    return rotation_about_z(yaw) @ about_y @ rotation_about_x(roll)


def placement_from_modified_dh(row: DHRow) -> tuple[np.ndarray, np.ndarray]:
    """Placement of frame j in frame j−1 at q_j = 0, modified DH (Khalil & Dombre, [15]).

    Frame j is reached by Rot(x, α_j) Trans(x, d_j) Rot(z, θ_j) Trans(z, r_j); the joint then
    rotates about the z axis of frame j, so frame j is the link's body frame itself.

    Parameters
    ----------
    row : DHRow
        The table row of joint j.

    Returns
    -------
    rotation : numpy.ndarray
        (3, 3) rotation of frame j in frame j−1.
    translation : numpy.ndarray
        (3,) origin of frame j in frame j−1 (m).
    """
    rot_x = rotation_about_x(row.alpha)
    rotation = rot_x @ rotation_about_z(row.theta)
    translation = np.array([row.length, 0.0, 0.0]) + rot_x @ np.array([0.0, 0.0, row.offset])
    return rotation, translation


def link_frame_in_body_frame(row: DHRow) -> tuple[np.ndarray, np.ndarray]:
    """Placement of a standard-DH link frame j in the body frame of joint j.

    In standard DH the joint j rotates about z_{j−1}; the body frame of joint j is frame j−1
    turned by q_j, and link frame j follows it by Rot(z, θ_j) Trans(z, d_j) Trans(x, a_j)
    Rot(x, α_j).

    Parameters
    ----------
    row : DHRow
        The table row of joint j.

    Returns
    -------
    rotation : numpy.ndarray
        (3, 3) rotation of link frame j in the body frame of joint j.
    translation : numpy.ndarray
        (3,) origin of link frame j in the body frame of joint j (m).
    """
    rot_z = rotation_about_z(row.theta)
    rotation = rot_z @ rotation_about_x(row.alpha)
    translation = np.array([0.0, 0.0, row.offset]) + rot_z @ np.array([row.length, 0.0, 0.0])
    return rotation, translation


def placements_from_standard_dh(
    rows: Sequence[DHRow],
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Body-frame placements of a standard-DH chain.

    The body frame of joint 1 is frame 0; the body frame of joint j > 1 sits in the body frame
    of joint j−1 where link frame j−1 does (:func:`link_frame_in_body_frame` of row j−1).

    Parameters
    ----------
    rows : sequence of DHRow
        The standard-DH table, joint 1 first.

    Returns
    -------
    list of tuple of numpy.ndarray
        Per joint, the (3, 3) rotation and the (3,) translation (m) of its body frame in the
        previous one.
    """
    placements = [(np.eye(3), np.zeros(3))]
    placements += [link_frame_in_body_frame(row) for row in rows[:-1]]
    return placements


def inertial_from_com(mass: float, com: Sequence[float], inertia_com: np.ndarray) -> np.ndarray:
    """Standard parameters about a frame's origin from mass, centre of mass and inertia about it.

    Parallel-axis theorem: J_O = I_c + m (|c|² 1 − c cᵀ); first moment m c.

    Parameters
    ----------
    mass : float
        Link mass (kg).
    com : sequence of float
        (3,) centre of mass in the frame (m).
    inertia_com : numpy.ndarray
        (3, 3) inertia tensor about the centre of mass, in the frame's axes (kg·m²).

    Returns
    -------
    numpy.ndarray
        (10,) ``XX XY XZ YY YZ ZZ MX MY MZ M``.
    """
    c = np.asarray(com, dtype=float)
    inertia_origin = inertia_com + mass * (c @ c * np.eye(3) - np.outer(c, c))
    return np.concatenate([tensor_entries(inertia_origin), mass * c, [mass]])


def tensor_entries(tensor: np.ndarray) -> np.ndarray:
    """The six entries ``XX XY XZ YY YZ ZZ`` of a symmetric (3, 3) tensor.

    Parameters
    ----------
    tensor : numpy.ndarray
        (3, 3) symmetric tensor (kg·m² for an inertia).

    Returns
    -------
    numpy.ndarray
        (6,) entries.
    """
    return tensor[[0, 0, 0, 1, 1, 2], [0, 1, 2, 1, 2, 2]]


def tensor_from_entries(entries: Sequence[float]) -> np.ndarray:
    """Symmetric (3, 3) tensor from its six entries ``XX XY XZ YY YZ ZZ``.

    Parameters
    ----------
    entries : sequence of float
        (6,) entries.

    Returns
    -------
    numpy.ndarray
        (3, 3) symmetric tensor.
    """
    xx, xy, xz, yy, yz, zz = entries
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def transform_inertial(
    inertial: np.ndarray, rotation: np.ndarray, translation: np.ndarray
) -> np.ndarray:
    """Express standard parameters given about frame F about frame B, F placed in B by (R, p).

    With h the first moment in F, J_F the inertia about F's origin: h_B = m p + R h and
    J_B = R J_F Rᵀ + m (|p|² 1 − p pᵀ) + 2 (p·R h) 1 − p (R h)ᵀ − (R h) pᵀ. Valid for m = 0.

    Parameters
    ----------
    inertial : numpy.ndarray
        (10,) ``XX … M`` about the origin of F, in F's axes.
    rotation : numpy.ndarray
        (3, 3) rotation R of F in B.
    translation : numpy.ndarray
        (3,) origin p of F in B (m).

    Returns
    -------
    numpy.ndarray
        (10,) ``XX … M`` about the origin of B, in B's axes.
    """
    mass = inertial[9]
    first_moment = rotation @ inertial[6:9]
    p = np.asarray(translation, dtype=float)
    inertia = (
        rotation @ tensor_from_entries(inertial[:6]) @ rotation.T
        + mass * (p @ p * np.eye(3) - np.outer(p, p))
        + 2.0 * (p @ first_moment) * np.eye(3)
        - np.outer(p, first_moment)
        - np.outer(first_moment, p)
    )
    return np.concatenate([tensor_entries(inertia), mass * p + first_moment, [mass]])


def inertia_about_com(inertial: np.ndarray) -> np.ndarray:
    """(3, 3) inertia about the centre of mass from standard parameters (inverse parallel axis).

    For a massless link the inertia about the origin is returned.

    Parameters
    ----------
    inertial : numpy.ndarray
        (10,) ``XX … M`` about a frame's origin.

    Returns
    -------
    numpy.ndarray
        (3, 3) inertia tensor about the centre of mass, in the frame's axes (kg·m²).
    """
    mass = inertial[9]
    inertia_origin = tensor_from_entries(inertial[:6])
    if mass == 0.0:
        return inertia_origin
    c = inertial[6:9] / mass
    return inertia_origin - mass * (c @ c * np.eye(3) - np.outer(c, c))


def physical_inconsistency(inertial: np.ndarray, *, tolerance: float = 1e-12) -> str | None:
    """Say why standard parameters cannot belong to a rigid body, or return None.

    Checks: a non-negative mass; a zero first moment when the mass is zero; an inertia about the
    centre of mass that is positive semi-definite and whose principal moments satisfy the
    triangle inequality I_a + I_b ≥ I_c.

    Parameters
    ----------
    inertial : numpy.ndarray
        (10,) ``XX … M`` about a frame's origin.
    tolerance : float, optional
        Slack of the moment checks, relative to the largest principal moment (at least 1).

    Returns
    -------
    str or None
        The first check that fails, with its values; None for consistent parameters.
    """
    mass = inertial[9]
    if mass < 0.0:
        return f"mass {mass} is negative"
    if mass == 0.0 and np.any(inertial[6:9] != 0.0):
        return f"first moment {inertial[6:9].tolist()} is non-zero on a massless link"
    moments = np.linalg.eigvalsh(inertia_about_com(inertial))
    slack = tolerance * max(1.0, float(np.max(np.abs(moments))))
    if moments[0] < -slack:
        return f"inertia about the centre of mass has a negative principal moment {moments[0]:.6g}"
    if moments[0] + moments[1] < moments[2] - slack:
        return (
            "principal moments about the centre of mass "
            f"{np.array2string(moments, precision=6)} violate the triangle inequality"
        )
    return None
