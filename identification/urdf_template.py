"""The robot file written by ``workbench robots import``: a URDF's ``urdf =`` line and the
values a URDF does not hold, commented, each with the default that holds while it stays so.

The file loads as it is written (:mod:`identification.urdf_file`) to the robot of
:func:`identification.urdf_chain.robot_from_tree`; uncommenting a line overrides that value.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

from identification.robot import Robot


def _number(value: float) -> str:
    return repr(float(value)) if math.isfinite(value) else "inf"


def _urdf_reference(urdf: Path, output: Path) -> str:
    try:
        return Path(os.path.relpath(urdf.resolve(), output.resolve().parent)).as_posix()
    except ValueError:  # another drive
        return urdf.resolve().as_posix()


def robot_file_template(robot: Robot, urdf: Path, output: Path) -> str:
    """The TOML text of a robot file that names ``urdf``, its fields left to fill commented.

    Parameters
    ----------
    robot : Robot
        The robot read from ``urdf`` (its chain, names and URDF values).
    urdf : pathlib.Path
        The URDF file; written relative to ``output``'s folder.
    output : pathlib.Path
        Where the robot file will be written.

    Returns
    -------
    str
        The file's text.
    """
    lines = [
        f"# Robot file of {robot.name!r}: kinematics and link inertias are read from the URDF at",
        "# every load; this file adds what a URDF does not hold. Lines left commented keep the",
        "# default written on them (the URDF's own value where it has one).",
        f"urdf = {_urdf_reference(urdf, output)!r}".replace("'", '"'),
        f'tip = "{robot.tip}"',
        f'# name = "{robot.name}"',
        "# gravity = [0.0, 0.0, -9.81]     # m/s², in the root-link frame",
        "",
        "# PID gains per axis; by default derived from the mass matrix at the home posture",
        "# (workbench robots NAME --json states them).",
        "# [controller]",
        *(f"# {key} = [{', '.join(['0.0'] * robot.n)}]" for key in ("kp", "ki", "kd")),
    ]
    for joint in robot.joints:
        q_min, q_max = joint.q_limits
        lines += [
            "",
            "[[joint]]",
            f'name = "{joint.name}"',
            "# Ia = 0.0            # rotor inertia after the reduction (kg·m²); a URDF has none",
            f"# Fv = {_number(joint.Fv):<15} # viscous (N·m·s/rad), URDF <dynamics damping>",
            f"# Fs = {_number(joint.Fs):<15} # Coulomb friction (N·m), URDF <dynamics friction>",
            f"# q_min = {_number(q_min):<12} # rad, URDF <limit lower>",
            f"# q_max = {_number(q_max):<12} # rad, URDF <limit upper>",
            f"# qd_max = {_number(joint.qd_max):<11} # rad/s, URDF <limit velocity>",
            f"# tau_max = {_number(joint.tau_max):<10} # N·m, URDF <limit effort>",
            "# [joint.elastic]     # an elastic joint: then no Fv, Fs above",
            "# K = 0.0             # stiffness (N·m/rad)",
            "# Fvm = 0.0           # motor-side viscous and Coulomb friction",
            "# Fsm = 0.0",
            "# Fva = 0.0           # joint-side viscous and Coulomb friction",
            "# Fsa = 0.0",
        ]
    return "\n".join(lines) + "\n"
