"""The base parameters and the CasADi functions of a dynamic model, from its symbolic model.

:func:`find_base_parameters` stacks the standard regressor at seeded random states and finds the
base parameters of (5), (6) (Gautier's method, :mod:`identification.base_parameters`);
:func:`model_functions` substitutes the base parameters χ for the standard parameters X and
builds one ``casadi.Function`` per quantity :class:`~identification.dynamics.DynamicModel`
evaluates. Matrix outputs are transposed so that, read row-major, they give the (rows × columns)
block of each sample.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from identification.base_parameters import BaseParameters, base_parameters_from_observations
from identification.compiled import MappedFunctions
from identification.robot import Robot
from identification.symbolic import SymbolicModel

BASE_SAMPLES = 120
"""Random states stacked to find the base parameters (n·120 rows for at most 16·n columns)."""


def state_symbols(symbolic: SymbolicModel) -> tuple[ca.SX, ...]:
    """Return the state symbols the regressors take, in order.

    Parameters
    ----------
    symbolic : SymbolicModel
        The symbolic model.

    Returns
    -------
    tuple of casadi.SX
        ``(q, qd, qdd)`` for the rigid model, ``(q, qd, qdd, theta, thetad, thetadd)`` for the
        elastic one.
    """
    s = symbolic
    if s.elastic:
        return (s.q, s.qd, s.qdd, s.theta, s.thetad, s.thetadd)
    return (s.q, s.qd, s.qdd)


def find_base_parameters(symbolic: SymbolicModel, robot: Robot, *, seed: int) -> BaseParameters:
    """Find the base parameters from the standard regressor at seeded random states.

    Positions are drawn uniformly within the joint limits, the other states within ±2 (rad/s,
    rad/s², …), and the motor positions of the elastic model within ±0.05 rad of the link
    positions; :data:`BASE_SAMPLES` states are stacked.

    Parameters
    ----------
    symbolic : SymbolicModel
        The symbolic model of ``robot``.
    robot : Robot
        The robot, for its joint limits and standard parameter names.
    seed : int
        Seed of the random states.

    Returns
    -------
    BaseParameters
        The kept standard columns, the base names and the regrouping.
    """
    states = state_symbols(symbolic)
    function = ca.Function(
        "standard_regressor", list(states), [ca.densify(symbolic.standard_regressor().T)]
    )
    n, n_s = robot.n, symbolic.standard.numel()
    rng = np.random.default_rng(seed)
    limits = robot.q_limits
    positions = rng.uniform(limits[:, 0], limits[:, 1], size=(BASE_SAMPLES, n))
    samples = [positions] + [rng.uniform(-2.0, 2.0, size=(BASE_SAMPLES, n)) for _ in states[1:]]
    if symbolic.elastic:
        samples[3] = positions + rng.uniform(-0.05, 0.05, size=positions.shape)
    (flat,) = MappedFunctions([function]).evaluate("standard_regressor", samples, BASE_SAMPLES)
    rows = flat.reshape(BASE_SAMPLES, -1, n_s)
    observations = rows.reshape(-1, rows.shape[2])
    names = robot.standard_parameter_names(elastic=symbolic.elastic)
    return base_parameters_from_observations(observations, names)


def _function(name: str, inputs: list, outputs: list) -> ca.Function:
    """A CasADi function with common subexpressions merged (CasADi's ``cse`` option).

    Merging only removes repeated evaluations of identical subexpressions, so the values are
    those of the plain function; the generated C is about a tenth shorter and, for the base
    regressor, a third faster.
    """
    return ca.Function(name, inputs, outputs, {"cse": True})


def model_functions(symbolic: SymbolicModel, base: BaseParameters) -> dict[str, ca.Function]:
    """Build the CasADi functions of the model in the base parameters χ.

    Every model term is evaluated with X = E χ: χ on the kept standard columns, zero elsewhere,
    which gives the same dynamics as the true X (:meth:`BaseParameters.standard_equivalent`).

    Parameters
    ----------
    symbolic : SymbolicModel
        The symbolic model.
    base : BaseParameters
        Its base parameters.

    Returns
    -------
    dict of str to casadi.Function
        By name: ``standard_regressor`` and ``regressor`` (φ of (5), (6)) of the states;
        ``mass_matrix``, ``coriolis_matrix``, ``gravity``, ``friction`` and ``drive``
        (J_mot, K) of (1)–(3), each taking χ last; then ``inverse_dynamics`` (1) and
        ``regressor_vjp`` for the rigid model, or ``link_torque`` (2), ``motor_torque`` (3)
        and ``motor_friction`` for the elastic one.
    """
    s = symbolic
    n = s.q.numel()
    chi = ca.SX.sym("chi", base.count)
    as_base = ca.SX(np.eye(s.standard.numel())[:, base.kept]) @ chi

    def with_chi(expression: ca.SX) -> ca.SX:
        return ca.densify(ca.substitute(expression, s.standard, as_base).T)

    regressor = ca.jacobian(s.torque, s.standard)[:, base.kept.tolist()]
    states = state_symbols(s)
    functions = [
        _function("standard_regressor", list(states), [ca.densify(s.standard_regressor().T)]),
        _function("regressor", list(states), [ca.densify(regressor.T)]),
        _function("mass_matrix", [s.q, chi], [with_chi(s.mass_matrix)]),
        _function("coriolis_matrix", [s.q, s.qd, chi], [with_chi(s.coriolis_matrix)]),
        _function("gravity", [s.q, chi], [with_chi(s.gravity)]),
        _function("friction", [s.qd, chi], [with_chi(s.friction)]),
        _function("drive", [chi], [with_chi(s.motor_inertia), with_chi(s.stiffness)]),
    ]
    if s.elastic:
        functions += [
            _function("link_torque", [s.q, s.qd, s.qdd, s.theta, chi], [with_chi(s.torque[:n])]),
            _function(
                "motor_torque", [s.q, s.theta, s.thetad, s.thetadd, chi], [with_chi(s.torque[n:])]
            ),
            _function("motor_friction", [s.thetad, chi], [with_chi(s.motor_friction)]),
        ]
    else:
        seed = ca.SX.sym("seed", regressor.shape[1], regressor.shape[0])
        pairing = ca.dot(seed, regressor.T)
        functions += [
            _function("inverse_dynamics", [s.q, s.qd, s.qdd, chi], [with_chi(s.torque)]),
            _function(
                "regressor_vjp",
                [s.q, s.qd, s.qdd, seed],
                [ca.densify(ca.gradient(pairing, ca.vertcat(s.q, s.qd, s.qdd)))],
            ),
        ]
    return {function.name(): function for function in functions}
