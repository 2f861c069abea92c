"""The peer implementation of the rigid dynamics: a Pinocchio model built from a robot file.

Built from the TOML file itself (not from the project's parsed :class:`Robot`), with Pinocchio's
own placements (``SE3``) and inertia transforms, so that it checks the project's DH conversion,
inertial-parameter handling and Newton–Euler recursion independently. Used by the tests and by
``workbench bench dynamics``. Needs the ``pin`` package (the ``test`` extra).
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np


def _pin():
    try:
        import pinocchio
    except ImportError as error:
        raise ImportError(
            "the Pinocchio peer needs the 'pin' package: pip install 'impact-workbench[test]'"
        ) from error
    return pinocchio


def _rotation(pin, axis: str, angle: float) -> np.ndarray:
    return np.asarray(pin.utils.rotate(axis, angle))


def _placement(pin, rotations=(), translation=(0.0, 0.0, 0.0)):
    placement = pin.SE3.Identity()
    for axis, angle in rotations:
        placement = placement * pin.SE3(_rotation(pin, axis, angle), np.zeros(3))
    return placement * pin.SE3(np.eye(3), np.asarray(translation, dtype=float))


def _link_inertia(pin, joint: dict):
    if "mass" in joint:
        xx, xy, xz, yy, yz, zz = joint["inertia_com"]
        tensor = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
        return pin.Inertia(joint["mass"], np.asarray(joint["com"], dtype=float), tensor)
    # Pinocchio's dynamic parameters: m, m·c, then the inertia about the frame origin.
    return pin.Inertia.FromDynamicParameters(
        np.array(
            [joint[key] for key in ("M", "MX", "MY", "MZ", "XX", "XY", "YY", "XZ", "YZ", "ZZ")]
        )
    )


def _friction(joint: dict) -> tuple[float, float]:
    if "elastic" in joint:
        elastic = joint["elastic"]
        return elastic["Fva"] + elastic["Fvm"], elastic["Fsa"] + elastic["Fsm"]
    return joint["Fv"], joint["Fs"]


class PinocchioPeer:
    """A Pinocchio model of a robot file's rigid dynamics, with rotor inertia and friction.

    Parameters
    ----------
    path : str or pathlib.Path
        A robot description file (format of :mod:`identification.robot_file`). Its base rotation
        must be the identity (gravity is taken in the base frame).

    Attributes
    ----------
    model, data : pinocchio.Model, pinocchio.Data
    rotor_inertia, viscous, coulomb : numpy.ndarray
        (n,) Ia, Fv, Fs of the file, added on top of Pinocchio's link dynamics.
    """

    def __init__(self, path: str | Path):
        pin = self.pin = _pin()
        with Path(path).open("rb") as stream:
            description = tomllib.load(stream)
        joints = description["joint"]
        standard = description.get("convention", "modified") == "standard"
        model = pin.Model()
        parent, previous = 0, None
        for joint in joints:
            if standard:
                placement = pin.SE3.Identity() if previous is None else previous
                link_frame = _placement(pin, [("z", joint["theta"])], (0.0, 0.0, joint["d"]))
                link_frame = link_frame * _placement(pin, (), (joint["a"], 0.0, 0.0))
                link_frame = link_frame * _placement(pin, [("x", joint["alpha"])])
                previous = link_frame
                inertia = link_frame.act(_link_inertia(pin, joint))
            else:
                placement = _placement(pin, [("x", joint["alpha"])], (joint["d"], 0.0, 0.0))
                placement = placement * _placement(
                    pin, [("z", joint["theta"])], (0.0, 0.0, joint["r"])
                )
                inertia = _link_inertia(pin, joint)
            parent = model.addJoint(parent, pin.JointModelRZ(), placement, f"joint{len(joints)}")
            model.appendBodyToJoint(parent, inertia, pin.SE3.Identity())
        model.gravity = pin.Motion(np.asarray(description["gravity"], dtype=float), np.zeros(3))
        self.model, self.data = model, model.createData()
        self.rotor_inertia = np.array([joint["Ia"] for joint in joints])
        self.viscous, self.coulomb = (
            np.array(v) for v in zip(*map(_friction, joints), strict=True)
        )

    def inverse_dynamics(self, q, qd, qdd) -> np.ndarray:
        """τ of (1) for one sample: Pinocchio's RNEA plus rotor inertia and friction.

        Parameters
        ----------
        q : numpy.ndarray
            (n,) joint positions (rad).
        qd : numpy.ndarray
            (n,) joint velocities (rad/s).
        qdd : numpy.ndarray
            (n,) joint accelerations (rad/s²).

        Returns
        -------
        numpy.ndarray
            (n,) torque (N·m).
        """
        tau = self.pin.rnea(self.model, self.data, q, qd, qdd)
        return tau + self.rotor_inertia * qdd + self.viscous * qd + self.coulomb * np.sign(qd)

    def mass_matrix(self, q) -> np.ndarray:
        """M_rig = M + J_mot for one sample (Pinocchio's CRBA, symmetrized).

        Parameters
        ----------
        q : numpy.ndarray
            (n,) joint positions (rad).

        Returns
        -------
        numpy.ndarray
            (n, n) inertia matrix (kg·m²).
        """
        mass = self.pin.crba(self.model, self.data, q)
        mass = np.triu(mass) + np.triu(mass, 1).T
        return mass + np.diag(self.rotor_inertia)

    def gravity(self, q) -> np.ndarray:
        """G(q) for one sample.

        Parameters
        ----------
        q : numpy.ndarray
            (n,) joint positions (rad).

        Returns
        -------
        numpy.ndarray
            (n,) gravity torque (N·m).
        """
        return self.pin.computeGeneralizedGravity(self.model, self.data, q)

    def coriolis_matrix(self, q, qd) -> np.ndarray:
        """Pinocchio's C(q, q̇) for one sample (also with Ṁ − 2C skew-symmetric).

        Parameters
        ----------
        q : numpy.ndarray
            (n,) joint positions (rad).
        qd : numpy.ndarray
            (n,) joint velocities (rad/s).

        Returns
        -------
        numpy.ndarray
            (n, n) C, with C q̇ the Coriolis and centrifugal torque (N·m).
        """
        return self.pin.computeCoriolisMatrix(self.model, self.data, q, qd)

    def torque_regressor(self, q, qd, qdd) -> np.ndarray:
        """Pinocchio's link regressor (its order per link: m, m·c, I about the origin).

        Parameters
        ----------
        q : numpy.ndarray
            (n,) joint positions (rad).
        qd : numpy.ndarray
            (n,) joint velocities (rad/s).
        qdd : numpy.ndarray
            (n,) joint accelerations (rad/s²).

        Returns
        -------
        numpy.ndarray
            (n, 10 n) regressor, without rotor inertia and friction columns.
        """
        return self.pin.computeJointTorqueRegressor(self.model, self.data, q, qd, qdd)


class UrdfPinocchioPeer(PinocchioPeer):
    """A Pinocchio model of a URDF robot's chain, read by Pinocchio's own URDF parser.

    The joints off the chain are locked at 0 (``buildReducedModel``); rotor inertia and friction,
    which a URDF does not hold, are the robot's.

    Parameters
    ----------
    robot : identification.Robot
        A robot read from a URDF (``robot.urdf`` set) whose chain has revolute joints only.

    Raises
    ------
    ValueError
        When the robot has no URDF, or a continuous joint on its chain (Pinocchio represents it
        by (cos q, sin q), which the peer's one-sample methods do not convert).
    """

    def __init__(self, robot):
        pin = self.pin = _pin()
        if robot.urdf is None:
            raise ValueError(f"robot {robot.name!r} was not read from a URDF")
        full = pin.buildModelFromUrdf(str(robot.urdf))
        kept = [joint.name for joint in robot.joints]
        locked = [full.getJointId(name) for name in full.names[1:] if name not in kept]
        model = pin.buildReducedModel(full, locked, pin.neutral(full)) if locked else full
        if model.nq != model.nv:
            raise ValueError(f"robot {robot.name!r} has a continuous joint on its chain")
        model.gravity = pin.Motion(robot.gravity_in_base, np.zeros(3))
        self.model, self.data = model, model.createData()
        self.rotor_inertia = np.array([joint.Ia for joint in robot.joints])
        self.viscous = np.array([joint.Fv for joint in robot.joints])
        self.coulomb = np.array([joint.Fs for joint in robot.joints])
