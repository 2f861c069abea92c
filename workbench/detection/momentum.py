"""The generalized-momentum residual (De Luca et al. 2006; Haddadin et al. 2017) and its errors.

With the momentum p = M(q) q̇ (total link and motor momentum M q̇ + J_mot θ̇ for elastic joints,
where the stiffness cancels, :mod:`identification.momentum`) and ṗ = u + τ_ext,
u = τ_m + Cᵀq̇ − G − τ_f, the observer

    r(t) = K_O [p̂(t) − p̂(0) − ∫₀ᵗ (τ_m + β̂ + r) ds],   β̂ = Ĉᵀq̇* − Ĝ − τ̂_f,

obeys ṙ = K_O (τ_ext − r) in the ideal case: r is τ_ext through a first-order lag of gain K_O
per axis, with the sign convention of the direct residual (16)–(18). It needs the velocity
estimates q̇* only (no q̈*). Its discrete forms, gains and lag are
:class:`workbench.detection.observer.MomentumObserver`.

Since p̂ and β̂ are linear in χ* (p̂ = Y_p χ*, β̂ = Y_u χ*), r(χ*) − r(χ) = Φ_O δχ exactly, with the
observer regressor Φ_O = L[g ΔY_p − c0 Y_u,k − c1 Y_u,k−1] (the regressors passed through the
observer's filter L), which gives σ_p as (21) does for the direct residual.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from filters import DiscreteFilter, velocity_from_position
from filters.errors import ConfigError, DimensionError
from identification import DynamicModel
from identification.momentum import MomentumModel
from workbench.detection.observer import MomentumObserver
from workbench.detection.residuals import without_coulomb
from workbench.detection.uncertainty import ParameterUncertainty
from workbench.simulation.recording import Recording, frame_from_blocks


def momentum_model(model: DynamicModel) -> MomentumModel:
    """The :class:`identification.momentum.MomentumModel` of a dynamic model, made once per model.

    It is kept on the model (:attr:`identification.DynamicModel.momentum`): a cache keyed on
    the models would keep every model a process made alive, with the evaluations each keeps. It
    refers to its model weakly: hold the model while using it (``momentum_model(DynamicModel(
    robot)).values(…)`` raises ``ReferenceError``, the model being gone).

    Parameters
    ----------
    model : identification.DynamicModel
        Rigid or elastic model.

    Returns
    -------
    identification.momentum.MomentumModel
        Its momentum p and input β terms, linear in the base parameters.
    """
    return model.momentum


@dataclass(frozen=True)
class VelocityStates:
    """Positions and velocity estimates q*, q̇* (and θ̇* of elastic joints) from a scheme.

    Parameters
    ----------
    q : numpy.ndarray
        (N, n) positions q* (rad).
    qd : numpy.ndarray
        (N, n) velocities q̇* (rad/s).
    thetad : numpy.ndarray or None
        (N, n) motor velocities θ̇* (rad/s) of elastic joints, else None.
    scheme : str
        Name of the velocity filter (``"true"`` for the plant's own states).
    """

    q: np.ndarray
    qd: np.ndarray
    thetad: np.ndarray | None
    scheme: str


def estimate_velocities(
    record: Recording, scheme: DiscreteFilter, *, elastic: bool
) -> VelocityStates:
    """q* = q_meas, q̇* = G q* and, for elastic joints, θ̇* = G θ*_meas (filters at rest).

    Parameters
    ----------
    record : Recording
        The encoders ``q_meas`` (and ``theta_meas``).
    scheme : filters.DiscreteFilter
        The velocity filter G.
    elastic : bool
        Also θ̇* of the motor encoders.

    Returns
    -------
    VelocityStates
        The estimated states.
    """
    thetad = velocity_from_position(scheme, record.theta_meas) if elastic else None
    q = np.asarray(record.q_meas, dtype=float)
    return VelocityStates(q, velocity_from_position(scheme, q), thetad, scheme.name)


def true_velocities(record: Recording, *, elastic: bool) -> VelocityStates:
    """The plant's q, q̇ (and θ̇) as states.

    Parameters
    ----------
    record : Recording
        Co-simulated signals with the plant's ``q``, ``qd`` (and ``thetad``).
    elastic : bool
        Also θ̇.

    Returns
    -------
    VelocityStates
        The true states, scheme ``"true"``.
    """
    return VelocityStates(record.q, record.qd, record.thetad if elastic else None, "true")


@dataclass(frozen=True)
class ObserverAnalysis:
    """The observer residual and, in simulation, its error terms (all (N, n), N·m).

    With the truth, r = L[τ_ext] + δr + δr_Coulomb + δr_T exactly, where δr = δr^p + δr^d.

    Parameters
    ----------
    timepts : numpy.ndarray
        (N,) time (s).
    residual : numpy.ndarray
        r, the observer output.
    momentum : numpy.ndarray
        p̂ = M̂(q*) q̇* (+ Ĵ_mot θ̇*), N·m·s.
    lagged_external : numpy.ndarray or None
        L[τ_ext]: the external torque through the lag (what r is ideally).
    exact_error : numpy.ndarray or None
        δr, Coulomb left out as in (20).
    parametric_error : numpy.ndarray or None
        δr^p = Φ_O(true states) δχ.
    differentiation_error : numpy.ndarray or None
        δr^d: the change of r from the true velocities to the estimates, with χ*.
    discretization_error : numpy.ndarray or None
        δr_T = r(true states, χ) − L[τ_ext]: the discrete form's error on the plant's motion.
    coulomb_error : numpy.ndarray or None
        The Coulomb part of r(χ*, estimates) − r(χ, truth).
    states : VelocityStates
        q*, q̇* (θ̇*) the observer ran on.
    observer : MomentumObserver
        Gain and discrete form.
    """

    timepts: np.ndarray
    residual: np.ndarray
    momentum: np.ndarray
    lagged_external: np.ndarray | None
    exact_error: np.ndarray | None
    parametric_error: np.ndarray | None
    differentiation_error: np.ndarray | None
    discretization_error: np.ndarray | None
    coulomb_error: np.ndarray | None
    states: VelocityStates
    observer: MomentumObserver

    @property
    def gap(self) -> np.ndarray | None:
        """The observer's ε in the study's summary: its discretization error δr_T.

        Not the same quantity as the direct residual's |(20) − (21)|: on co-simulated data δr_T
        also holds the plant's Coulomb friction jumping within a step at velocity reversals
        (measured on tx40 T1: 0.5–5 N·m there, growing with K_O, against 1e-4–3e-3 N·m
        elsewhere), which the observer's Coulomb envelope covers."""
        return self.discretization_error

    def to_frame(self) -> pd.DataFrame:
        """The residual, the momentum and the error terms as one table.

        Returns
        -------
        pandas.DataFrame
            Columns ``t``, ``r{j}``, ``p{j}`` and when known ``r_ext{j}``, ``dtau{j}``,
            ``dtau_p{j}``, ``dtau_d{j}``, ``eps{j}`` (δr_T), ``dtau_c{j}``.
        """
        blocks = {
            "r": self.residual,
            "p": self.momentum,
            "r_ext": self.lagged_external,
            "dtau": self.exact_error,
            "dtau_p": self.parametric_error,
            "dtau_d": self.differentiation_error,
            "eps": self.discretization_error,
            "dtau_c": self.coulomb_error,
        }
        return frame_from_blocks(self.timepts, blocks)


def _model_part(momentum: MomentumModel, observer, states: VelocityStates, params) -> np.ndarray:
    p, beta = momentum.values(states.q, states.qd, states.thetad, params)
    return observer.residual(p, beta, None)


def check_observer_inputs(
    model: DynamicModel,
    record: Recording,
    scheme: DiscreteFilter,
    observer: MomentumObserver,
    *,
    with_truth: bool,
    states: VelocityStates | None = None,
) -> None:
    """Refuse a record the observer cannot run on, before any work.

    Parameters
    ----------
    model : identification.DynamicModel
        Rigid or elastic model.
    record : Recording
        The signals to check.
    scheme : filters.DiscreteFilter
        The velocity filter, whose ``ts`` must be the observer's.
    observer : MomentumObserver
        Gain, sampling time and form.
    with_truth : bool
        Also require the plant's signals for the error terms.
    states : VelocityStates, optional
        Given states: then the encoders are not needed.

    Raises
    ------
    DimensionError
        A signal the run needs is missing (``theta_meas`` of an elastic plant; the plant's
        ``q``, ``qd``, ``tau_ext`` for the error terms) or ``tau_m`` is not (N, n).
    ConfigError
        The record, the velocity filter and the observer do not share one sampling time.
    """
    needed = ["timepts", "tau_m"] + ([] if states is not None else ["q_meas"])
    if model.elastic and states is None:
        needed.append("theta_meas")
    if with_truth:
        needed += ["q", "qd", "tau_ext"] + (["thetad"] if model.elastic else [])
    missing = [name for name in needed if getattr(record, name, None) is None]
    if missing:
        raise DimensionError(
            f"the observer's record has no {', '.join(missing)} (needed: {', '.join(needed)})"
        )
    timepts = np.asarray(record.timepts, dtype=float)
    shape = np.shape(record.tau_m)
    if shape != (timepts.size, model.n):
        raise DimensionError(f"tau_m has shape {shape}, expected ({timepts.size}, {model.n})")
    step = float(timepts[1] - timepts[0]) if timepts.size > 1 else observer.ts
    for what, ts in (("the record's time step", step), (f"filter {scheme.name}'s ts", scheme.ts)):
        if not math.isclose(ts, observer.ts, rel_tol=1e-6):
            raise ConfigError(
                f"{what} is {ts:g} s but the observer's ts is {observer.ts:g} s: they must agree"
            )


def observer_residual(
    model: DynamicModel,
    record: Recording,
    uncertainty: ParameterUncertainty,
    scheme: DiscreteFilter,
    observer: MomentumObserver,
    *,
    with_truth: bool = True,
    states: VelocityStates | None = None,
) -> ObserverAnalysis:
    """Run the momentum observer on recorded signals and split its error terms.

    Parameters
    ----------
    model : identification.DynamicModel
        Rigid or elastic model (true parameters :attr:`base_values`).
    record : Recording
        ``timepts``, ``q_meas``, ``tau_m`` (and ``theta_meas`` for elastic models); for the error
        terms the plant's ``q``, ``qd`` (``thetad``) and ``tau_ext``
        (a :class:`workbench.simulation.recording.ClosedLoopResult`).
    uncertainty : ParameterUncertainty
        χ* (and the truth, for δχ).
    scheme : filters.DiscreteFilter
        Velocity estimation q̇* = G q*.
    observer : MomentumObserver
        Gain and discrete form.
    with_truth : bool
        Compute the error terms.
    states : VelocityStates, optional
        Instead of estimating from ``record`` with ``scheme``.

    Returns
    -------
    ObserverAnalysis
        The residual, the momentum and, with the truth, the error terms.

    Raises
    ------
    DimensionError, ConfigError
        As :func:`check_observer_inputs`.
    """
    check_observer_inputs(model, record, scheme, observer, with_truth=with_truth, states=states)
    momentum = momentum_model(model)
    states = states or estimate_velocities(record, scheme, elastic=model.elastic)
    chi_star = uncertainty.estimate
    p, beta = momentum.values(states.q, states.qd, states.thetad, chi_star)
    residual = observer.residual(p, beta, np.asarray(record.tau_m, dtype=float))
    terms = dict.fromkeys(("lagged", "exact", "parametric", "differentiation", "discrete", "c"))
    if with_truth:
        terms = _error_terms(model, momentum, observer, record, states, chi_star, residual)
    return ObserverAnalysis(
        timepts=np.asarray(record.timepts),
        residual=residual,
        momentum=p,
        lagged_external=terms["lagged"],
        exact_error=terms["exact"],
        parametric_error=terms["parametric"],
        differentiation_error=terms["differentiation"],
        discretization_error=terms["discrete"],
        coulomb_error=terms["c"],
        states=states,
        observer=observer,
    )


def _error_terms(model, momentum, observer, record, states, chi_star, residual) -> dict:
    names, chi = model.base_names, model.base_values
    star, true = without_coulomb(chi_star, names), without_coulomb(chi, names)
    truth = true_velocities(record, elastic=model.elastic)
    est_star = _model_part(momentum, observer, states, star)
    true_star = _model_part(momentum, observer, truth, star)
    true_true = _model_part(momentum, observer, truth, true)
    lagged = observer.lag(np.asarray(record.tau_ext, dtype=float))
    truth_full = _model_part(momentum, observer, truth, chi)
    est_full = _model_part(momentum, observer, states, chi_star)
    tau_part = residual - est_full  # −L[τ_m]: the same for every state and parameter vector
    return {
        "lagged": lagged,
        "exact": est_star - true_true,
        "parametric": true_star - true_true,
        "differentiation": est_star - true_star,
        "discrete": truth_full + tau_part - lagged,
        "c": (est_full - est_star) - (truth_full - true_true),
    }
