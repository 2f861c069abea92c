"""Generalized momentum and its regressors, for the momentum observer (De Luca et al. 2006).

The generalized momentum p and its balance ṗ = u + τ_ext, with every model term linear in the
base parameters χ (the same χ as the regression (5), (6)):

- rigid model (1): p = M_rig(q) q̇ (M_rig = M + J_mot), and u = τ_m + β with
  β = C(q, q̇)ᵀ q̇ − G(q) − τ_f(q̇), since ṗ = M q̈ + Ṁ q̇ and Ṁ = C + Cᵀ for the Christoffel C;
- elastic model (2)–(3): the total momentum of links and motors, p = M(q) q̇ + J_mot θ̇. Summing
  (2) and (3) as in (4) gives ṗ = τ_m + τ_ext + Cᵀ q̇ − G − τ_fa(q̇) − τ_fm(θ̇): the stiffness
  torque K (q − θ) acts on both sides and cancels, so neither p nor β depends on K or on θ.

For the Christoffel-symbol C, (Cᵀ q̇)_i = ½ q̇ᵀ (∂M/∂q_i) q̇ = ∂T/∂q_i with the kinetic energy
T = ½ q̇ᵀ M q̇, which is how β is built (one reverse-mode gradient). With the base-parameter
substitution X = E χ (χ on the kept standard columns, zero elsewhere, as
:class:`identification.DynamicModel` does), p and β are linear in χ, so the momentum regressor
Y_p = ∂p/∂χ and the input regressor Y_u = ∂β/∂χ are exact: p = Y_p χ, β = Y_u χ.

The velocities v are q̇ (rigid) or (q̇, θ̇) stacked (elastic); nothing here needs an
acceleration. Functions are compiled on first use through :mod:`identification.compiled`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from filters.errors import DimensionError
from identification.compiled import CompiledLibrary, MappedFunctions
from identification.dynamics import DynamicModel
from identification.recent_calls import RecentCalls

RECENT_CALLS = {"momentum_values": 16, "momentum_terms": 8, "observer_bounds": 4}
"""Evaluations a :class:`MomentumModel` keeps per function, with a copy of their inputs: an
observer's residual evaluates p and β at six sets of states, its envelopes the terms at one (chunk
by chunk: the chunks of a 10 s record are kept whole and serve every gain), on each of the
analysis threads; the others are what analyses derive from the terms and keep for the next
one, by kind (:meth:`MomentumModel.derived`)."""

RECENT_BYTES = {
    "momentum_values": 32 * 2**20,
    "momentum_terms": 224 * 2**20,
    "observer_bounds": 16 * 2**20,
}
"""At most this much is kept per function (the oldest evaluations go first; a longer one is not
kept, and does not push the others out), so that long records cost time, not memory. The terms
of a 10 s record at 1 kHz of a 6-axis arm take 26 MiB (one chunk; Y_p and Y_u as their
structural non-zeros, :class:`RegressorPattern`), so that the eight kept calls fit: two threads'
runs each keep those of four, e.g. a run's estimated states and the true states of its
coverage, and the collision-free and the collision record of the head to head
(``workbench.study``). Its p and β
take 1 MB per evaluation, and the copy of its inputs as much again; the observer bounds derived
from the terms (four (N, n) arrays and the states they key on) 3–4 MB, of which four are kept:
the collision-free and the collision record of each of two threads in the head to head."""


@dataclass(frozen=True, eq=False)
class RegressorPattern:
    """Where the structural non-zeros of Y_p and Y_u are: flat indices i n_b + c, ascending.

    A joint's momentum and momentum input depend only on the links after it and on its own
    drive, so that most entries of Y_p and Y_u are zero at every state (tx40: 125 and 147 of
    6 × 52). The compiled functions give the non-zeros alone, in this order.

    Parameters
    ----------
    momentum, input : numpy.ndarray
        (nnz_p,) and (nnz_u,) int64 flat indices into an (n, n_b) regressor, ascending.
    n, n_b : int
        Joints and base parameters.
    """

    momentum: np.ndarray
    input: np.ndarray
    n: int
    n_b: int

    def matrix(self, values: ca.SX, which: str) -> ca.SX:
        """The (n, n_b) symbolic regressor from the (nnz, 1) expression of its non-zeros.

        Parameters
        ----------
        values : casadi.SX
            What ``momentum_terms`` gives for Y_p (``which="momentum"``) or Y_u (``"input"``).
        which : {"momentum", "input"}
            Whose pattern.

        Returns
        -------
        casadi.SX
            (n, n_b), zeros elsewhere.
        """
        flat = ca.SX.zeros(self.n * self.n_b, 1)
        flat[self._indices(which).tolist()] = values
        return ca.reshape(flat, self.n_b, self.n).T  # column-major: flat i n_b + c is (c, i)

    def dense(self, values: np.ndarray, which: str, columns=None) -> np.ndarray:
        """The (N, n, m) regressor on base columns ``columns`` from its non-zeros.

        Parameters
        ----------
        values : numpy.ndarray
            (N, nnz) non-zeros of Y_p (``which="momentum"``) or Y_u (``"input"``).
        which : {"momentum", "input"}
            Whose pattern.
        columns : array_like of int, optional
            The m base columns kept, in this order (default all n_b).

        Returns
        -------
        numpy.ndarray
            (N, n, m), zeros elsewhere.
        """
        flat = self._indices(which)
        columns = np.arange(self.n_b) if columns is None else np.asarray(columns, dtype=int)
        position = np.full(self.n_b, -1)
        position[columns] = np.arange(columns.size)
        axis, column = np.divmod(flat, self.n_b)
        kept = position[column] >= 0
        out = np.zeros((len(values), self.n * columns.size))
        out[:, axis[kept] * columns.size + position[column[kept]]] = values[:, kept]
        return out.reshape(len(values), self.n, columns.size)

    def _indices(self, which: str) -> np.ndarray:
        if which not in ("momentum", "input"):
            raise ValueError(f"regressor pattern {which!r}: use 'momentum' or 'input'")
        return self.momentum if which == "momentum" else self.input


@dataclass(frozen=True, eq=False)
class MomentumTerms:
    """The momentum model's terms along samples, Y_p and Y_u as their structural non-zeros.

    Parameters
    ----------
    momentum_values, input_values : numpy.ndarray
        (N, nnz_p) and (N, nnz_u): the non-zeros of Y_p and Y_u (``pattern``).
    momentum_jacobian : numpy.ndarray
        (N, n, n_v) ∂p/∂v (:meth:`MomentumModel.terms`).
    position_jacobian : numpy.ndarray
        (N, n, n) ∂p/∂q.
    pattern : RegressorPattern
        Where the non-zeros are.
    """

    momentum_values: np.ndarray
    input_values: np.ndarray
    momentum_jacobian: np.ndarray
    position_jacobian: np.ndarray
    pattern: RegressorPattern

    def window(self, rows: slice) -> MomentumTerms:
        """The same terms on a slice of the samples (views).

        Parameters
        ----------
        rows : slice
            The samples kept.

        Returns
        -------
        MomentumTerms
        """
        return MomentumTerms(
            self.momentum_values[rows], self.input_values[rows],
            self.momentum_jacobian[rows], self.position_jacobian[rows], self.pattern,
        )  # fmt: skip

    def regressors(self, columns=None) -> tuple[np.ndarray, np.ndarray]:
        """Y_p and Y_u, (N, n, m) each on the base columns ``columns``, zeros included.

        Parameters
        ----------
        columns : array_like of int, optional
            The m base columns (default all n_b).

        Returns
        -------
        tuple of numpy.ndarray
        """
        return (
            self.pattern.dense(self.momentum_values, "momentum", columns),
            self.pattern.dense(self.input_values, "input", columns),
        )


class MomentumModel:
    """Momentum p, momentum input β and their regressors for a :class:`DynamicModel`.

    Every method takes q (N, n) and the velocities: ``qd`` (N, n) and, for an elastic model,
    ``thetad`` (N, n) motor velocities after the reduction; single samples (n,) also work and
    lose their first axis. ``params`` is a base parameter vector χ* (default: the model's true
    :attr:`DynamicModel.base_values`). The arrays returned are read-only: the last
    :data:`RECENT_CALLS` evaluations are kept and returned again for the same inputs.

    Parameters
    ----------
    model : identification.DynamicModel
        The rigid or elastic model whose symbolic expressions and base parameters are used.
    """

    def __init__(self, model: DynamicModel):
        self.model = model
        self._evaluator: CompiledLibrary | MappedFunctions | None = None
        self._recent = RecentCalls(RECENT_CALLS, RECENT_BYTES)  # shared by the analyses' threads

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.model.n

    @property
    def n_v(self) -> int:
        """Number of velocities: n (rigid) or 2n (q̇ and θ̇, elastic)."""
        return 2 * self.n if self.model.elastic else self.n

    @property
    def functions(self) -> dict[str, ca.Function]:
        """The CasADi functions of the momentum and its regressors, by name.

        ``momentum_values(q, v, χ) -> (p, β)`` and
        ``momentum_terms(q, v, χ) -> (Y_p, Y_u, ∂p/∂v, ∂p/∂q)``, Y_p and Y_u as their
        structural non-zeros (:attr:`pattern`).
        """
        return self._symbolic[0]

    @property
    def regressor_columns(self) -> np.ndarray:
        """Base columns that are structurally non-zero in Y_p or Y_u (sorted indices).

        From the sparsity of the symbolic regressors: any other column is zero at every state,
        so it can be left out of anything computed from the regressors.
        """
        return self._symbolic[1]

    @property
    def pattern(self) -> RegressorPattern:
        """Where Y_p's and Y_u's structural non-zeros are (:class:`RegressorPattern`)."""
        return self._symbolic[2]

    @cached_property
    def _symbolic(self) -> tuple[dict[str, ca.Function], np.ndarray, RegressorPattern]:
        model, s = self.model, self.model.symbolic
        chi = ca.SX.sym("chi", model.n_b)
        as_base = ca.SX(np.eye(len(model.standard_values))[:, model.base.kept]) @ chi
        velocity = ca.vertcat(s.qd, s.thetad) if model.elastic else s.qd
        momentum, beta = _momentum_expressions(s)
        p_chi, beta_chi = (ca.substitute(e, s.standard, as_base) for e in (momentum, beta))

        def flat(expression):  # row-major (rows × columns) blocks, as DynamicModel returns
            return ca.densify(expression.T)

        kept = model.base.kept.tolist()
        regressors = [ca.jacobian(e, s.standard)[:, kept] for e in (momentum, beta)]
        used = np.zeros(model.n_b, dtype=bool)
        for regressor in regressors:
            used[regressor.sparsity().get_col()] = True
        flat_indices = []
        for regressor in regressors:  # (n_b × n) column by column: axis i, then columns c
            columns, axes = regressor.T.sparsity().get_triplet()
            flat_indices.append(np.asarray(axes, dtype=np.int64) * model.n_b + columns)
        pattern = RegressorPattern(*flat_indices, model.n, model.n_b)
        jacobians = [ca.jacobian(p_chi, velocity), ca.jacobian(p_chi, s.q)]
        inputs = [s.q, velocity, chi]
        functions = {
            "momentum_values": ca.Function(
                "momentum_values",
                inputs,
                [ca.densify(p_chi), ca.densify(beta_chi)],
                {"cse": True},  # as identification.model_functions
            ),
            "momentum_terms": ca.Function(
                "momentum_terms",
                inputs,
                [  # the regressors' structural non-zeros (pattern), the Jacobians whole
                    *(ca.vertcat(*regressor.T.nonzeros()) for regressor in regressors),
                    *(flat(e) for e in jacobians),
                ],
                {"cse": True},
            ),
        }
        return functions, np.flatnonzero(used), pattern

    def forget(self) -> None:
        """Forget the kept evaluations (:data:`RECENT_CALLS`)."""
        self._recent.clear()

    def derived(
        self, kind: str, inputs: list, derive: Callable[[list[np.ndarray]], list[np.ndarray]]
    ) -> list[np.ndarray]:
        """``derive(inputs)``, kept with the evaluations and returned again for equal inputs.

        What an analysis computes from this model's terms and the next analysis of the same
        states asks for again: one kind of result per key of :data:`RECENT_CALLS` beyond the
        model's own functions (``"observer_bounds"``: an observer's envelopes before its gain's
        filters, the same for every gain).

        Parameters
        ----------
        kind : str
            What is derived (a key of :data:`RECENT_CALLS`): results of one kind only are
            compared with each other.
        inputs : list of array_like
            Everything the result depends on (compared value for value).
        derive : callable
            ``derive(inputs) -> list of numpy.ndarray``.

        Returns
        -------
        list of numpy.ndarray
            The outputs, read-only.

        Raises
        ------
        KeyError
            For a kind that is not a key of :data:`RECENT_CALLS`.
        """
        return self._recent.evaluated(kind, inputs, derive)

    def _evaluate(
        self, name: str, inputs: list[np.ndarray], count: int, keep: bool = True
    ) -> list[np.ndarray]:
        """Evaluate, or return the read-only outputs of the same call among the last
        :data:`RECENT_CALLS` (a study evaluates the same states for every observer gain)."""
        return self._recent.evaluated(
            name, inputs, lambda arrays: self._evaluated(name, arrays, count), keep=keep
        )

    def compile(self) -> None:
        """Build (or load from the cache) the compiled functions now rather than on first use.

        Raises
        ------
        ToolchainError
            When the C compiler is missing or fails.
        """
        evaluator = self._functions_evaluator()
        if isinstance(evaluator, CompiledLibrary):
            evaluator.build()

    def _functions_evaluator(self) -> CompiledLibrary | MappedFunctions:
        if self._evaluator is None:
            functions = list(self.functions.values())
            if self.model.evaluation == "compiled":
                label = f"{self.model._label}_momentum"
                self._evaluator = CompiledLibrary(functions, label=label)
            else:
                self._evaluator = MappedFunctions(functions)
        return self._evaluator

    def _evaluated(self, name: str, inputs: list[np.ndarray], count: int) -> list[np.ndarray]:
        return self._functions_evaluator().evaluate(name, inputs, count)

    def _inputs(self, q, qd, thetad, params) -> tuple[list[np.ndarray], int, bool]:
        arrays = (q, qd) if not self.model.elastic else (q, qd, thetad)
        if self.model.elastic and thetad is None:
            raise DimensionError("the elastic model's momentum needs the motor velocities thetad")
        names = ("q", "qd", "thetad")[: len(arrays)]
        states, count, single = self.model._states(names, arrays)
        velocity = np.hstack(states[1:]) if len(states) > 2 else states[1]
        return [states[0], velocity, self.model._params(params)], count, single

    def values(
        self, q, qd, thetad=None, params=None, *, keep: bool = True
    ) -> tuple[np.ndarray, np.ndarray]:
        """The momentum p and the momentum input β (``u = τ_m + β``), each (N, n).

        Parameters
        ----------
        q, qd : array_like
            (N, n) or (n,) joint positions (rad) and velocities (rad/s).
        thetad : array_like, optional
            (N, n) or (n,) motor velocities after the reduction (rad/s); required for an
            elastic model, ignored for a rigid one.
        params : array_like, optional
            (n_b,) base parameters χ*; the model's :attr:`DynamicModel.base_values` by default.
        keep : bool
            Keep this evaluation among the last :data:`RECENT_CALLS`, or find it there; False
            evaluates it and keeps nothing (an online block, never asked for again).

        Returns
        -------
        p : numpy.ndarray
            M_rig q̇ (rigid) or M q̇ + J_mot θ̇ (elastic), N·m·s.
        beta : numpy.ndarray
            Cᵀ q̇ − G − τ_f (rigid) or Cᵀ q̇ − G − τ_fa − τ_fm (elastic), N·m.

        Raises
        ------
        DimensionError
            When a state or ``params`` has the wrong shape, or an elastic model gets no
            ``thetad``.
        """
        inputs, count, single = self._inputs(q, qd, thetad, params)
        p, beta = self._evaluate("momentum_values", inputs, count, keep)
        return (p[0], beta[0]) if single else (p, beta)

    def terms(
        self, q, qd, thetad=None, params=None, *, keep: bool = True
    ) -> tuple[np.ndarray, ...]:
        """Regressors and velocity Jacobians along the samples, in one evaluation.

        Parameters
        ----------
        q, qd : array_like
            (N, n) or (n,) joint positions (rad) and velocities (rad/s).
        thetad : array_like, optional
            (N, n) or (n,) motor velocities after the reduction (rad/s); required for an
            elastic model, ignored for a rigid one.
        params : array_like, optional
            (n_b,) base parameters χ*; the model's :attr:`DynamicModel.base_values` by default.
        keep : bool
            Keep this evaluation among the last :data:`RECENT_CALLS`, or find it there; False
            evaluates it and keeps nothing (a chunk of a long record: asked for again only after
            the record's other chunks).

        Returns
        -------
        momentum_regressor : numpy.ndarray
            (N, n, n_b) Y_p with p = Y_p χ (independent of ``params``).
        input_regressor : numpy.ndarray
            (N, n, n_b) Y_u with β = Y_u χ (independent of ``params``).
        momentum_jacobian : numpy.ndarray
            (N, n, n_v) ∂p/∂v: M_rig (rigid) or [M, diag J_mot] (elastic), with ``params``.
        position_jacobian : numpy.ndarray
            (N, n, n) J = ∂p/∂q, with ``params``. Since (Cᵀq̇)_i = ½ q̇ᵀ (∂M/∂q_i) q̇, the velocity
            sensitivity of the momentum input is ∂β/∂q̇ = Jᵀ − F_v (− F_va elastic; and
            ∂β/∂θ̇ = −F_vm), Coulomb friction aside: far cheaper than differentiating β.

        Raises
        ------
        DimensionError
            When a state or ``params`` has the wrong shape, or an elastic model gets no
            ``thetad``.
        """
        inputs, count, single = self._inputs(q, qd, thetad, params)
        terms = self._nonzero_terms(inputs, count, keep)
        shaped = (*terms.regressors(), terms.momentum_jacobian, terms.position_jacobian)
        for regressor in shaped[:2]:
            regressor.flags.writeable = False
        return tuple(s[0] for s in shaped) if single else shaped

    def nonzero_terms(self, q, qd, thetad=None, params=None, *, keep: bool = True) -> MomentumTerms:
        """:meth:`terms` with Y_p and Y_u as their structural non-zeros (no zeros written).

        What the observer's envelopes and coverage filter (:mod:`workbench.detection`): less
        than half of Y_p and Y_u, and kept so.

        Parameters
        ----------
        q, qd, thetad, params, keep
            As :meth:`terms`.

        Returns
        -------
        MomentumTerms
            Read-only arrays, of N = 1 sample for a single one.

        Raises
        ------
        DimensionError
            As :meth:`terms`.
        """
        inputs, count, _ = self._inputs(q, qd, thetad, params)
        return self._nonzero_terms(inputs, count, keep)

    def _nonzero_terms(self, inputs: list[np.ndarray], count: int, keep: bool) -> MomentumTerms:
        outputs = self._evaluate("momentum_terms", inputs, count, keep)
        jacobians = [
            out.reshape(count, self.n, width)
            for out, width in zip(outputs[2:], (self.n_v, self.n), strict=True)
        ]
        return MomentumTerms(outputs[0], outputs[1], *jacobians, self.pattern)

    def regressors(self, q, qd, thetad=None) -> tuple[np.ndarray, np.ndarray]:
        """Return the regressors (Y_p, Y_u), with p = Y_p χ and β = Y_u χ exactly.

        Parameters
        ----------
        q, qd : array_like
            (N, n) or (n,) joint positions (rad) and velocities (rad/s).
        thetad : array_like, optional
            (N, n) or (n,) motor velocities after the reduction (rad/s); required for an
            elastic model, ignored for a rigid one.

        Returns
        -------
        momentum_regressor, input_regressor : numpy.ndarray
            (N, n, n_b) each.

        Raises
        ------
        DimensionError
            When a state or ``params`` has the wrong shape, or an elastic model gets no
            ``thetad``.
        """
        momentum_regressor, input_regressor, _, _ = self.terms(q, qd, thetad)
        return momentum_regressor, input_regressor


def _momentum_expressions(s) -> tuple[ca.SX, ca.SX]:
    """p and β from the Newton–Euler torque expression, without forming M or C explicitly.

    M q̇ is the torque of the recursion at zero velocity and gravity with q̈ := q̇; then
    Cᵀq̇ = Ṁ q̇ − C q̇ (Ṁ = C + Cᵀ), with Ṁ q̇ = (∂(M q̇)/∂q) q̇ a forward directional derivative
    and C q̇ + G + τ_f the torque at q̈ = 0. Far fewer operations than Christoffel symbols.
    """
    n = s.q.numel()
    zeros = ca.SX.zeros(n)
    if s.elastic:
        link = s.torque[:n]
        at_rest = ca.substitute(
            link, ca.vertcat(s.qd, s.qdd, s.theta), ca.vertcat(zeros, s.qd, s.q)
        )
        link_momentum = at_rest - s.gravity
        bias = ca.substitute(link, ca.vertcat(s.qdd, s.theta), ca.vertcat(zeros, s.q))
        momentum = link_momentum + s.motor_inertia * s.thetad
        beta = ca.jtimes(link_momentum, s.q, s.qd) - bias - s.motor_friction
    else:
        at_rest = ca.substitute(s.torque, ca.vertcat(s.qd, s.qdd), ca.vertcat(zeros, s.qd))
        momentum = at_rest - s.gravity
        bias = ca.substitute(s.torque, s.qdd, zeros)
        beta = ca.jtimes(momentum, s.q, s.qd) - bias
    return momentum, beta
