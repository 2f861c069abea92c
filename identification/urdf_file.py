"""Robot files that take their kinematics and inertias from a URDF (``urdf = "arm.urdf"``).

The TOML adds what a URDF does not hold, per joint by its URDF name::

    urdf = "arm.urdf"                 # relative to this file, or "example-robot-data:<path>"
    tip = "tool0"                     # optional: the chain's last link
    name = "my-arm"                   # optional: the URDF's <robot name> by default
    gravity = [0.0, 0.0, -9.81]       # optional, in the root-link frame
    home = [0.0, -0.8, ...]           # optional home posture (rad), one value per chain joint
    [controller]                      # optional PID gains per axis: kp, ki, kd
    [[joint]]                         # optional, any subset of the chain's joints
    name = "shoulder_pan_joint"
    Ia = 0.4  Fv = 2.0  Fs = 3.0      # rotor inertia, viscous and Coulomb friction
    q_min = -3.0  q_max = 3.0  qd_max = 3.1  tau_max = 150.0
    [joint.elastic]                   # K, Fvm, Fsm, Fva, Fsa (then no Fv, Fs above)

A file holding only ``urdf`` (and ``tip``) is a complete robot: Ia = 0, friction from the URDF's
``<dynamics>``, limits from its ``<limit>`` (see
:func:`identification.urdf_chain.robot_from_tree`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from identification.robot import Robot
from identification.robot_data import resolve_urdf
from identification.robot_file import ELASTIC_KEYS, RobotFileError, _Reader
from identification.urdf import read_urdf
from identification.urdf_chain import robot_from_tree

URDF_ROBOT_KEYS = (
    "urdf", "tip", "name", "description", "source", "gravity", "home", "controller", "joint",
)  # fmt: skip
OVERRIDE_KEYS = ("Ia", "Fv", "Fs", "q_min", "q_max", "qd_max", "tau_max")
NON_NEGATIVE = ("Ia", "Fv", "Fs")
POSITIVE = ("qd_max", "tau_max")


def robot_from_urdf_mapping(
    data: Mapping[str, Any], *, source: Path | None = None, tip: str | None = None
) -> Robot:
    """Build a robot from a parsed robot file that names a URDF.

    Parameters
    ----------
    data : mapping
        The parsed TOML document (it has a ``urdf`` key).
    source : pathlib.Path, optional
        The TOML file, for messages and for the URDF path relative to it.
    tip : str, optional
        A tip link that replaces the file's ``tip``.

    Returns
    -------
    Robot
        The robot of the URDF's chain with the file's values; ``source`` is the TOML file.

    Raises
    ------
    RobotFileError
        On unknown keys, bad values, a joint table without a name or naming a joint that is
        not on the chain, a ``home`` outside the joint ranges, a missing URDF; and every error
        of the URDF itself (:class:`~identification.urdf.UrdfError`).
    """
    reader = _Reader(str(source) if source is not None else "<mapping>")
    reader.check_keys(data, allowed=URDF_ROBOT_KEYS, required=("urdf",))
    for key in ("urdf", "tip", "name"):
        if key in data and not isinstance(data[key], str):
            reader.fail(f"value {data[key]!r} is not a string", field=key)
    folder = source.parent if source is not None else None
    try:
        urdf_path = resolve_urdf(data["urdf"], relative_to=folder)
    except RobotFileError:
        raise
    except ValueError as error:
        reader.fail(str(error), field="urdf")
    if not urdf_path.is_file():
        reader.fail(f"URDF file {str(urdf_path)!r} does not exist", field="urdf")
    tables = data.get("joint", [])
    if not isinstance(tables, list):
        reader.fail("must be an array of [[joint]] tables", field="joint")
    overrides = {}
    for j, table in enumerate(tables):
        if not isinstance(table, Mapping) or not isinstance(table.get("name"), str):
            reader.fail(f"entry {j + 1} needs the URDF joint's name (name = ...)", field="joint")
        name = table["name"]
        if name in overrides:
            reader.fail("is given twice", joint=name, field="name")
        overrides[name] = _override(reader, table, name)
    robot = robot_from_tree(
        read_urdf(urdf_path),
        tip=tip if tip is not None else data.get("tip"),
        overrides=overrides,
        name=data.get("name"),
    )
    changes: dict[str, Any] = {"source": source if source is not None else robot.source}
    changes["pid_gains"] = reader.controller(data.get("controller", {}), robot.n)
    if "gravity" in data:
        changes["gravity"] = reader.vector(data, "gravity", 3)
    if "home" in data:
        changes["home"] = _home(reader, data, robot)
    return dataclasses.replace(robot, **changes)


def _home(reader: _Reader, data: Mapping[str, Any], robot: Robot):
    home = reader.vector(data, "home", robot.n)
    limits = robot.q_limits
    outside = (home < limits[:, 0]) | (home > limits[:, 1])
    if outside.any():
        j = int(outside.argmax())
        reader.fail(
            f"value {home[j]} of joint {robot.joints[j].name} is outside its range "
            f"[{limits[j, 0]}, {limits[j, 1]}]",
            field="home",
        )
    return home


def _override(reader: _Reader, table: Mapping[str, Any], name: str) -> dict[str, Any]:
    elastic = table.get("elastic")
    allowed = ("name", "elastic", *OVERRIDE_KEYS)
    reader.check_keys(table, allowed=allowed, required=(), joint=name)
    values: dict[str, Any] = {
        key: reader.number(table, key, joint=name) for key in OVERRIDE_KEYS if key in table
    }
    for key in NON_NEGATIVE:
        if values.get(key, 0.0) < 0.0:
            reader.fail(f"value {values[key]} must be non-negative", joint=name, field=key)
    for key in POSITIVE:
        if values.get(key, 1.0) <= 0.0:
            reader.fail(f"value {values[key]} must be positive", joint=name, field=key)
    if elastic is not None:
        for key in ("Fv", "Fs"):
            if key in values:
                reader.fail(
                    f"give the friction of an elastic joint in [joint.elastic] "
                    f"({', '.join(ELASTIC_KEYS[1:])})",
                    joint=name,
                    field=key,
                )
        data = reader.elastic(elastic, name)
        values["elastic"] = data
        values["Fv"], values["Fs"] = data.Fva + data.Fvm, data.Fsa + data.Fsm
    return values
