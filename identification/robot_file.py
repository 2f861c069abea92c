"""Reading robot description files (TOML) into :class:`~identification.robot.Robot`.

The format, one table per robot and one ``[[joint]]`` array entry per joint::

    name = "tx40"
    convention = "modified"            # or "standard"
    gravity = [0.0, 0.0, -9.81]        # world frame, m/s²
    [base]                             # optional placement of frame 0 in the world
    translation = [0.0, 0.0, 0.32]
    rpy = [0.0, 0.0, 0.0]
    [controller]                       # optional PID gains per axis
    kp = [...]  ki = [...]  kd = [...]
    [[joint]]
    alpha = 0.0  d = 0.0  theta = 0.0  r = 0.0      # modified DH (standard: a alpha d theta)
    XX = ... XY = ... XZ = ... YY = ... YZ = ... ZZ = ... MX = ... MY = ... MZ = ... M = ...
    # or, instead of the ten: mass = ..., com = [x, y, z], inertia_com = [XX, XY, XZ, YY, YZ, ZZ]
    Ia = ...  Fv = ...  Fs = ...
    q_min = ...  q_max = ...  qd_max = ...  tau_max = ...   # rad, rad/s, N·m; the last two optional
    [joint.elastic]                    # optional: K, Fvm, Fsm, Fva, Fsa (then no Fv, Fs above)

Inertial parameters are given in the link frame of the table's convention; on load they are
expressed about the joint's body frame (see :mod:`identification.robot`). Every rejection raises
:class:`RobotFileError` naming the file, the joint and the field.
"""

from __future__ import annotations

import math
import re
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from filters.errors import ConfigError
from identification.geometry import (
    inertial_from_com,
    link_frame_in_body_frame,
    physical_inconsistency,
    placement_from_modified_dh,
    placements_from_standard_dh,
    rotation_from_rpy,
    tensor_from_entries,
    transform_inertial,
)
from identification.robot import INERTIAL_NAMES, DHRow, ElasticData, Joint, Robot

DH_KEYS = {"modified": ("alpha", "d", "theta", "r"), "standard": ("a", "alpha", "d", "theta")}
COM_KEYS = ("mass", "com", "inertia_com")
DRIVE_KEYS = ("Ia", "Fv", "Fs")
LIMIT_KEYS = ("q_min", "q_max")
ROBOT_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_-]*")
"""A robot's name: it names compiled functions, files and FMU identifiers."""

OPTIONAL_JOINT_KEYS = ("name", "qd_max", "tau_max", "elastic")
ELASTIC_KEYS = ("K", "Fvm", "Fsm", "Fva", "Fsa")
ROBOT_KEYS = (
    "name",
    "description",
    "source",
    "convention",
    "gravity",
    "base",
    "controller",
    "joint",
)
BASE_KEYS = ("translation", "rpy")
CONTROLLER_KEYS = ("kp", "ki", "kd")


class RobotFileError(ConfigError):
    """A robot description file is malformed or describes an impossible robot.

    The message is prefixed by where the problem is: ``PATH, joint J, field 'F': MESSAGE``.

    Parameters
    ----------
    path : str
        The file (or ``"<mapping>"`` for in-memory descriptions).
    message : str
        What is wrong and what is accepted.
    joint : str, optional
        The joint concerned, when there is one.
    field : str, optional
        The offending key.

    Attributes
    ----------
    path : str
        The file (or ``"<mapping>"`` for in-memory descriptions).
    joint : str or None
        The joint concerned, when there is one.
    field : str or None
        The offending key.
    """

    def __init__(
        self, path: str, message: str, *, joint: str | None = None, field: str | None = None
    ):
        self.path, self.joint, self.field = path, joint, field
        where = path if joint is None else f"{path}, joint {joint}"
        if field is not None:
            where += f", field {field!r}"
        super().__init__(f"{where}: {message}")


def read_robot_file(path: str | Path, *, tip: str | None = None) -> Robot:
    """Read and check a robot description file.

    Parameters
    ----------
    path : str or pathlib.Path
        A TOML file in the format of this module, or one that names a URDF (``urdf = ...``,
        format of :mod:`identification.urdf_file`).
    tip : str, optional
        For a file that names a URDF, the chain's tip link (replacing the file's ``tip``).

    Returns
    -------
    Robot
        The robot, with ``source`` set to ``path``.

    Raises
    ------
    RobotFileError
        On unreadable TOML, unknown or missing keys, wrong lengths, non-finite numbers or
        physically impossible inertias; the message names the file, the joint and the field.
        For a file that names a URDF, also every error of the URDF
        (:class:`~identification.urdf.UrdfError`); for another file, a ``tip``.
    """
    path = Path(path)
    try:
        with path.open("rb") as stream:
            data = tomllib.load(stream)
    except OSError as error:
        raise RobotFileError(str(path), f"cannot be read ({error.strerror})") from error
    except tomllib.TOMLDecodeError as error:
        raise RobotFileError(str(path), f"is not valid TOML ({error})") from error
    except UnicodeDecodeError as error:
        why = f"byte {error.start} (0x{error.object[error.start]:02x}) is not UTF-8; save as UTF-8"
        raise RobotFileError(str(path), why) from None
    if "urdf" in data:
        from identification.urdf_file import robot_from_urdf_mapping

        return robot_from_urdf_mapping(data, source=path, tip=tip)
    if tip is not None:
        raise RobotFileError(str(path), "a tip link needs a robot file with urdf = ...")
    return robot_from_mapping(data, source=path)


