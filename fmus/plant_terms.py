"""The plant's dynamic terms as CasADi functions of the state, with the robot's numbers in them.

The forward dynamics of the plant FMU are solved in C from two kinds of terms generated here from
the project's symbolic model (:mod:`identification.symbolic`), with the standard parameters X
replaced by the robot's values:

- rigid model (1): ``plant_terms(q, qd) -> (M_rig, h)`` with h = C q̇ + G + τ_f, so that
  q̈ = M_rig⁻¹ (τ_m + τ_ext − h);
- elastic model (2)–(3): ``plant_terms(q, qd, theta, thetad) -> (M, h_link, h_motor)`` with
  h_link = C q̇ + G + τ_fa + K (q − θ) and h_motor = τ_fm − K (q − θ), so that
  q̈ = M⁻¹ (τ_ext − h_link) and θ̈ = J_mot⁻¹ (τ_m − h_motor).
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
    """

    function: ca.Function
    n: int
    elastic: bool
    motor_inertia: np.ndarray
    stiffness: np.ndarray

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
        The CasADi function of the terms, with the motor inertias and stiffnesses.

    Raises
    ------
    ValueError
        When ``elastic`` is asked of a robot without elastic data.
    """
    if elastic and not robot.is_elastic:
        raise ConfigError(f"robot {robot.name!r} has no elastic data (a [joint.elastic] table)")
    s = build_symbolic_model(robot, elastic=elastic)
    values = robot.standard_parameters(elastic=elastic)
    n = robot.n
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
    )
