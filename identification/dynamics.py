"""The dynamic model of a robot in regressor form, evaluated over many samples at once.

:class:`DynamicModel` exposes the paper's rigid model (1), (5) and elastic-joint model (2)–(4),
(6): inverse dynamics, M, C, G, friction, forward dynamics, the standard and the base regressor,
each vectorized over N samples and evaluable with another parameter vector (an estimate χ*, as
(17) needs). All of it derives from one symbolic model (:mod:`identification.symbolic`).
"""

from __future__ import annotations

import logging
import re
from functools import cached_property
from typing import Literal

import casadi as ca
import numpy as np

from filters.errors import ConfigError, DimensionError, ModelKindError
from identification.base_parameters import BaseParameters, base_parameters_from_observations
from identification.compiled import CompiledLibrary, MappedFunctions, c_compiler
from identification.robot import Robot
from identification.symbolic import SymbolicModel, build_symbolic_model

logger = logging.getLogger(__name__)

Evaluation = Literal["auto", "compiled", "mapped"]

BASE_SAMPLES = 120
"""Random states stacked to find the base parameters (n·120 rows for at most 16·n columns)."""


class DynamicModel:
    """Rigid (1) or elastic-joint (2)–(4) dynamic model of a robot, in regressor form (5), (6).

    Every evaluation method takes states of shape ``(N, n)`` (N samples) or ``(n,)`` (one sample,
    and the result loses its first axis), and an optional ``params``: a base parameter vector χ*
    of length :attr:`n_b` used instead of the robot's true base parameters :attr:`base_values`.

    Parameters
    ----------
    robot : Robot
        The robot (see :func:`identification.load_robot`).
    elastic : bool
        Build the elastic-joint model (2)–(4), (6); the robot must carry elastic data.
    evaluation : {"auto", "compiled", "mapped"}
        ``"compiled"``: generated C compiled with the system compiler and cached on disk (built on
        first use); ``"mapped"``: CasADi ``Function.map`` (slower, no compiler); ``"auto"``:
        compiled when a C compiler exists.
    seed : int
        Seed of the random states used to find the base parameters.

    Raises
    ------
    ValueError
        When ``elastic`` is asked of a robot without elastic data.
    """

    def __init__(
        self,
        robot: Robot,
        *,
        elastic: bool = False,
        evaluation: Evaluation = "auto",
        seed: int = 0,
    ):
        if elastic and not robot.is_elastic:
            raise ConfigError(f"robot {robot.name!r} has no elastic data (a [joint.elastic] table)")
        self.robot = robot
        self.elastic = elastic
        self.symbolic: SymbolicModel = build_symbolic_model(robot, elastic=elastic)
        self.standard_values = robot.standard_parameters(elastic=elastic)
        self.base = self._find_base_parameters(seed)
        self.base_values = self.base.from_standard(self.standard_values)
        self.functions = self._make_functions()
        if evaluation == "auto":
            evaluation = "compiled" if c_compiler() else "mapped"
            if evaluation == "mapped":
                logger.warning("no C compiler found: evaluating with CasADi map (slower)")
        self.evaluation = evaluation
        self._evaluators: dict[str, CompiledLibrary | MappedFunctions] = {}

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.robot.n

    @property
    def n_b(self) -> int:
        """Number of base parameters (n_b of (5), or n_b + n_f of (6) for the elastic model)."""
        return self.base.count

    @property
    def base_names(self) -> tuple[str, ...]:
        """Base parameter names (``ZZ1R``, ``XX2R``, …)."""
        return self.base.names

    @property
    def standard_names(self) -> tuple[str, ...]:
        """Standard parameter names, joint by joint."""
        return self.base.standard_names

    def _state_symbols(self) -> tuple[ca.SX, ...]:
        s = self.symbolic
        if self.elastic:
            return (s.q, s.qd, s.qdd, s.theta, s.thetad, s.thetadd)
        return (s.q, s.qd, s.qdd)

    def _find_base_parameters(self, seed: int) -> BaseParameters:
        states = self._state_symbols()
        function = ca.Function(
            "standard_regressor", list(states), [ca.densify(self.symbolic.standard_regressor().T)]
        )
        rng = np.random.default_rng(seed)
        limits = self.robot.q_limits
        positions = rng.uniform(limits[:, 0], limits[:, 1], size=(BASE_SAMPLES, self.n))
        samples = [positions] + [
            rng.uniform(-2.0, 2.0, size=(BASE_SAMPLES, self.n)) for _ in states[1:]
        ]
        if self.elastic:
            samples[3] = positions + rng.uniform(-0.05, 0.05, size=positions.shape)
        (flat,) = MappedFunctions([function]).evaluate("standard_regressor", samples, BASE_SAMPLES)
        rows = flat.reshape(BASE_SAMPLES, -1, len(self.standard_values))
        observations = rows.reshape(-1, rows.shape[2])
        names = self.robot.standard_parameter_names(elastic=self.elastic)
        return base_parameters_from_observations(observations, names)

    def _make_functions(self) -> dict[str, ca.Function]:
        s = self.symbolic
        n = self.n
        chi = ca.SX.sym("chi", self.n_b)
        as_base = ca.SX(np.eye(len(self.standard_values))[:, self.base.kept]) @ chi

        def with_chi(expression: ca.SX) -> ca.SX:
            return ca.densify(ca.substitute(expression, s.standard, as_base).T)

        regressor = ca.jacobian(s.torque, s.standard)[:, self.base.kept.tolist()]
        states = self._state_symbols()
        functions = [
            ca.Function("standard_regressor", list(states), [ca.densify(s.standard_regressor().T)]),
            ca.Function("regressor", list(states), [ca.densify(regressor.T)]),
            ca.Function("mass_matrix", [s.q, chi], [with_chi(s.mass_matrix)]),
            ca.Function("coriolis_matrix", [s.q, s.qd, chi], [with_chi(s.coriolis_matrix)]),
            ca.Function("gravity", [s.q, chi], [with_chi(s.gravity)]),
            ca.Function("friction", [s.qd, chi], [with_chi(s.friction)]),
            ca.Function("drive", [chi], [with_chi(s.motor_inertia), with_chi(s.stiffness)]),
        ]
        if self.elastic:
            functions += [
                ca.Function(
                    "link_torque", [s.q, s.qd, s.qdd, s.theta, chi], [with_chi(s.torque[:n])]
                ),
                ca.Function(
                    "motor_torque",
                    [s.q, s.theta, s.thetad, s.thetadd, chi],
                    [with_chi(s.torque[n:])],
                ),
                ca.Function("motor_friction", [s.thetad, chi], [with_chi(s.motor_friction)]),
            ]
        else:
            seed = ca.SX.sym("seed", regressor.shape[1], regressor.shape[0])
            pairing = ca.dot(seed, regressor.T)
            functions += [
                ca.Function("inverse_dynamics", [s.q, s.qd, s.qdd, chi], [with_chi(s.torque)]),
                ca.Function(
                    "regressor_vjp",
                    [s.q, s.qd, s.qdd, seed],
                    [ca.densify(ca.gradient(pairing, ca.vertcat(s.q, s.qd, s.qdd)))],
                ),
            ]
        return {function.name(): function for function in functions}

    @cached_property
    def _label(self) -> str:
        kind = "elastic" if self.elastic else "rigid"
        return re.sub(r"[^A-Za-z0-9]+", "_", f"{self.robot.name}_{kind}")

    def _evaluator(self, name: str) -> CompiledLibrary | MappedFunctions:
        if name not in self._evaluators:
            function = self.functions[name]
            if self.evaluation == "compiled":
                evaluator = CompiledLibrary([function], label=f"{self._label}_{name}")
            else:
                evaluator = MappedFunctions([function])
            self._evaluators[name] = evaluator
        return self._evaluators[name]

    def compile(self) -> None:
        """Build (or load from the cache) every compiled function now rather than on first use."""
        if self.evaluation == "compiled":
            for name in self.functions:
                self._evaluator(name).build()

    def _params(self, params: np.ndarray | None) -> np.ndarray:
        if params is None:
            return self.base_values
        params = np.asarray(params, dtype=float)
        if params.shape != (self.n_b,):
            raise DimensionError(
                f"params has shape {params.shape}; the {'elastic' if self.elastic else 'rigid'} "
                f"model of {self.robot.name!r} has {self.n_b} base parameters"
            )
        return params

    def _states(self, names: tuple[str, ...], arrays: tuple) -> tuple[list[np.ndarray], int, bool]:
        states = [np.asarray(array, dtype=float) for array in arrays]
        single = all(state.ndim == 1 for state in states)
        batched = [state[None, :] if state.ndim == 1 else state for state in states]
        counts = {state.shape[0] for state in batched}
        for name, state in zip(names, batched, strict=True):
            if state.ndim != 2 or state.shape[1] != self.n:
                raise DimensionError(
                    f"{name} has shape {np.shape(state)}; expected (N, {self.n}) or ({self.n},)"
                )
        if len(counts) > 1:
            shapes = ", ".join(f"{n} {s.shape}" for n, s in zip(names, batched, strict=True))
            raise DimensionError(f"states have different sample counts: {shapes}")
        return batched, counts.pop(), single

    def _call(
        self,
        name: str,
        names: tuple[str, ...],
        arrays: tuple,
        *,
        params=None,
        shape: tuple[int, ...],
        with_params: bool = True,
    ) -> np.ndarray:
        states, count, single = self._states(names, arrays)
        inputs = [*states, self._params(params)] if with_params else states
        (flat,) = self._evaluator(name).evaluate(name, inputs, count)
        result = flat.reshape(count, *shape)
        return result[0] if single else result

    def inverse_dynamics(self, q, qd, qdd, params=None) -> np.ndarray:
        """Joint torques τ = M_rig q̈ + C q̇ + G + F_v q̇ + F_s sign(q̇) of the rigid model (1).

        Parameters
        ----------
        q, qd, qdd : array_like
            (N, n) or (n,) joint positions (rad), velocities (rad/s), accelerations (rad/s²).
        params : array_like, optional
            (n_b,) base parameters χ* to use instead of the robot's.

        Returns
        -------
        numpy.ndarray
            (N, n) or (n,) torques (N·m).
        """
        self._require(elastic=False, what="inverse_dynamics")
        return self._call(
            "inverse_dynamics", ("q", "qd", "qdd"), (q, qd, qdd), params=params, shape=(self.n,)
        )

    def mass_matrix(self, q, params=None) -> np.ndarray:
        """Inertia matrix: M_rig = M + J_mot of (1) (rigid) or the link inertia M of (2) (elastic).

        Returns an (N, n, n) or (n, n) array (kg·m²).
        """
        return self._call("mass_matrix", ("q",), (q,), params=params, shape=(self.n, self.n))

    def coriolis_matrix(self, q, qd, params=None) -> np.ndarray:
        """Coriolis and centrifugal matrix C(q, q̇) of (1) (Christoffel symbols; Ṁ − 2C skew).

        Returns an (N, n, n) or (n, n) array (N·m·s/rad).
        """
        return self._call(
            "coriolis_matrix", ("q", "qd"), (q, qd), params=params, shape=(self.n, self.n)
        )

    def gravity(self, q, params=None) -> np.ndarray:
        """Gravity torques G(q) of (1), (N, n) or (n,) (N·m)."""
        return self._call("gravity", ("q",), (q,), params=params, shape=(self.n,))

    def friction(self, qd, params=None) -> np.ndarray:
        """Friction τ_f(q̇) = F_v q̇ + F_s sign(q̇) of (1), or joint-side τ_fa(q̇) of (2) (elastic)."""
        return self._call("friction", ("qd",), (qd,), params=params, shape=(self.n,))

    def motor_friction(self, thetad, params=None) -> np.ndarray:
        """Motor-side friction τ_fm(θ̇) = F_vm θ̇ + F_sm sign(θ̇) of (3) (elastic model)."""
        self._require(elastic=True, what="motor_friction")
        return self._call("motor_friction", ("thetad",), (thetad,), params=params, shape=(self.n,))

    def drive_constants(self, params=None) -> tuple[np.ndarray, np.ndarray]:
        """Diagonals of J_mot and K (K is zero in the rigid model) for the given parameters."""
        inertia, stiffness = self._evaluator("drive").evaluate("drive", [self._params(params)], 1)
        return inertia[0], stiffness[0]

    def forward_dynamics(self, q, qd, tau, params=None) -> np.ndarray:
        """Joint accelerations q̈ = M_rig⁻¹ (τ − C q̇ − G − τ_f) of the rigid model (1).

        ``tau`` is the global motion torque τ = τ_m + τ_ext, (N, n) or (n,).
        """
        self._require(elastic=False, what="forward_dynamics")
        zeros = np.zeros_like(np.asarray(qd, dtype=float))
        bias = self.inverse_dynamics(q, qd, zeros, params)
        mass = self.mass_matrix(q, params)
        rhs = np.asarray(tau, dtype=float) - bias
        return np.linalg.solve(mass, rhs[..., None])[..., 0]

    def forward_dynamics_elastic(self, q, qd, theta, thetad, tau_m, tau_ext=None, params=None):
        """Link and motor accelerations (q̈, θ̈) of the elastic model (2)–(3).

        q̈ = M⁻¹ (τ_ext − C q̇ − G − τ_fa − K (q − θ)), θ̈ = J_mot⁻¹ (τ_m − τ_fm + K (q − θ)).
        """
        self._require(elastic=True, what="forward_dynamics_elastic")
        zeros = np.zeros_like(np.asarray(qd, dtype=float))
        tau_ext = zeros if tau_ext is None else np.asarray(tau_ext, dtype=float)
        link_bias = self.link_torque(q, qd, zeros, theta, params)
        motor_bias = self.motor_torque(q, theta, thetad, zeros, params)
        inertia, _ = self.drive_constants(params)
        qdd = np.linalg.solve(self.mass_matrix(q, params), (tau_ext - link_bias)[..., None])[..., 0]
        return qdd, (np.asarray(tau_m, dtype=float) - motor_bias) / inertia

    def link_torque(self, q, qd, qdd, theta, params=None) -> np.ndarray:
        """Left-hand side of the link equation (2): M q̈ + C q̇ + G + τ_fa + K (q − θ) (= τ_ext)."""
        self._require(elastic=True, what="link_torque")
        return self._call(
            "link_torque",
            ("q", "qd", "qdd", "theta"),
            (q, qd, qdd, theta),
            params=params,
            shape=(self.n,),
        )

    def motor_torque(self, q, theta, thetad, thetadd, params=None) -> np.ndarray:
        """Left-hand side of the motor equation (3): J_mot θ̈ + τ_fm − K (q − θ) (= τ_m)."""
        self._require(elastic=True, what="motor_torque")
        return self._call(
            "motor_torque",
            ("q", "theta", "thetad", "thetadd"),
            (q, theta, thetad, thetadd),
            params=params,
            shape=(self.n,),
        )

    def total_torque(self, q, qd, qdd, theta, thetad, thetadd, params=None) -> np.ndarray:
        """Left-hand side of the summed equation (4) (= τ_m + τ_ext): (2) plus (3)."""
        return self.link_torque(q, qd, qdd, theta, params) + self.motor_torque(
            q, theta, thetad, thetadd, params
        )

    def standard_regressor(self, *states) -> np.ndarray:
        """The standard regressor ∂τ/∂X: (N, n, n_s) rigid, (N, 2n, n_s) elastic.

        States are ``(q, qd, qdd)`` for the rigid model and ``(q, qd, qdd, theta, thetad,
        thetadd)`` for the elastic one.
        """
        return self._regressor("standard_regressor", states, len(self.standard_values))

    def regressor(self, *states) -> np.ndarray:
        """The base regressor φ_rig of (5), (N, n, n_b), or φ_fl of (6), (N, 2n, n_b).

        Rigid: ``regressor(q, qd, qdd)``, with φ_rig χ = τ_m + τ_ext. Elastic:
        ``regressor(q, qd, qdd, theta, thetad, thetadd)``, whose first n rows times χ_fl give the
        link equation (2) (zero without external torque) and last n rows the motor torque (3).
        """
        return self._regressor("regressor", states, self.n_b)

    def regressor_vjp(self, q, qd, qdd, seed) -> np.ndarray:
        """Gradient of ⟨seed, φ_rig(q, q̇, q̈)⟩ with respect to (q, q̇, q̈), sample by sample.

        The reverse-mode derivative of the base regressor (5) that trajectory optimization needs:
        for a criterion f(W) with ∂f/∂φ_k = seed_k, it returns ∂f/∂(q_k, q̇_k, q̈_k).

        Parameters
        ----------
        q, qd, qdd : array_like
            (N, n) states.
        seed : array_like
            (N, n, n_b) weights of the regressor entries.

        Returns
        -------
        numpy.ndarray
            (N, 3 n): derivatives with respect to q, then q̇, then q̈.
        """
        self._require(elastic=False, what="regressor_vjp")
        states, count, _ = self._states(("q", "qd", "qdd"), (q, qd, qdd))
        seed = np.asarray(seed, dtype=float)
        if seed.shape != (count, self.n, self.n_b):
            raise DimensionError(
                f"seed has shape {seed.shape}; expected ({count}, {self.n}, {self.n_b})"
            )
        # CasADi takes the (n_b, n) seed matrix column-major: the row-major (n, n_b) block.
        (flat,) = self._evaluator("regressor_vjp").evaluate(
            "regressor_vjp", [*states, seed.reshape(count, -1)], count
        )
        return flat

    def _regressor(self, name: str, states: tuple, columns: int) -> np.ndarray:
        names = ("q", "qd", "qdd", "theta", "thetad", "thetadd")[: 6 if self.elastic else 3]
        if len(states) != len(names):
            raise DimensionError(f"{name} takes {len(names)} state arrays ({', '.join(names)})")
        rows = 2 * self.n if self.elastic else self.n
        return self._call(name, names, states, shape=(rows, columns), with_params=False)

    def _require(self, *, elastic: bool, what: str) -> None:
        if self.elastic != elastic:
            kind = "an elastic" if elastic else "a rigid"
            hint = "" if elastic else " (use link_torque, motor_torque or total_torque)"
            raise ModelKindError(f"{what} needs {kind} model{hint}")