def robot_from_mapping(data: Mapping[str, Any], *, source: Path | None = None) -> Robot:
    """Build a robot from the parsed content of a description file (see :func:`read_robot_file`).

    Parameters
    ----------
    data : mapping
        The parsed TOML document.
    source : pathlib.Path, optional
        The file it was read from, named in error messages and kept as ``Robot.source``.

    Returns
    -------
    Robot
        The robot, its DH rows converted to placements and, for standard DH, its inertial
        parameters moved to the body frames.

    Raises
    ------
    RobotFileError
        On unknown or missing keys, wrong lengths, non-finite numbers or physically impossible
        inertias; the message names the joint and the field.
    """
    reader = _Reader(str(source) if source is not None else "<mapping>")
    reader.check_keys(data, allowed=ROBOT_KEYS, required=("name", "gravity", "joint"))
    if not isinstance(data["name"], str) or ROBOT_NAME.fullmatch(data["name"]) is None:
        reader.fail(
            f"name {data['name']!r}: use letters, digits, '_' and '-', starting with a letter",
            field="name",
        )
    convention = data.get("convention", "modified")
    if convention not in DH_KEYS:
        reader.fail(
            f"convention {convention!r} is not one of 'modified', 'standard'", field="convention"
        )
    joint_tables = data["joint"]
    if not isinstance(joint_tables, list) or not joint_tables:
        reader.fail("must be a non-empty array of [[joint]] tables", field="joint")
    n = len(joint_tables)
    for j, table in enumerate(joint_tables):
        if not isinstance(table, Mapping):
            reader.fail(f"entry {j + 1} is {table!r}, not a [[joint]] table", field="joint")
    names = [str(table.get("name", j + 1)) for j, table in enumerate(joint_tables)]
    rows = [reader.dh_row(table, convention, names[j]) for j, table in enumerate(joint_tables)]
    if convention == "modified":
        placements = [placement_from_modified_dh(row) for row in rows]
    else:
        placements = placements_from_standard_dh(rows)
    joints = []
    for j, table in enumerate(joint_tables):
        inertial = reader.inertial(table, names[j])
        if convention == "standard":
            inertial = transform_inertial(inertial, *link_frame_in_body_frame(rows[j]))
        joints.append(reader.joint(table, names[j], placements[j], inertial, rows[j]))
    base = data.get("base", {})
    reader.check_keys(base, allowed=BASE_KEYS, required=(), context="base")
    return Robot(
        name=str(data["name"]),
        joints=tuple(joints),
        gravity=reader.vector(data, "gravity", 3),
        base_rotation=rotation_from_rpy(
            reader.vector(base, "rpy", 3, default=np.zeros(3), context="base")
        ),
        base_translation=reader.vector(base, "translation", 3, default=np.zeros(3), context="base"),
        source=source,
        pid_gains=reader.controller(data.get("controller", {}), n),
    )


