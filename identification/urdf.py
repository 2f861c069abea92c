"""Reading URDF files into a checked kinematic tree (links, joints, inertials).

The XML is parsed by `yourdfpy <https://github.com/clemense/yourdfpy>`_ without meshes and
without its scene graph (neither is needed for the dynamics, and meshes are usually absent);
the document is first parsed strictly, because yourdfpy falls back to a recovering parser that
would accept a truncated file. Everything yourdfpy leaves unchecked is checked here and every
rejection raises :class:`UrdfError` naming the file, the link or joint and the field.

The tree keeps URDF's own frames: :func:`identification.urdf_chain.robot_from_tree` turns it into
the project's chain of fixed placements and z axes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from filters.errors import ConfigError
from identification.geometry import inertial_from_com, physical_inconsistency
from identification.robot_file import RobotFileError

JointKind = Literal["revolute", "continuous", "prismatic", "fixed", "floating", "planar"]
JOINT_KINDS = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")


class UrdfError(RobotFileError):
    """A URDF file is malformed or describes a robot the workbench cannot model.

    The message is prefixed by where the problem is: ``PATH, link L, field 'F': MESSAGE`` (or
    ``joint J``).

    Parameters
    ----------
    path : str
        The URDF file.
    message : str
        What is wrong and what is accepted.
    link : str, optional
        The link concerned, when there is one.
    joint : str, optional
        The joint concerned, when there is one.
    field : str, optional
        The offending element or attribute, e.g. ``"inertial/mass"``.

    Attributes
    ----------
    path : str
        The URDF file.
    link, joint, field : str or None
        Where the problem is.
    """

    def __init__(
        self,
        path: str,
        message: str,
        *,
        link: str | None = None,
        joint: str | None = None,
        field: str | None = None,
    ):
        self.path, self.link, self.joint, self.field = path, link, joint, field
        where = path
        if link is not None:
            where += f", link {link!r}"
        if joint is not None:
            where += f", joint {joint!r}"
        if field is not None:
            where += f", field {field!r}"
        ConfigError.__init__(self, f"{where}: {message}")


@dataclass(frozen=True)
class UrdfLink:
    """One URDF link and its inertial block, expressed in the link frame.

    Parameters
    ----------
    name : str
        Link name.
    inertial : numpy.ndarray or None
        (10,) standard parameters ``XX … M`` about the link frame's origin, in its axes; None
        when the link has no ``<inertial>``.
    """

    name: str
    inertial: np.ndarray | None


@dataclass(frozen=True)
class UrdfJoint:
    """One URDF joint.

    Parameters
    ----------
    name : str
        Joint name.
    kind : str
        ``revolute``, ``continuous``, ``prismatic``, ``fixed``, ``floating`` or ``planar``.
    parent, child : str
        Link names.
    rotation : numpy.ndarray
        (3, 3) rotation of the child link frame in the parent link frame at q = 0 (from the
        joint's ``<origin rpy>``).
    translation : numpy.ndarray
        (3,) origin of the child link frame in the parent link frame (m).
    axis : numpy.ndarray
        (3,) unit joint axis in the child link frame.
    lower, upper : float or None
        Position limits (rad) when given.
    velocity, effort : float or None
        Velocity (rad/s) and effort (N·m) limits when given.
    damping, friction : float
        ``<dynamics>`` viscous damping (N·m·s/rad) and Coulomb friction (N·m); 0 when absent.
    mimic : str or None
        The joint this one mimics, when it is a mimic joint.
    """

    name: str
    kind: JointKind
    parent: str
    child: str
    rotation: np.ndarray
    translation: np.ndarray
    axis: np.ndarray
    lower: float | None
    upper: float | None
    velocity: float | None
    effort: float | None
    damping: float
    friction: float
    mimic: str | None

    @property
    def movable(self) -> bool:
        """True for every kind but ``fixed``."""
        return self.kind != "fixed"


@dataclass(frozen=True)
class UrdfTree:
    """The checked kinematic tree of a URDF file.

    Parameters
    ----------
    path : pathlib.Path
        The file.
    name : str
        The ``<robot name>``.
    root : str
        The root link (the one no joint moves).
    links : dict of str to UrdfLink
        Links by name.
    joints : dict of str to UrdfJoint
        Joints by the name of their child link (each link has at most one parent joint).
    """

    path: Path
    name: str
    root: str
    links: dict[str, UrdfLink]
    joints: dict[str, UrdfJoint]

    def children(self, link: str) -> list[UrdfJoint]:
        """Joints whose parent is ``link``, in file order.

        Parameters
        ----------
        link : str
            A link name.

        Returns
        -------
        list of UrdfJoint
            The child joints.
        """
        return [joint for joint in self.joints.values() if joint.parent == link]

    def path_from_root(self, link: str) -> list[UrdfJoint]:
        """Joints from the root link down to ``link``.

        Parameters
        ----------
        link : str
            A link name.

        Returns
        -------
        list of UrdfJoint
            The joints, the root's child joint first; empty for the root itself.
        """
        path = []
        while link in self.joints:
            joint = self.joints[link]
            path.append(joint)
            link = joint.parent
        return path[::-1]


def read_urdf(path: str | Path) -> UrdfTree:
    """Read and check a URDF file (no meshes are loaded).

    Parameters
    ----------
    path : str or pathlib.Path
        The URDF file.

    Returns
    -------
    UrdfTree
        The links, joints and root of the file.

    Raises
    ------
    UrdfError
        When the file cannot be read or is not well-formed XML; when a joint has an unknown
        type, a missing parent or child, a zero axis or a bad number; when a link has two parent
        joints, the joints form a loop or the tree has more than one root; when an inertial
        block is incomplete, has a negative mass, a zero mass with a non-zero inertia, or an
        inertia that is not positive semi-definite or violates the triangle inequality.
    """
    path = Path(path)
    root_element = _strict_xml(path)
    try:
        import yourdfpy
    except ImportError as error:  # pragma: no cover - a declared dependency
        raise UrdfError(str(path), "reading URDF files needs the 'yourdfpy' package") from error
    if root_element.tag != "robot":
        raise UrdfError(str(path), f"the root element is <{root_element.tag}>, not <robot>")
    try:
        model = yourdfpy.URDF(
            robot=yourdfpy.URDF._parse_robot(xml_element=root_element),
            build_scene_graph=False,
            build_collision_scene_graph=False,
            load_meshes=False,
            load_collision_meshes=False,
        )
    except (KeyError, AttributeError, ValueError, TypeError) as error:
        raise UrdfError(str(path), f"is not a valid URDF document ({error!r})") from error
    reader = _Reader(str(path))
    links = {link.name: reader.link(link) for link in model.robot.links}
    joints = [reader.joint(joint, links) for joint in model.robot.joints]
    by_child: dict[str, UrdfJoint] = {}
    for joint in joints:
        if joint.child in by_child:
            raise UrdfError(
                str(path),
                f"has two parent joints ({by_child[joint.child].name!r}, {joint.name!r}): "
                "a URDF must be a tree",
                link=joint.child,
            )
        by_child[joint.child] = joint
    root = reader.root(links, by_child)
    return UrdfTree(path=path, name=str(model.robot.name), root=root, links=links, joints=by_child)


def _strict_xml(path: Path):
    from lxml import etree

    try:
        return etree.parse(str(path), parser=etree.XMLParser(remove_comments=True)).getroot()
    except OSError as error:
        raise UrdfError(str(path), f"cannot be read ({error})") from error
    except etree.XMLSyntaxError as error:
        raise UrdfError(str(path), f"is not well-formed XML ({error})") from error


def _float(value) -> float | None:
    return None if value is None else float(value)


class _Reader:
    """Converters of yourdfpy's records that raise :class:`UrdfError` with the place."""

    def __init__(self, path: str):
        self.path = path

    def fail(self, message: str, **where):
        raise UrdfError(self.path, message, **where)

    def number(self, value, *, default=None, **where) -> float | None:
        if value is None:
            return default
        try:
            number = float(value)
        except (TypeError, ValueError):
            self.fail(f"value {value!r} is not a number", **where)
        if not math.isfinite(number):
            self.fail(f"value {value!r} is not finite", **where)
        return number

    def link(self, link) -> UrdfLink:
        inertial = link.inertial
        if inertial is None:
            return UrdfLink(link.name, None)
        if inertial.mass is None:
            self.fail("<inertial> has no <mass>", link=link.name, field="inertial/mass")
        if inertial.inertia is None:
            self.fail("<inertial> has no <inertia>", link=link.name, field="inertial/inertia")
        mass = self.number(inertial.mass, link=link.name, field="inertial/mass")
        try:
            tensor = np.asarray(inertial.inertia, dtype=float)
        except ValueError:
            self.fail(
                f"entries {inertial.inertia.tolist()} are not numbers",
                link=link.name,
                field="inertial/inertia",
            )
        if not np.all(np.isfinite(tensor)):
            self.fail("entries are not finite", link=link.name, field="inertial/inertia")
        if mass < 0.0:
            self.fail(f"mass {mass} is negative", link=link.name, field="inertial/mass")
        if mass == 0.0 and np.any(tensor != 0.0):
            self.fail(
                "mass is zero but the inertia is not: give the link's mass",
                link=link.name,
                field="inertial/mass",
            )
        origin = np.eye(4) if inertial.origin is None else np.asarray(inertial.origin, float)
        rotation, com = origin[:3, :3], origin[:3, 3]
        values = inertial_from_com(mass, com, rotation @ tensor @ rotation.T)
        problem = physical_inconsistency(values, tolerance=1e-9)
        if problem is not None:
            self.fail(
                f"physically impossible inertia: {problem}",
                link=link.name,
                field="inertial/inertia",
            )
        return UrdfLink(link.name, values)

    def joint(self, joint, links) -> UrdfJoint:
        where = {"joint": joint.name}
        if joint.type not in JOINT_KINDS:
            self.fail(f"type {joint.type!r} is not one of {', '.join(JOINT_KINDS)}", **where)
        for role in ("parent", "child"):
            link = getattr(joint, role)
            if link is None or link not in links:
                self.fail(f"{role} link {link!r} is not a <link> of the file", field=role, **where)
        origin = np.eye(4) if joint.origin is None else np.asarray(joint.origin, dtype=float)
        if not np.all(np.isfinite(origin)):
            self.fail("origin is not finite", field="origin", **where)
        axis = np.asarray(joint.axis, dtype=float)
        norm = float(np.linalg.norm(axis))
        if joint.type != "fixed" and not (math.isfinite(norm) and norm > 1e-12):
            self.fail(f"axis {axis.tolist()} has no direction", field="axis", **where)
        limit, dynamics = joint.limit, joint.dynamics
        values = {
            key: self.number(getattr(limit, key, None), field=f"limit/{key}", **where)
            for key in ("lower", "upper", "velocity", "effort")
        }
        friction = {
            key: self.number(
                getattr(dynamics, key, None), default=0.0, field=f"dynamics/{key}", **where
            )
            for key in ("damping", "friction")
        }
        for key, value in friction.items():
            if value < 0.0:
                self.fail(f"value {value} is negative", field=f"dynamics/{key}", **where)
        return UrdfJoint(
            name=joint.name,
            kind=joint.type,
            parent=joint.parent,
            child=joint.child,
            rotation=origin[:3, :3],
            translation=origin[:3, 3],
            axis=axis / norm if norm > 0 else axis,
            lower=values["lower"],
            upper=values["upper"],
            velocity=values["velocity"],
            effort=values["effort"],
            damping=friction["damping"],
            friction=friction["friction"],
            mimic=None if joint.mimic is None else str(joint.mimic.joint),
        )

    def root(self, links, by_child) -> str:
        roots = [name for name in links if name not in by_child]
        if not roots:
            self.fail("every link has a parent joint: the joints form a loop")
        if len(roots) > 1:
            self.fail(f"has several root links ({', '.join(roots)}): a URDF must be one tree")
        for name in links:
            seen, link = set(), name
            while link in by_child:
                if link in seen:
                    self.fail("the joints form a loop", link=link, joint=by_child[link].name)
                seen.add(link)
                link = by_child[link].parent
        return roots[0]
