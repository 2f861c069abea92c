"""The dynamic model of a robot in regressor form, evaluated over many samples at once.

:class:`DynamicModel` exposes the paper's rigid model (1), (5) and elastic-joint model (2)–(4),
(6): inverse dynamics, M, C, G, friction, forward dynamics, the standard and the base regressor,
each vectorized over N samples and evaluable with another parameter vector (an estimate χ*, as
(17) needs). All of it derives from one symbolic model (:mod:`identification.symbolic`), whose
base parameters and CasADi functions :mod:`identification.model_functions` builds; the methods of
the elastic-joint equations (2)–(4) come from :mod:`identification.elastic_dynamics`.
"""

from __future__ import annotations

import hashlib
import logging
import pickle
import re
import threading
import weakref
from collections import OrderedDict
from functools import cached_property
from typing import TYPE_CHECKING, Literal

import casadi as ca
import numpy as np

from filters.errors import ConfigError, DimensionError, ModelKindError
from identification.base_parameters import BaseParameters
from identification.compiled import CompiledLibrary, MappedFunctions
from identification.elastic_dynamics import ElasticJointDynamics
from identification.model_functions import find_base_parameters, model_functions
from identification.recent_calls import RecentCalls
from identification.robot import Robot
from identification.symbolic import SymbolicModel, build_symbolic_model
from identification.toolchain import c_compiler

if TYPE_CHECKING:
    from identification.momentum import MomentumModel

logger = logging.getLogger(__name__)

Evaluation = Literal["auto", "compiled", "mapped"]

RECENT_MODELS = 16
"""How many robots' symbolic models, base parameters and CasADi functions a process keeps."""

SHARED_CALLS = {
    "inverse_dynamics": 8,
    "mass_matrix": 8,
    "coriolis_matrix": 8,
    "regressor": 3,
    "friction": 8,
    "motor_friction": 4,
}
"""Evaluations a :class:`DynamicModel` keeps per function for its callers that ask to share them
(``shared=True``; :class:`identification.recent_calls.RecentCalls`): a study evaluates the true
motion's regressor and inverse dynamics for every χ* and filter of a trajectory, M*, C* for
the differentiation error (21) and its worst case, and the friction at unit velocities (its
constants per axis) of each χ* in every run's envelopes."""

SHARED_BYTES = {
    "inverse_dynamics": 8 * 2**20,
    "mass_matrix": 24 * 2**20,
    "coriolis_matrix": 24 * 2**20,
    "regressor": 80 * 2**20,
    "friction": 2**20,
    "motor_friction": 2**20,
}
"""At most this much is kept per function: the regressor of 10 s at 1 kHz of a 6-axis arm takes
26 MB, so that three are kept (a record's true motion, for the error terms δτ^p (21) and the
Monte Carlo of every χ* and filter, and its estimated states of a filter, for σ_p of every χ*);
M* or C* of such a record take 3 MB."""

_recent_parts: OrderedDict[str, tuple[SymbolicModel, BaseParameters, dict[str, ca.Function]]]
_recent_parts = OrderedDict()
_recent_parts_lock = threading.Lock()


def _model_parts(
    robot: Robot, *, elastic: bool, seed: int
) -> tuple[SymbolicModel, BaseParameters, dict[str, ca.Function]]:
    """The symbolic model, base parameters and CasADi functions of ``robot``, built once.

    Building them takes 1–3 s (the base parameters' rank tests and CasADi's common-subexpression
    pass); a study, a campaign or an identification builds the model of one robot many times.
    They are kept for the :data:`RECENT_MODELS` last robots, keyed by the SHA-256 of the
    robot's whole content (a robot changed in place is another key), the model kind and the
    seed. All three are immutable (CasADi expressions and functions, a frozen dataclass whose
    arrays are made read-only).
    """
    key = hashlib.sha256(pickle.dumps((robot, elastic, seed))).hexdigest()
    with _recent_parts_lock:
        if key in _recent_parts:
            _recent_parts.move_to_end(key)
            return _recent_parts[key]
    symbolic = build_symbolic_model(robot, elastic=elastic)
    base = find_base_parameters(symbolic, robot, seed=seed)
    base.kept.flags.writeable = base.regrouping.flags.writeable = False
    parts = (symbolic, base, model_functions(symbolic, base))
    with _recent_parts_lock:
        _recent_parts[key] = parts
        while len(_recent_parts) > RECENT_MODELS:
            _recent_parts.popitem(last=False)
    return parts