class _Reader:
    """Field readers that raise :class:`RobotFileError` with the file, joint and field."""

    def __init__(self, path: str):
        self.path = path

    def fail(self, message: str, *, joint: str | None = None, field: str | None = None):
        raise RobotFileError(self.path, message, joint=joint, field=field)

    def check_keys(self, table, *, allowed, required, joint=None, context=None):
        if not isinstance(table, Mapping):
            self.fail("must be a table", joint=joint, field=context)
        prefix = f"{context}." if context else ""
        unknown = sorted(set(table) - set(allowed))
        if unknown:
            self.fail(
                f"unknown key; accepted keys are {', '.join(allowed)}",
                joint=joint,
                field=prefix + unknown[0],
            )
        for key in required:
            if key not in table:
                self.fail("missing required key", joint=joint, field=prefix + key)

    def number(self, table, key, *, joint=None, default=None, context=None) -> float:
        field = f"{context}.{key}" if context else key
        if key not in table:
            if default is None:
                self.fail("missing required key", joint=joint, field=field)
            return default
        value = table[key]
        if isinstance(value, bool) or not isinstance(value, int | float):
            self.fail(f"value {value!r} is not a number", joint=joint, field=field)
        if not math.isfinite(value):
            self.fail(f"value {value!r} is not finite", joint=joint, field=field)
        return float(value)

    def vector(self, table, key, length, *, joint=None, default=None, context=None):
        field = f"{context}.{key}" if context else key
        if key not in table:
            if default is None:
                self.fail("missing required key", joint=joint, field=field)
            return np.asarray(default, dtype=float)
        value = table[key]
        if not isinstance(value, list) or len(value) != length:
            self.fail(
                f"value {value!r} must be a list of {length} numbers", joint=joint, field=field
            )
        return np.array(
            [self.number({key: item}, key, joint=joint, context=context) for item in value]
        )

    def dh_row(self, table, convention, joint) -> DHRow:
        keys = DH_KEYS[convention]
        if not isinstance(table, Mapping):
            self.fail("must be a table", joint=joint, field="joint")
        values = {key: self.number(table, key, joint=joint) for key in keys}
        if convention == "modified":
            return DHRow(convention, values["alpha"], values["d"], values["theta"], values["r"])
        return DHRow(convention, values["alpha"], values["a"], values["theta"], values["d"])

    def inertial(self, table, joint) -> np.ndarray:
        has_standard = any(key in table for key in INERTIAL_NAMES)
        has_com = any(key in table for key in COM_KEYS)
        if has_standard and has_com:
            self.fail(
                "give either XX … M or mass, com, inertia_com, not both",
                joint=joint,
                field="mass" if "mass" in table else COM_KEYS[1],
            )
        if has_com:
            mass = self.number(table, "mass", joint=joint)
            com = self.vector(table, "com", 3, joint=joint)
            inertia = tensor_from_entries(self.vector(table, "inertia_com", 6, joint=joint))
            inertial = inertial_from_com(mass, com, inertia)
            field = "inertia_com"
        else:
            inertial = np.array([self.number(table, key, joint=joint) for key in INERTIAL_NAMES])
            field = "M" if inertial[9] < 0 else "XX"
        if has_com and mass < 0:
            field = "mass"
        problem = physical_inconsistency(inertial)
        if problem is not None:
            self.fail(f"physically impossible inertia: {problem}", joint=joint, field=field)
        return inertial

    def joint(self, table, name, placement, inertial, row) -> Joint:
        convention_keys = DH_KEYS[row.convention]
        inertial_keys = COM_KEYS if "mass" in table else INERTIAL_NAMES
        elastic_table = table.get("elastic")
        drive_keys = ("Ia",) if elastic_table is not None else DRIVE_KEYS
        allowed = (*convention_keys, *inertial_keys, *drive_keys, *LIMIT_KEYS, *OPTIONAL_JOINT_KEYS)
        self.check_keys(table, allowed=allowed, required=(*drive_keys, *LIMIT_KEYS), joint=name)
        values = {key: self.number(table, key, joint=name) for key in drive_keys}
        if values["Ia"] < 0:
            self.fail(f"value {values['Ia']} must be non-negative", joint=name, field="Ia")
        elastic = None if elastic_table is None else self.elastic(elastic_table, name)
        if elastic is not None:
            values["Fv"], values["Fs"] = elastic.Fva + elastic.Fvm, elastic.Fsa + elastic.Fsm
        for key in ("Fv", "Fs"):
            if values[key] < 0:
                self.fail(f"value {values[key]} must be non-negative", joint=name, field=key)
        q_min, q_max = (self.number(table, key, joint=name) for key in LIMIT_KEYS)
        if not q_min < q_max:
            self.fail(f"range [{q_min}, {q_max}] is empty", joint=name, field="q_max")
        limits = {
            key: self.number(table, key, joint=name, default=math.inf)
            for key in ("qd_max", "tau_max")
        }
        for key, value in limits.items():
            if value <= 0:
                self.fail(f"value {value} must be positive", joint=name, field=key)
        rotation, translation = placement
        return Joint(
            name=name,
            rotation=rotation,
            translation=translation,
            inertial=inertial,
            Ia=values["Ia"],
            Fv=values["Fv"],
            Fs=values["Fs"],
            q_limits=(q_min, q_max),
            qd_max=limits["qd_max"],
            tau_max=limits["tau_max"],
            dh=row,
            elastic=elastic,
        )

    def elastic(self, table, joint) -> ElasticData:
        self.check_keys(
            table, allowed=ELASTIC_KEYS, required=ELASTIC_KEYS, joint=joint, context="elastic"
        )
        values = {
            key: self.number(table, key, joint=joint, context="elastic") for key in ELASTIC_KEYS
        }
        if values["K"] <= 0:
            self.fail(f"stiffness {values['K']} must be positive", joint=joint, field="elastic.K")
        for key in ELASTIC_KEYS[1:]:
            if values[key] < 0:
                self.fail(
                    f"value {values[key]} must be non-negative", joint=joint, field=f"elastic.{key}"
                )
        return ElasticData(**values)

    def controller(self, table, n) -> dict[str, np.ndarray]:
        self.check_keys(table, allowed=CONTROLLER_KEYS, required=(), context="controller")
        return {
            key: self.vector(table, key, n, context="controller")
            for key in CONTROLLER_KEYS
            if key in table
        }
