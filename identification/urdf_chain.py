"""A URDF tree as the project's serial chain: fixed placements and joint axes on z.

The chain runs from the root link to a tip link. Its movable joints become the robot's joints;
every other joint is held at q = 0: fixed joints, and movable joints off the chain (fingers, a
head, another arm), as Pinocchio's ``buildReducedModel`` locks them. Each link is carried by the
nearest chain joint above it and its inertial block is moved into that joint's body frame and
summed, as Pinocchio merges the bodies of fixed joints; links above the first chain joint belong
to the fixed base and do not enter the dynamics.

Each joint's body frame is its URDF child-link frame turned by the rotation A that takes z onto
the joint's unit axis a (the smallest such rotation; a half turn about x when a = −z), so that
rotating the body frame about its z by q is rotating the link about a by q: the sign of q is
the URDF's.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from identification.geometry import transform_inertial
from identification.robot import ElasticData, Joint, Robot
from identification.urdf import UrdfError, UrdfJoint, UrdfTree

CHAIN_KINDS = ("revolute", "continuous")
CONTINUOUS_RANGE = np.pi
"""Default position range ±π (rad) of a continuous joint, which has no limits of its own."""
DEFAULT_GRAVITY = (0.0, 0.0, -9.81)
"""Gravity (m/s²) in the root-link frame: URDF has no gravity, ROS's convention is z up."""


def rotation_from_z_to(axis: np.ndarray) -> np.ndarray:
    """The smallest rotation taking the z axis onto a unit ``axis``.

    Parameters
    ----------
    axis : numpy.ndarray
        (3,) unit vector.

    Returns
    -------
    numpy.ndarray
        (3, 3) rotation R with R e_z = axis; the identity for +z and a half turn about x
        for −z.
    """
    cosine = float(axis[2])
    if cosine > 1.0 - 1e-15:
        return np.eye(3)
    if cosine < -1.0 + 1e-15:
        return np.diag([1.0, -1.0, -1.0])
    v = np.cross([0.0, 0.0, 1.0], axis)
    skew = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return np.eye(3) + skew + skew @ skew / (1.0 + cosine)