class DynamicModel(ElasticJointDynamics):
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
    ConfigError
        From the constructor, when ``elastic`` is asked of a robot without elastic data.
    DimensionError
        From the evaluation methods, when a state array is not ``(N, n)`` or ``(n,)``, the states
        differ in sample count, ``params`` is not ``(n_b,)``, the regressors get the wrong
        number of state arrays, or the ``seed`` of :meth:`regressor_vjp` is not (N, n, n_b).
    ModelKindError
        From a method of one model kind asked of the other: :meth:`inverse_dynamics`,
        :meth:`forward_dynamics` and :meth:`regressor_vjp` need the rigid model;
        :meth:`motor_friction`, :meth:`forward_dynamics_elastic`, :meth:`link_torque` and
        :meth:`motor_torque` the elastic one.
    ToolchainError
        With ``evaluation="compiled"``, on the first evaluation of a function (or in
        :meth:`compile`) when the C compiler is missing or fails.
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
        self.symbolic, self.base, self.functions = _model_parts(robot, elastic=elastic, seed=seed)
        self.standard_values = robot.standard_parameters(elastic=elastic)
        self.base_values = self.base.from_standard(self.standard_values)
        if evaluation == "auto":
            evaluation = "compiled" if c_compiler() else "mapped"
            if evaluation == "mapped":
                logger.warning("no C compiler found: evaluating with CasADi map (slower)")
        self.evaluation = evaluation
        self._evaluators: dict[str, CompiledLibrary | MappedFunctions] = {}
        self._shared = RecentCalls(SHARED_CALLS, SHARED_BYTES)  # the analyses' threads share it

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

    @cached_property
    def momentum(self) -> MomentumModel:
        """The generalized momentum p, its input β and their regressors (observer, (16)–(19)).

        Kept on the model and referring to it weakly: no reference cycle, so that the model,
        its momentum model and the evaluations both keep are freed as soon as the model is let
        go (not at the next collection of cycles). Hold the model while using it.
        """
        from identification.momentum import MomentumModel  # it builds on this module

        return MomentumModel(weakref.proxy(self))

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
        """Build (or load from the cache) every compiled function now rather than on first use.

        Raises
        ------
        ToolchainError
            When the C compiler is missing or fails.
        """
        if self.evaluation == "compiled":
            for name in self.functions:
                self._evaluator(name).build()

    def forget_shared(self) -> None:
        """Forget the evaluations kept for ``shared=True`` callers, and the momentum model's.

        The momentum model's are its terms and values and what analyses derived from them
        (:meth:`identification.momentum.MomentumModel.derived`).

        A benchmark's repeats then time the evaluations, not a look-up of the first.
        """
        self._shared.clear()
        if "momentum" in self.__dict__:
            self.momentum.forget()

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
        out: np.ndarray | None = None,
        shared: bool = False,
    ) -> np.ndarray:
        states, count, single = self._states(names, arrays)
        inputs = [*states, self._params(params)] if with_params else states
        if shared and out is not None:
            raise ValueError(f"{name}: a shared evaluation is read-only; it takes no out")
        if shared:
            (flat,) = self._shared.evaluated(
                name, inputs, lambda given: self._evaluator(name).evaluate(name, given, count)
            )
        else:
            given = None if out is None else [self._output(name, out, (count, *shape))]
            (flat,) = self._evaluator(name).evaluate(name, inputs, count, given)
        result = flat.reshape(count, *shape)
        return result[0] if single else result

    @staticmethod
    def _output(name: str, out: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
        """``out`` as the compiled evaluation writes it, (N, entries per sample)."""
        if out.shape != shape or not out.flags.c_contiguous:
            expected = f"expected C-contiguous {shape}"
            raise DimensionError(f"{name}: out has shape {out.shape}, {expected}")
        return out.reshape(shape[0], -1)

    def inverse_dynamics(self, q, qd, qdd, params=None, *, shared: bool = False) -> np.ndarray:
        """Joint torques τ = M_rig q̈ + C q̇ + G + F_v q̇ + F_s sign(q̇) of the rigid model (1).

        Parameters
        ----------
        q, qd, qdd : array_like
            (N, n) or (n,) joint positions (rad), velocities (rad/s), accelerations (rad/s²).
        params : array_like, optional
            (n_b,) base parameters χ* to use instead of the robot's.
        shared : bool
            Return a read-only result kept for equal inputs, the same array for every caller
            that asks with the same values (the last :data:`SHARED_CALLS` evaluations).

        Returns
        -------
        numpy.ndarray
            (N, n) or (n,) torques (N·m).
        """
        self._require(elastic=False, what="inverse_dynamics")
        states = ("q", "qd", "qdd"), (q, qd, qdd)
        shape = (self.n,)
        return self._call("inverse_dynamics", *states, params=params, shape=shape, shared=shared)

    def mass_matrix(self, q, params=None, *, shared: bool = False) -> np.ndarray:
        """Inertia matrix: M_rig = M + J_mot of (1) (rigid) or the link inertia M of (2) (elastic).

        Parameters
        ----------
        q : array_like
            (N, n) or (n,) joint positions (rad).
        params : array_like, optional
            (n_b,) base parameters χ* to use instead of the robot's :attr:`base_values`.
        shared : bool
            Return a read-only result kept for equal inputs, the same array for every caller
            that asks with the same values (the last :data:`SHARED_CALLS` evaluations).

        Returns
        -------
        numpy.ndarray
            (N, n, n) or (n, n) inertia matrices (kg·m²).
        """
        shape = (self.n, self.n)
        return self._call("mass_matrix", ("q",), (q,), params=params, shape=shape, shared=shared)

    def coriolis_matrix(self, q, qd, params=None, *, shared: bool = False) -> np.ndarray:
        """Coriolis and centrifugal matrix C(q, q̇) of (1) (Christoffel symbols; Ṁ − 2C skew).

        Parameters
        ----------
        q, qd : array_like
            (N, n) or (n,) joint positions (rad) and velocities (rad/s).
        params : array_like, optional
            (n_b,) base parameters χ* to use instead of the robot's :attr:`base_values`.
        shared : bool
            Return a read-only result kept for equal inputs, the same array for every caller
            that asks with the same values (the last :data:`SHARED_CALLS` evaluations).

        Returns
        -------
        numpy.ndarray
            (N, n, n) or (n, n) matrices (N·m·s/rad).
        """
        states, shape = (("q", "qd"), (q, qd)), (self.n, self.n)
        return self._call("coriolis_matrix", *states, params=params, shape=shape, shared=shared)

    def gravity(self, q, params=None) -> np.ndarray:
        """Gravity torques G(q) of (1) and (2).

        Parameters
        ----------
        q : array_like
            (N, n) or (n,) joint positions (rad).
        params : array_like, optional
            (n_b,) base parameters χ* to use instead of the robot's :attr:`base_values`.

        Returns
        -------
        numpy.ndarray
            (N, n) or (n,) torques (N·m).
        """
        return self._call("gravity", ("q",), (q,), params=params, shape=(self.n,))

    def friction(self, qd, params=None, *, shared: bool = False) -> np.ndarray:
        """Friction τ_f(q̇) = F_v q̇ + F_s sign(q̇) of (1), or joint-side τ_fa(q̇) of (2) (elastic).

        Parameters
        ----------
        qd : array_like
            (N, n) or (n,) joint velocities (rad/s).
        params : array_like, optional
            (n_b,) base parameters χ* to use instead of the robot's :attr:`base_values`.
        shared : bool
            As :meth:`inverse_dynamics`'s.

        Returns
        -------
        numpy.ndarray
            (N, n) or (n,) torques (N·m).
        """
        return self._call("friction", ("qd",), (qd,), params=params, shape=(self.n,), shared=shared)

    def drive_constants(self, params=None) -> tuple[np.ndarray, np.ndarray]:
        """Return the diagonals of J_mot and K of (1)–(3) for the given parameters.

        Parameters
        ----------
        params : array_like, optional
            (n_b,) base parameters χ* to use instead of the robot's :attr:`base_values`.

        Returns
        -------
        motor_inertia : numpy.ndarray
            (n,) J_mot (kg·m²).
        stiffness : numpy.ndarray
            (n,) K (N·m/rad), zero in the rigid model.
        """
        inertia, stiffness = self._evaluator("drive").evaluate("drive", [self._params(params)], 1)
        return inertia[0], stiffness[0]

    def forward_dynamics(self, q, qd, tau, params=None) -> np.ndarray:
        """Joint accelerations q̈ = M_rig⁻¹ (τ − C q̇ − G − τ_f) of the rigid model (1).

        Parameters
        ----------
        q, qd : array_like
            (N, n) or (n,) joint positions (rad) and velocities (rad/s).
        tau : array_like
            (N, n) or (n,) global motion torque τ = τ_m + τ_ext (N·m).
        params : array_like, optional
            (n_b,) base parameters χ* to use instead of the robot's :attr:`base_values`.

        Returns
        -------
        numpy.ndarray
            (N, n) or (n,) joint accelerations (rad/s²).
        """
        self._require(elastic=False, what="forward_dynamics")
        zeros = np.zeros_like(np.asarray(qd, dtype=float))
        bias = self.inverse_dynamics(q, qd, zeros, params)
        mass = self.mass_matrix(q, params)
        rhs = np.asarray(tau, dtype=float) - bias
        return np.linalg.solve(mass, rhs[..., None])[..., 0]

    def standard_regressor(self, *states) -> np.ndarray:
        """The standard regressor ∂τ/∂X in the standard parameters X.

        Parameters
        ----------
        *states : array_like
            ``q, qd, qdd`` (rigid) or ``q, qd, qdd, theta, thetad, thetadd`` (elastic), each
            (N, n) or (n,), in rad, rad/s, rad/s².

        Returns
        -------
        numpy.ndarray
            (N, n, n_s) rigid, (N, 2n, n_s) elastic: rows of τ of (1), or of (2) then (3).
        """
        return self._regressor("standard_regressor", states, len(self.standard_values))

    def regressor(self, *states, out: np.ndarray | None = None, shared: bool = False) -> np.ndarray:
        """The base regressor φ_rig of (5) or φ_fl of (6).

        Rigid: ``regressor(q, qd, qdd)``, with φ_rig χ = τ_m + τ_ext. Elastic:
        ``regressor(q, qd, qdd, theta, thetad, thetadd)``, whose first n rows times χ_fl give the
        link equation (2) (zero without external torque) and last n rows the motor torque (3).

        Parameters
        ----------
        *states : array_like
            The states, each (N, n), in rad, rad/s, rad/s² (or (n,) without ``out``).
        out : numpy.ndarray, optional
            C-contiguous float64 (N, n, n_b) or (N, 2n, n_b) written by the compiled evaluation
            directly (no new array).
        shared : bool
            Return a read-only result kept for equal inputs, the same array for every caller
            that asks with the same values (the last :data:`SHARED_CALLS` evaluations); it
            takes no ``out``.

        Returns
        -------
        numpy.ndarray
            (N, n, n_b) rigid or (N, 2n, n_b) elastic (``out`` when given).

        Raises
        ------
        ValueError
            When both ``out`` and ``shared`` are given.
        """
        return self._regressor("regressor", states, self.n_b, out=out, shared=shared)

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

    def _regressor(
        self, name: str, states: tuple, columns: int, out=None, shared: bool = False
    ) -> np.ndarray:
        names = ("q", "qd", "qdd", "theta", "thetad", "thetadd")[: 6 if self.elastic else 3]
        if len(states) != len(names):
            raise DimensionError(f"{name} takes {len(names)} state arrays ({', '.join(names)})")
        rows = 2 * self.n if self.elastic else self.n
        return self._call(
            name, names, states, shape=(rows, columns), with_params=False, out=out, shared=shared
        )

    def _require(self, *, elastic: bool, what: str) -> None:
        if self.elastic != elastic:
            kind = "an elastic" if elastic else "a rigid"
            hint = "" if elastic else " (use link_torque, motor_torque or total_torque)"
            raise ModelKindError(f"{what} needs {kind} model{hint}")
