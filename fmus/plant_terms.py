"""The plant's dynamic terms as CasADi functions of the state, with the robot's numbers in them.

The forward dynamics of the plant FMU are solved in C from two kinds of terms generated here from
the project's symbolic model (:mod:`identification.symbolic`), with the standard parameters X
replaced by the robot's values:

- rigid model (1): ``plant_terms(q, qd) -> (M_rig, h)`` with h = C q̇ + G + F_v q̇, so that
  M_rig q̈ = τ_m + τ_ext − h − f;
- elastic model (2)–(3): ``plant_terms(q, qd, theta, thetad) -> (M, h_link, h_motor)`` with
  h_link = C q̇ + G + F_va q̇ + K (q − θ) and h_motor = F_vm θ̇ − K (q − θ), so that
  M q̈ = τ_ext − h_link − f_a and J_mot θ̈ = τ_m − h_motor − f_m.

The Coulomb friction f (f_a, f_m) is left out of the generated terms: the plant's integrator
applies it as a stick–slip law (:mod:`fmus.wrapper_source`), F_s sign(q̇) while sliding and,
while stuck, whatever torque within ±F_s holds the joint. Its levels F_s (F_sa, F_sm) are
:attr:`PlantTerms.coulomb`. The model side (identification, residuals) keeps F_s sign(q̇).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from filters.errors import ConfigError
from identification.robot import Robot
from identification.symbolic import build_symbolic_model

FUNCTION_NAME = "plant_terms"


@dataclass(frozen=True)
class PlantTerms:
    """The generated terms of one plant and the constants the C integrator needs.

    Parameters
    ----------
    function : casadi.Function
        ``plant_terms`` (see the module docstring); M is returned dense, column-major.
    n : int
        Number of axes.
    elastic : bool
        Elastic-joint plant (state q, q̇, θ, θ̇) or rigid plant (state q, q̇).
    motor_inertia, stiffness : numpy.ndarray
        (n,) diagonals of J_mot and K (elastic; zeros for the rigid plant).
    coulomb : numpy.ndarray
        Coulomb levels left out of :attr:`function` (N·m): (n,) F_s (rigid) or (2n,) F_sa
        (joint side) then F_sm (motor side) (elastic).
    """

    function: ca.Function
    n: int
    elastic: bool
    motor_inertia: np.ndarray
    stiffness: np.ndarray
    coulomb: np.ndarray

    def c_source(self) -> str:
        """CasADi's generated C for :attr:`function` (not exported from the shared library).

        Returns
        -------
        str
            The C source, without a header.
        """
        generator = ca.CodeGenerator("plant_terms.c", {"with_header": False, "with_export": False})
        generator.add(self.function)
        return generator.dump()

    @property
    def work_sizes(self) -> dict[str, int]:
        """Sizes of CasADi's work arrays (``arg``, ``res``, ``iw``, ``w``) of :attr:`function`."""
        f = self.function
        return {"arg": f.sz_arg(), "res": f.sz_res(), "iw": f.sz_iw(), "w": f.sz_w()}


def _numeric(expression: ca.SX, symbols: ca.SX, values: np.ndarray) -> ca.SX:
    return ca.substitute(expression, symbols, ca.DM(values))


RIGID_COULOMB = (12,)
"""Index of F_s among the 13 rigid standard parameters of a joint."""
ELASTIC_COULOMB = (12, 15)
"""Indices of F_sa and F_sm among the 16 elastic standard parameters of a joint."""


def split_coulomb(values: np.ndarray, n: int, *, elastic: bool) -> tuple[np.ndarray, np.ndarray]:
    """The standard parameters with their Coulomb levels set to zero, and those levels.

    Parameters
    ----------
    values : numpy.ndarray
        (13 n,) rigid or (16 n,) elastic standard parameters X.
    n : int
        Number of axes.
    elastic : bool
        Which order ``values`` has.

    Returns
    -------
    without : numpy.ndarray
        ``values`` with F_s (or F_sa, F_sm) zero.
    coulomb : numpy.ndarray
        (n,) F_s, or (2n,) F_sa then F_sm.
    """
    per_joint = values.reshape(n, -1).copy()
    columns = ELASTIC_COULOMB if elastic else RIGID_COULOMB
    coulomb = np.concatenate([per_joint[:, c] for c in columns])
    per_joint[:, list(columns)] = 0.0
    return per_joint.ravel(), coulomb


def plant_terms_from_robot(robot: Robot, *, elastic: bool = False) -> PlantTerms:
    """Build the plant's terms (module docstring) for ``robot``, rigid (1) or elastic (2)–(3).

    Parameters
    ----------
    robot : Robot
        The robot; its standard parameters are substituted as numbers.
    elastic : bool
        Build the elastic-joint plant; the robot must carry elastic data.

    Returns
    -------
    PlantTerms
        The CasADi function of the terms (without Coulomb friction), with the motor inertias,
        stiffnesses and Coulomb levels.

    Raises
    ------
    ValueError
        When ``elastic`` is asked of a robot without elastic data.
    """
    if elastic and not robot.is_elastic:
        raise ConfigError(f"robot {robot.name!r} has no elastic data (a [joint.elastic] table)")
    s = build_symbolic_model(robot, elastic=elastic)
    n = robot.n
    values, coulomb = split_coulomb(robot.standard_parameters(elastic=elastic), n, elastic=elastic)
    zeros = ca.SX.zeros(n)
    if elastic:
        at_rest = ca.substitute(s.torque, ca.vertcat(s.qdd, s.thetadd), ca.vertcat(zeros, zeros))
        outputs = [s.mass_matrix, at_rest[:n], at_rest[n:]]
        inputs = [s.q, s.qd, s.theta, s.thetad]
        names_in, names_out = ["q", "qd", "theta", "thetad"], ["M", "h_link", "h_motor"]
    else:
        outputs = [s.mass_matrix, ca.substitute(s.torque, s.qdd, zeros)]
        inputs = [s.q, s.qd]
        names_in, names_out = ["q", "qd"], ["M", "h"]
    numeric = [ca.densify(_numeric(out, s.standard, values)) for out in outputs]
    function = ca.Function(FUNCTION_NAME, inputs, numeric, names_in, names_out)
    inertia = np.array(ca.evalf(_numeric(s.motor_inertia, s.standard, values))).ravel()
    stiffness = np.array(ca.evalf(_numeric(s.stiffness, s.standard, values))).ravel()
    return PlantTerms(
        function=function,
        n=n,
        elastic=elastic,
        motor_inertia=inertia if elastic else np.zeros(n),
        stiffness=stiffness if elastic else np.zeros(n),
        coulomb=coulomb,
    )