def homogeneous(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """The (4, 4) homogeneous transform of a placement.

    Parameters
    ----------
    rotation : numpy.ndarray
        (3, 3) rotation.
    translation : numpy.ndarray
        (3,) translation (m).

    Returns
    -------
    numpy.ndarray
        (4, 4) transform.
    """
    transform = np.eye(4)
    transform[:3, :3], transform[:3, 3] = rotation, translation
    return transform


def relative(parent: np.ndarray, child: np.ndarray) -> np.ndarray:
    """Placement of frame ``child`` in frame ``parent``, both given in a common frame.

    Parameters
    ----------
    parent, child : numpy.ndarray
        (4, 4) homogeneous transforms in the common frame.

    Returns
    -------
    numpy.ndarray
        (4, 4) transform parent⁻¹ · child.
    """
    rotation = parent[:3, :3].T
    return homogeneous(rotation @ child[:3, :3], rotation @ (child[:3, 3] - parent[:3, 3]))


def chain_to_tip(tree: UrdfTree, tip: str | None) -> tuple[list[UrdfJoint], str]:
    """The movable joints from the root link to ``tip``, and the tip link.

    Parameters
    ----------
    tree : UrdfTree
        The URDF tree.
    tip : str or None
        The tip link; None for the unique chain of movable joints.

    Returns
    -------
    joints : list of UrdfJoint
        The chain's movable joints, base first.
    tip : str
        The tip link (the child of the last movable joint when ``tip`` is None).

    Raises
    ------
    UrdfError
        When ``tip`` is not a link of the file; when, without ``tip``, the movable joints
        branch (the message lists the candidate tips); when the chain has no movable joint, or
        a prismatic, floating, planar or mimic joint.
    """
    if tip is None:
        tip = unique_tip(tree)
    elif tip not in tree.links:
        raise UrdfError(
            str(tree.path),
            f"tip link {tip!r} is not a link of the file (links: {', '.join(tree.links)})",
            field="tip",
        )
    chain = [joint for joint in tree.path_from_root(tip) if joint.movable]
    for joint in chain:
        if joint.kind not in CHAIN_KINDS:
            raise UrdfError(
                str(tree.path),
                f"{joint.kind} joints are not supported on the chain (only revolute and "
                f"continuous); choose a tip before it",
                joint=joint.name,
                field="type",
            )
        if joint.mimic is not None:
            raise UrdfError(
                str(tree.path),
                f"mimics joint {joint.mimic!r}: mimic joints are not supported on the chain",
                joint=joint.name,
                field="mimic",
            )
    if not chain:
        raise UrdfError(
            str(tree.path), f"no movable joint between the root and link {tip!r}", field="tip"
        )
    return chain, tip


def _moves_below(tree: UrdfTree, link: str) -> bool:
    return any(joint.movable or _moves_below(tree, joint.child) for joint in tree.children(link))


def _leaves_below(tree: UrdfTree, link: str) -> list[str]:
    children = tree.children(link)
    if not children:
        return [link]
    return [leaf for joint in children for leaf in _leaves_below(tree, joint.child)]


def unique_tip(tree: UrdfTree) -> str:
    """The tip of the unique chain of movable joints: the child link of its last movable joint.

    Parameters
    ----------
    tree : UrdfTree
        The URDF tree.

    Returns
    -------
    str
        The tip link.

    Raises
    ------
    UrdfError
        When the movable joints branch; the message names the branching link and lists the
        candidate tips (the leaf links of each branch, and the branching link itself).
    """
    link, tip = tree.root, tree.root
    while True:
        branches = [
            joint
            for joint in tree.children(link)
            if joint.movable or _moves_below(tree, joint.child)
        ]
        if not branches:
            return tip
        if len(branches) > 1:
            candidates = [leaf for joint in branches for leaf in _leaves_below(tree, joint.child)]
            raise UrdfError(
                str(tree.path),
                f"the movable joints branch at link {link!r} (joints "
                f"{', '.join(joint.name for joint in branches)}): give a tip link, one of "
                f"{', '.join(candidates)}, or {link!r} to stop before the branch",
                field="tip",
            )
        link = branches[0].child
        if branches[0].movable:
            tip = link


def frames_at_zero(tree: UrdfTree) -> dict[str, np.ndarray]:
    """Every link frame in the root-link frame with all joints at 0.

    Parameters
    ----------
    tree : UrdfTree
        The URDF tree.

    Returns
    -------
    dict of str to numpy.ndarray
        (4, 4) transforms by link name.
    """
    frames = {tree.root: np.eye(4)}
    pending = [tree.root]
    while pending:
        link = pending.pop()
        for joint in tree.children(link):
            frames[joint.child] = frames[link] @ homogeneous(joint.rotation, joint.translation)
            pending.append(joint.child)
    return frames


def carriers(tree: UrdfTree, chain: list[UrdfJoint]) -> dict[str, int]:
    """The chain joint that carries each link: the nearest chain joint on its path to the root.

    Parameters
    ----------
    tree : UrdfTree
        The URDF tree.
    chain : list of UrdfJoint
        The chain's movable joints.

    Returns
    -------
    dict of str to int
        Index in ``chain`` by link name; −1 for links of the fixed base.
    """
    index = {joint.name: j for j, joint in enumerate(chain)}
    result = {}
    for name in tree.links:
        carrier, link = -1, name
        while link_joint := tree.joints.get(link):
            if link_joint.name in index:
                carrier = index[link_joint.name]
                break
            link = link_joint.parent
        result[name] = carrier
    return result


def body_inertials(
    tree: UrdfTree, chain: list[UrdfJoint], bodies: list[np.ndarray]
) -> list[np.ndarray]:
    """Standard parameters of each chain joint's body: its links' inertials moved and summed.

    Parameters
    ----------
    tree : UrdfTree
        The URDF tree.
    chain : list of UrdfJoint
        The chain's movable joints.
    bodies : list of numpy.ndarray
        (4, 4) body frame of each chain joint in the root frame, joints at 0.

    Returns
    -------
    list of numpy.ndarray
        (10,) ``XX … M`` per joint, about its body frame's origin, in its axes.

    Raises
    ------
    UrdfError
        When no link of a joint's body has an ``<inertial>``.
    """
    frames = frames_at_zero(tree)
    owner = carriers(tree, chain)
    totals = [np.zeros(10) for _ in chain]
    described = [[] for _ in chain]
    for name, link in tree.links.items():
        j = owner[name]
        if j < 0 or link.inertial is None:
            continue
        placement = relative(bodies[j], frames[name])
        totals[j] += transform_inertial(link.inertial, placement[:3, :3], placement[:3, 3])
        described[j].append(name)
    for j, joint in enumerate(chain):
        if not described[j]:
            links = [name for name, carrier in owner.items() if carrier == j]
            raise UrdfError(
                str(tree.path),
                f"the body it moves (links {', '.join(links)}) has no <inertial>: "
                "give the moving links their mass and inertia",
                joint=joint.name,
                field="inertial",
            )
    return totals


def _limits(tree: UrdfTree, joint: UrdfJoint, override: Mapping[str, Any]) -> dict[str, Any]:
    q_min = override.get("q_min", joint.lower if joint.kind == "revolute" else -CONTINUOUS_RANGE)
    q_max = override.get("q_max", joint.upper if joint.kind == "revolute" else CONTINUOUS_RANGE)
    for key, value in (("limit/lower", q_min), ("limit/upper", q_max)):
        if value is None:
            raise UrdfError(
                str(tree.path),
                "a revolute joint needs position limits (or q_min, q_max in the robot file)",
                joint=joint.name,
                field=key,
            )
    if not q_min < q_max:
        raise UrdfError(
            str(tree.path), f"range [{q_min}, {q_max}] is empty", joint=joint.name, field="limit"
        )
    limits = {"q_limits": (float(q_min), float(q_max))}
    for key, urdf_key, value in (
        ("qd_max", "limit/velocity", joint.velocity),
        ("tau_max", "limit/effort", joint.effort),
    ):
        value = override.get(key, value)
        if value is None or value == 0.0:
            value = np.inf  # URDF writes 0 for "not given" as often as it omits the attribute
        if value < 0.0:
            raise UrdfError(
                str(tree.path), f"value {value} is negative", joint=joint.name, field=urdf_key
            )
        limits[key] = float(value)
    return limits


def robot_from_tree(
    tree: UrdfTree,
    *,
    tip: str | None = None,
    overrides: Mapping[str, Mapping[str, Any]] | None = None,
    name: str | None = None,
    pid_gains: Mapping[str, np.ndarray] | None = None,
) -> Robot:
    """Build the robot of the chain from the root link to ``tip``.

    Parameters
    ----------
    tree : UrdfTree
        The URDF tree (:func:`identification.urdf.read_urdf`).
    tip : str, optional
        The tip link; by default the end of the unique chain of movable joints.
    overrides : mapping, optional
        Per joint name, values a URDF does not hold or that replace its own: ``Ia``, ``Fv``,
        ``Fs``, ``q_min``, ``q_max``, ``qd_max``, ``tau_max`` (SI units) and ``elastic``
        (an :class:`~identification.robot.ElasticData`). Without them: ``Ia`` = 0, ``Fv`` and
        ``Fs`` from ``<dynamics damping friction>`` (0 when absent), the limits from
        ``<limit>`` (±π for a continuous joint, no velocity or torque limit when absent).
    name : str, optional
        Robot name; the URDF's ``<robot name>`` by default.
    pid_gains : mapping, optional
        Per-axis PID gains (``kp``, ``ki``, ``kd`` arrays).

    Returns
    -------
    Robot
        Joints named as in the URDF, base frame = root-link frame, gravity
        :data:`DEFAULT_GRAVITY`, ``source`` and ``urdf`` the URDF file.

    Raises
    ------
    UrdfError
        From :func:`chain_to_tip` and :func:`body_inertials`; when ``overrides`` names a joint
        that is not on the chain; when a revolute joint has no position limits, a range is
        empty or a limit is negative.
    """
    overrides = dict(overrides or {})
    chain, tip = chain_to_tip(tree, tip)
    unknown = sorted(set(overrides) - {joint.name for joint in chain})
    if unknown:
        raise UrdfError(
            str(tree.path),
            f"is not a joint of the chain to {tip!r} ({', '.join(joint.name for joint in chain)})",
            joint=unknown[0],
        )
    frames = frames_at_zero(tree)
    bodies = [
        frames[joint.child] @ homogeneous(rotation_from_z_to(joint.axis), np.zeros(3))
        for joint in chain
    ]
    inertials = body_inertials(tree, chain, bodies)
    joints = []
    for j, joint in enumerate(chain):
        override = overrides.get(joint.name, {})
        placement = relative(bodies[j - 1] if j else np.eye(4), bodies[j])
        elastic: ElasticData | None = override.get("elastic")
        joints.append(
            Joint(
                name=joint.name,
                rotation=placement[:3, :3],
                translation=placement[:3, 3],
                inertial=inertials[j],
                Ia=float(override.get("Ia", 0.0)),
                Fv=float(override.get("Fv", joint.damping)),
                Fs=float(override.get("Fs", joint.friction)),
                dh=None,
                elastic=elastic,
                **_limits(tree, joint, override),
            )
        )
    return Robot(
        name=tree.name if name is None else name,
        joints=tuple(joints),
        gravity=np.array(DEFAULT_GRAVITY),
        base_rotation=np.eye(3),
        base_translation=np.zeros(3),
        source=tree.path,
        pid_gains=dict(pid_gains or {}),
        tip=tip,
        urdf=tree.path,
    )


def read_urdf_robot(path, *, tip: str | None = None) -> Robot:
    """Read a URDF file and build the robot of its chain to ``tip``.

    Parameters
    ----------
    path : str or pathlib.Path
        The URDF file.
    tip : str, optional
        The tip link; by default the end of the unique chain of movable joints.

    Returns
    -------
    Robot
        The robot (see :func:`robot_from_tree` for the values a URDF does not hold).

    Raises
    ------
    UrdfError
        On a bad file or chain (see :func:`identification.urdf.read_urdf` and
        :func:`robot_from_tree`).
    """
    from identification.urdf import read_urdf

    return robot_from_tree(read_urdf(path), tip=tip)
