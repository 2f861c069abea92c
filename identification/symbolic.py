"""The symbolic dynamic model: CasADi expressions of (1)–(6) in the standard parameters.

Everything else (M, C, G, friction, regressors, the plant) is derived from these expressions, so
that the error terms δτ^p = φ δχ and the plant share one model.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from identification.newton_euler import link_torques
from identification.robot import Robot

RIGID_PER_JOINT = 13
"""Standard parameters per joint of the rigid model: ``XX … M, Ia, Fv, Fs``."""
ELASTIC_PER_JOINT = 16
"""Standard parameters per joint of the elastic model: ``XX … M, Ia, Fva, Fsa, K, Fvm, Fsm``."""


@dataclass(frozen=True)
class SymbolicModel:
    """CasADi symbols and expressions of the dynamic model in the standard parameters X.

    Parameters
    ----------
    q, qd, qdd : casadi.SX
        (n,) joint positions, velocities, accelerations.
    theta, thetad, thetadd : casadi.SX
        (n,) motor positions, velocities, accelerations after the reduction (elastic only; the
        same symbols are present, unused, in the rigid model).
    standard : casadi.SX
        (n_s,) standard parameters X.
    torque : casadi.SX
        Rigid: τ of (1). Elastic: (2n,) stacked link equation (2) (τ_ext = 0) and motor
        equation (3), the left-hand side of the regression (6).
    mass_matrix : casadi.SX
        (n, n) M_rig = M + J_mot (rigid) or M (elastic).
    coriolis_matrix : casadi.SX
        (n, n) C(q, q̇) from the Christoffel symbols of M, so that Ṁ − 2C is skew-symmetric.
    gravity : casadi.SX
        (n,) G(q).
    friction : casadi.SX
        (n,) τ_f(q̇) (rigid) or the joint-side τ_fa(q̇) (elastic).
    motor_friction : casadi.SX
        (n,) τ_fm(θ̇) (elastic; zero in the rigid model).
    motor_inertia, stiffness : casadi.SX
        (n,) diagonals of J_mot and K (K is zero in the rigid model).
    elastic : bool
        Which model this is.
    """

    q: ca.SX
    qd: ca.SX
    qdd: ca.SX
    theta: ca.SX
    thetad: ca.SX
    thetadd: ca.SX
    standard: ca.SX
    torque: ca.SX
    mass_matrix: ca.SX
    coriolis_matrix: ca.SX
    gravity: ca.SX
    friction: ca.SX
    motor_friction: ca.SX
    motor_inertia: ca.SX
    stiffness: ca.SX
    elastic: bool

    def standard_regressor(self) -> ca.SX:
        """The standard regressor ∂τ/∂X: exact, since τ is linear in X.

        Returns
        -------
        casadi.SX
            (n, n_s) rigid or (2n, n_s) elastic.
        """
        return ca.jacobian(self.torque, self.standard)


def christoffel_coriolis(mass_matrix: ca.SX, q: ca.SX, qd: ca.SX) -> ca.SX:
    """C(q, q̇) = ½ (Ṁ + ∂(M q̇)/∂q − (∂(M q̇)/∂q)ᵀ), the Christoffel-symbol form.

    Equivalent to C_ij = Σ_k ½ (∂M_ij/∂q_k + ∂M_ik/∂q_j − ∂M_jk/∂q_i) q̇_k, for which
    Ṁ − 2C is skew-symmetric.

    Parameters
    ----------
    mass_matrix : casadi.SX
        (n, n) M(q).
    q, qd : casadi.SX
        (n,) joint position and velocity symbols.

    Returns
    -------
    casadi.SX
        (n, n) C(q, q̇) of (1).
    """
    n = q.numel()
    mass_dot = ca.reshape(ca.jacobian(ca.vec(mass_matrix), q) @ qd, n, n)
    momentum_jacobian = ca.jacobian(mass_matrix @ qd, q)
    return 0.5 * (mass_dot + momentum_jacobian - momentum_jacobian.T)


def build_symbolic_model(robot: Robot, *, elastic: bool = False) -> SymbolicModel:
    """Build the CasADi expressions of the rigid model (1) or the elastic model (2)–(4).

    Parameters
    ----------
    robot : Robot
        The robot (placements and gravity are fixed numbers in the expressions).
    elastic : bool, optional
        Build the elastic-joint model; the robot must then carry elastic data.

    Returns
    -------
    SymbolicModel
        The symbols and expressions in the standard parameters X.
    """
    n = robot.n
    q, qd, qdd = (ca.SX.sym(name, n) for name in ("q", "qd", "qdd"))
    theta, thetad, thetadd = (ca.SX.sym(name, n) for name in ("theta", "thetad", "thetadd"))
    per_joint = ELASTIC_PER_JOINT if elastic else RIGID_PER_JOINT
    standard = ca.SX.sym("X", per_joint * n)
    blocks = [standard[per_joint * j : per_joint * (j + 1)] for j in range(n)]
    inertial = ca.vertcat(*[block[:10] for block in blocks])
    drive = [ca.vertcat(*[block[10 + i] for block in blocks]) for i in range(per_joint - 10)]
    zeros = ca.SX.zeros(n)
    links = link_torques(robot, q, qd, qdd, inertial, robot.gravity_in_base)
    link_mass = ca.jacobian(link_torques(robot, q, zeros, qdd, inertial, [0.0, 0.0, 0.0]), qdd)
    gravity = link_torques(robot, q, zeros, zeros, inertial, robot.gravity_in_base)
    coriolis = christoffel_coriolis(link_mass, q, qd)
    if elastic:
        inertia, fva, fsa, stiffness, fvm, fsm = drive
        deflection = q - theta
        friction = fva * qd + fsa * ca.sign(qd)
        motor_friction = fvm * thetad + fsm * ca.sign(thetad)
        link_equation = links + friction + stiffness * deflection
        motor_equation = inertia * thetadd + motor_friction - stiffness * deflection
        torque = ca.vertcat(link_equation, motor_equation)
        mass_matrix = link_mass
    else:
        inertia, fv, fs = drive
        friction = fv * qd + fs * ca.sign(qd)
        torque = links + inertia * qdd + friction
        mass_matrix = link_mass + ca.diag(inertia)
        motor_friction, stiffness = zeros, zeros
    return SymbolicModel(
        q=q,
        qd=qd,
        qdd=qdd,
        theta=theta,
        thetad=thetad,
        thetadd=thetadd,
        standard=standard,
        torque=torque,
        mass_matrix=mass_matrix,
        coriolis_matrix=coriolis,
        gravity=gravity,
        friction=friction,
        motor_friction=motor_friction,
        motor_inertia=inertia,
        stiffness=stiffness,
        elastic=elastic,
    )
