"""Robot descriptions: a serial chain of revolute joints as fixed placements and joint axes.

Modified DH (Khalil–Kleinfinger) and standard DH tables are input forms only: on load they become,
per joint, the fixed placement of the joint's body frame in the previous body frame (rotation and
translation), after which the joint rotates about its local z axis. Inertial parameters are always
held about the origin of the joint's body frame, in that frame, in Khalil's order
``XX XY XZ YY YZ ZZ MX MY MZ M`` (the paper's [15]).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np

from filters.errors import ConfigError

INERTIAL_NAMES = ("XX", "XY", "XZ", "YY", "YZ", "ZZ", "MX", "MY", "MZ", "M")
RIGID_DRIVE_NAMES = ("Ia", "Fv", "Fs")
ELASTIC_DRIVE_NAMES = ("Ia", "Fva", "Fsa", "K", "Fvm", "Fsm")

Convention = Literal["modified", "standard"]


@dataclass(frozen=True)
class DHRow:
    """One row of a Denavit–Hartenberg table, as written in the robot file.

    Parameters
    ----------
    convention : {"modified", "standard"}
        ``"modified"``: Khalil–Kleinfinger, frame j from frame j−1 by Rot(x, alpha) Trans(x, d)
        Rot(z, theta + q) Trans(z, r). ``"standard"``: frame j from frame j−1 by
        Rot(z, theta + q) Trans(z, d) Trans(x, a) Rot(x, alpha).
    alpha : float
        Twist (rad).
    length : float
        Offset along x (m): ``d`` of the modified convention, ``a`` of the standard one.
    theta : float
        Joint-angle offset (rad).
    offset : float
        Offset along z (m): ``r`` of the modified convention, ``d`` of the standard one.
    """

    convention: Convention
    alpha: float
    length: float
    theta: float
    offset: float


@dataclass(frozen=True)
class ElasticData:
    """Elastic-joint data of one joint (model (2)–(3) of the paper).

    Parameters
    ----------
    K : float
        Joint stiffness (N·m/rad).
    Fvm, Fsm : float
        Motor-side viscous (N·m·s/rad) and Coulomb (N·m) friction, after the reduction.
    Fva, Fsa : float
        Joint-side viscous and Coulomb friction.
    """

    K: float
    Fvm: float
    Fsm: float
    Fva: float
    Fsa: float


@dataclass(frozen=True)
class Joint:
    """One revolute joint and the link it moves.

    Parameters
    ----------
    name : str
        Joint name (``"1"`` … by default).
    rotation : numpy.ndarray
        (3, 3) rotation of the body frame in the previous body frame at q = 0.
    translation : numpy.ndarray
        (3,) position of the body-frame origin in the previous body frame (m).
    inertial : numpy.ndarray
        (10,) standard inertial parameters ``XX … M`` about the body-frame origin, in that frame.
    Ia, Fv, Fs : float
        Rotor inertia after the reduction (kg·m², J_mot of (1)), viscous and Coulomb friction.
    q_limits : tuple of float
        Joint position range (rad).
    qd_max : float
        Joint velocity limit (rad/s).
    tau_max : float
        Torque saturation (N·m); ``inf`` when none.
    dh : DHRow or None
        The table row it was made from, kept for reference implementations and reports; None
        for a joint read from a URDF file.
    elastic : ElasticData or None, optional
        Elastic data when the robot file has them.
    """

    name: str
    rotation: np.ndarray
    translation: np.ndarray
    inertial: np.ndarray
    Ia: float
    Fv: float
    Fs: float
    q_limits: tuple[float, float]
    qd_max: float
    tau_max: float
    dh: DHRow | None
    elastic: ElasticData | None = None


@dataclass(frozen=True)
class Robot:
    """A serial robot with revolute joints, as the dynamic model needs it.

    Parameters
    ----------
    name : str
        Catalog name or the robot file's ``name``.
    joints : tuple of Joint
        The joints from the base to the tool.
    gravity : numpy.ndarray
        (3,) gravity acceleration in the world frame (m/s²), e.g. ``[0, 0, -9.81]``.
    base_rotation, base_translation : numpy.ndarray
        Placement of the base frame 0 in the world frame.
    source : pathlib.Path or None, optional
        The file the robot was read from.
    pid_gains : dict, optional
        Per-axis PID gains of the position controller when the file gives them (``kp``, ``ki``,
        ``kd`` arrays), else empty.
    tip : str or None, optional
        For a robot read from a URDF file, the tip link of its chain.
    urdf : pathlib.Path or None, optional
        For a robot read from a URDF file, that file (``source`` is the robot file naming it).
    home : numpy.ndarray or None, optional
        (n,) home posture (rad) when the robot file gives one (see
        :func:`identification.defaults.home_posture`).
    """

    name: str
    joints: tuple[Joint, ...]
    gravity: np.ndarray
    base_rotation: np.ndarray
    base_translation: np.ndarray
    source: Path | None = None
    pid_gains: dict[str, np.ndarray] = field(default_factory=dict)
    tip: str | None = None
    urdf: Path | None = None
    home: np.ndarray | None = None

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.joints)

    @property
    def is_elastic(self) -> bool:
        """True when every joint carries elastic data."""
        return all(joint.elastic is not None for joint in self.joints)

    @property
    def gravity_in_base(self) -> np.ndarray:
        """Gravity acceleration expressed in the base frame 0 (m/s²)."""
        return self.base_rotation.T @ self.gravity

    def standard_parameters(self, *, elastic: bool = False) -> np.ndarray:
        """Return the standard parameter vector, joint by joint.

        Parameters
        ----------
        elastic : bool, optional
            Rigid order per joint: ``XX … M, Ia, Fv, Fs`` (13). Elastic order per joint:
            ``XX … M, Ia, Fva, Fsa, K, Fvm, Fsm`` (16).

        Returns
        -------
        numpy.ndarray
            (13 n,) or (16 n,) standard parameters X in SI units.

        Raises
        ------
        ConfigError
            When ``elastic`` is asked and a joint has no elastic data.
        """
        rows = []
        for joint in self.joints:
            if elastic:
                data = joint.elastic
                if data is None:
                    raise ConfigError(
                        f"robot {self.name!r}: joint {joint.name} has no elastic data"
                    )
                drive = [joint.Ia, data.Fva, data.Fsa, data.K, data.Fvm, data.Fsm]
            else:
                drive = [joint.Ia, joint.Fv, joint.Fs]
            rows.append(np.concatenate([joint.inertial, drive]))
        return np.concatenate(rows)

    def standard_parameter_names(self, *, elastic: bool = False) -> tuple[str, ...]:
        """Return the names of :meth:`standard_parameters`.

        Parameters
        ----------
        elastic : bool, optional
            Names of the elastic order rather than the rigid one.

        Returns
        -------
        tuple of str
            The standard name suffixed by the joint number, e.g. ``("XX1", …, "Fs6")``.
        """
        drive = ELASTIC_DRIVE_NAMES if elastic else RIGID_DRIVE_NAMES
        return tuple(
            f"{name}{j}" for j in range(1, self.n + 1) for name in (*INERTIAL_NAMES, *drive)
        )

    @property
    def q_limits(self) -> np.ndarray:
        """(n, 2) joint position ranges (rad)."""
        return np.array([joint.q_limits for joint in self.joints])

    @property
    def qd_max(self) -> np.ndarray:
        """(n,) joint velocity limits (rad/s)."""
        return np.array([joint.qd_max for joint in self.joints])
