"""The direct residual (16) and the momentum observer head to head, on the same data and χ*.

:func:`compare_detectors` takes the study's co-simulated records (collision-free and with the
paper's collisions), one parameter estimate χ* with its covariance, the differentiation schemes
of the direct residual and the observer gains, and returns a :class:`DetectorComparison`: per
detector (``direct-D1``, ``direct-D2``, ``observer-K30`` …) and axis, the median adaptive
threshold on the free run, the minimum detectable amplitude (median threshold over the collision
window, as :mod:`workbench.detection.verdicts`), the measured detection delay beside the lag's
prediction t_d = −ln(1 − h/F)/K_O (h the threshold at the onset), false alarms, and verdicts stated
from those numbers. :func:`observer_coverage_rows` is the Monte Carlo coverage of the observer's
parametric envelope, as :mod:`workbench.detection.coverage` does for the direct residual.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from filters import DiscreteFilter
from workbench.detection.coverage import excursion_rates, nominal_rate
from workbench.detection.elastic import elastic_envelopes, elastic_residual
from workbench.detection.envelopes import Envelopes, envelopes, motion_bounds, parametric_sigma
from workbench.detection.momentum import (
    MomentumObserver,
    ObserverAnalysis,
    observer_residual,
    true_velocities,
)
from workbench.detection.momentum_envelopes import observer_envelopes, observer_phi
from workbench.detection.residuals import coulomb_indices, estimate_states, rigid_residual
from workbench.detection.uncertainty import ParameterUncertainty, derived_seed
from workbench.detection.verdicts import Collision, count_excursions, detect
from workbench.study.verdicts import comparison_verdicts

DEFAULT_GAINS = (10.0, 30.0, 100.0)


@dataclass(frozen=True)
class DetectorRun:
    """One detector on the free and the collision record: residuals and thresholds (N, n)."""

    detector: str
    free_residual: np.ndarray
    free_threshold: np.ndarray
    collision_residual: np.ndarray
    collision_threshold: np.ndarray
    gain: float | None


@dataclass(frozen=True)
class DetectorComparison:
    """The comparison table, its verdicts and the runs behind them.

    Attributes
    ----------
    table : pandas.DataFrame
        One row per detector and axis: ``detector, axis, threshold_median, min_detectable,
        deadline_s, min_detectable_by_deadline, detected, delay_s, predicted_delay_s,
        false_alarms_free, false_alarms`` (:func:`comparison_rows`).
    verdicts : tuple of str
        Where each detector is favourable, stated from the table.
    runs : tuple of DetectorRun
    """

    table: pd.DataFrame
    verdicts: tuple[str, ...]
    runs: tuple[DetectorRun, ...]

    def to_frame(self) -> pd.DataFrame:
        """The comparison table."""
        return self.table.copy()


def _bounds(record, qd, qdd, skip: int, config, side="joint"):
    return motion_bounds(
        record, qd, qdd, skip=skip, source=config.bounds_from, ts=config.ts, side=side
    )


def observer_bounds(model, record, scheme, config, skip) -> dict:
    """v_max, a_max of the estimated motion (joint, and motor for elastic models), as keyword
    arguments of :func:`workbench.detection.momentum_envelopes.observer_envelopes`."""
    joint = estimate_states(record.q_meas, scheme)
    v_max, a_max = _bounds(record, joint.qd, joint.qdd, skip, config)
    bounds = {"v_max": v_max, "a_max": a_max}
    if model.elastic:
        motor = estimate_states(record.theta_meas, scheme)
        bounds["motor_bounds"] = _bounds(record, motor.qd, motor.qdd, skip, config, "motor")
        bounds["kappa_motor"] = config.kappa
    return bounds


def _direct(model, record, uncertainty, scheme, config, skip, formulation):
    if model.elastic:
        analysis, states, _ = elastic_residual(
            model, record, uncertainty, scheme, formulation, with_truth=False
        )
        joint, motor = states.joint, states.motor
        env = elastic_envelopes(
            model, states, uncertainty, scheme, formulation, timepts=record.timepts,
            joint_bounds=_bounds(record, joint.qd, joint.qdd, skip, config),
            motor_bounds=_bounds(record, motor.qd, motor.qdd, skip, config, "motor"),
            kappa_joint=config.kappa, kappa_motor=config.kappa, k=config.k,
        )  # fmt: skip
        return analysis.residual, env.threshold()
    analysis = rigid_residual(model, record, uncertainty, scheme, with_truth=False)
    s = analysis.states
    v_max, a_max = _bounds(record, s.qd, s.qdd, skip, config)
    env = envelopes(
        model, s, uncertainty, scheme, timepts=record.timepts, v_max=v_max, a_max=a_max,
        kappa=config.kappa, k=config.k,
    )  # fmt: skip
    return analysis.residual, env.threshold()


def observe(
    model,
    record,
    uncertainty: ParameterUncertainty,
    scheme: DiscreteFilter,
    observer: MomentumObserver,
    config,
    bounds: dict,
    *,
    with_truth: bool = True,
) -> tuple[ObserverAnalysis, Envelopes]:
    """The observer's residual (and, with the truth, its error terms) and its envelopes.

    Parameters
    ----------
    model : identification.DynamicModel
    record
        Co-simulated signals (:class:`workbench.simulation.recording.ClosedLoopResult`).
    uncertainty : ParameterUncertainty
        χ* and Σ_χ*.
    scheme : filters.DiscreteFilter
        The velocity filter.
    observer : MomentumObserver
    config
        A :class:`workbench.study.config.StudyConfig` (``kappa`` and ``k`` are used).
    bounds : dict
        The motion bounds, from :func:`observer_bounds`.
    with_truth : bool
        Also split the residual's error terms (simulation only).
    """
    analysis = observer_residual(
        model, record, uncertainty, scheme, observer, with_truth=with_truth
    )
    env = observer_envelopes(
        model, analysis.states, uncertainty, scheme, observer, timepts=record.timepts,
        kappa=config.kappa, k=config.k, **bounds,
    )  # fmt: skip
    return analysis, env


def _observer(model, record, uncertainty, scheme, observer, config, bounds):
    analysis, env = observe(
        model, record, uncertainty, scheme, observer, config, bounds, with_truth=False
    )
    return analysis.residual, env.threshold()


def detector_runs(
    model,
    free_record,
    collision_record,
    uncertainty: ParameterUncertainty,
    config,
    *,
    schemes: dict[str, DiscreteFilter],
    observer_scheme: DiscreteFilter,
    gains: Sequence[float] = DEFAULT_GAINS,
) -> list[DetectorRun]:
    """Residuals and adaptive thresholds of every detector on both records.

    ``config`` is a :class:`workbench.study.config.StudyConfig` (``ts, kappa, k, settle_time,
    bounds_from`` are used; for elastic models the direct residual runs in each of the config's
    formulations, labelled ``direct-fl1-D1``, ``direct-fl2-D1`` …, and the observer uses the
    total momentum). The observer's v_max, a_max come from the estimated motion of the
    collision-free record with ``observer_scheme`` (the same bounds for all detectors).
    """
    skip = round(config.settle_time / config.ts)
    runs = []
    formulations = config.residual_formulations() if model.elastic else ("rigid",)
    for formulation in formulations:
        prefix = f"direct-{formulation}-" if model.elastic else "direct-"
        for name, scheme in schemes.items():
            free = _direct(model, free_record, uncertainty, scheme, config, skip, formulation)
            hit = _direct(model, collision_record, uncertainty, scheme, config, skip, formulation)
            runs.append(DetectorRun(f"{prefix}{name}", *free, *hit, gain=None))
    bounds = observer_bounds(model, free_record, observer_scheme, config, skip)
    for gain in gains:
        observer = config.observer(gain)
        free = _observer(model, free_record, uncertainty, observer_scheme, observer, config, bounds)
        hit = _observer(
            model, collision_record, uncertainty, observer_scheme, observer, config, bounds
        )
        runs.append(DetectorRun(observer.label, *free, *hit, gain=float(gain)))
    return runs


def comparison_rows(
    run: DetectorRun, timepts, collisions, skip: int, *, deadline: float
) -> list[dict]:
    """The comparison table's rows of one detector, one per collision (= axis).

    With h the median threshold over the collision's window (:mod:`workbench.detection.verdicts`):

    - ``min_detectable`` is the smallest step the detector flags before the collision ends: h
      for the direct residual, which follows τ_ext without a lag of its own (its velocity and
      acceleration filters' few samples aside); h/(1 − e^{−K_O d}) for the observer, whose lag
      reaches F(1 − e^{−K_O t}) after t (d the collision's duration);
    - ``min_detectable_by_deadline`` is the same within t_max = min(``deadline``, d);
    - ``predicted_delay_s`` (observer only) is the lag's t_d = −ln(1 − h/F)/K_O for the step of
      amplitude F (inf where h ≥ F).
    """
    verdict = detect(
        timepts, run.collision_residual, run.collision_threshold, collisions, skip=skip
    )
    rows = []
    for collision, row in zip(collisions, verdict.table.to_dict("records"), strict=True):
        j = collision.axis - 1
        free_alarm = np.abs(run.free_residual[skip:, j]) > run.free_threshold[skip:, j]
        threshold = row["min_detectable"]
        window = min(deadline, collision.duration)
        smallest, by_deadline, predicted = threshold, threshold, np.nan  # direct: no lag
        if run.gain is not None:
            lag = MomentumObserver(run.gain)
            smallest = threshold / float(lag.step_fraction(collision.duration)[0])
            by_deadline = threshold / float(lag.step_fraction(window)[0])
            predicted = float(lag.step_delay(collision.amplitude, threshold)[0])
        rows.append(
            {
                "detector": run.detector,
                "axis": collision.axis,
                "threshold_median": float(np.median(run.free_threshold[skip:, j])),
                "amplitude": collision.amplitude,
                "threshold_window_median": threshold,
                "min_detectable": smallest,
                "deadline_s": window,
                "min_detectable_by_deadline": float(by_deadline),
                "detected": row["detected"],
                "delay_s": row["delay_s"],
                "predicted_delay_s": predicted,
                "false_alarms_free": count_excursions(free_alarm),
                "false_alarms": row["false_alarms"],
            }
        )
    return rows


def compare_detectors(
    model,
    free_record,
    collision_record,
    uncertainty: ParameterUncertainty,
    config,
    collisions: Sequence[Collision],
    *,
    schemes: dict[str, DiscreteFilter],
    observer_scheme: DiscreteFilter,
    gains: Sequence[float] = DEFAULT_GAINS,
) -> DetectorComparison:
    """Run the direct residual (each scheme) and the observer (each gain) on the same records
    and χ*, and compare them (module docstring). Rigid or elastic model (the direct residual
    then in each of the config's formulations, :func:`detector_runs`); ``config`` a
    StudyConfig."""
    skip = round(config.settle_time / config.ts)
    runs = detector_runs(
        model, free_record, collision_record, uncertainty, config,
        schemes=schemes, observer_scheme=observer_scheme, gains=gains,
    )  # fmt: skip
    timepts = np.asarray(collision_record.timepts)
    table = pd.DataFrame(
        [
            r
            for run in runs
            for r in comparison_rows(
                run, timepts, collisions, skip, deadline=config.detection_deadline
            )
        ]
    )
    return DetectorComparison(table=table, verdicts=comparison_verdicts(table), runs=tuple(runs))


def observer_coverage_rows(
    model,
    record,
    uncertainty,
    scheme,
    observer,
    config,
    *,
    skip: int,
    draws: int | None = None,
    computed: tuple | None = None,
    label: str | None = None,
) -> list[dict]:
    """Monte Carlo coverage of the observer's envelopes, one row per axis.

    Parametric part: χ = χ* − δχ, δχ ~ N(0, Σ) seeded draws; the fraction of samples (and of
    trajectories) where |Φ_O(true) δχ| leaves the online ±kσ_p (Φ_O at the estimated states) and
    the one at the true states. Differentiation part: the fraction of samples where the actual
    δr^d leaves its envelope, and whether it ever does.

    Parameters
    ----------
    computed : tuple, optional
        (ObserverAnalysis with the truth, Envelopes) of this record, uncertainty and observer,
        when already computed; else they are.
    label : str, optional
        What the draws' seed is derived from (with ``config.seed``); default the observer's
        label. The study passes each run's label, so that runs draw independently.
    """
    draws = draws or config.monte_carlo_draws
    bounds = None if computed else observer_bounds(model, record, scheme, config, skip)
    analysis, env = computed or observe(
        model, record, uncertainty, scheme, observer, config, bounds
    )
    phi = observer_phi(model, observer, true_velocities(record, elastic=model.elastic))
    phi[:, :, coulomb_indices(model.base_names)] = 0.0
    phi = phi[skip:]
    true_env = config.k * parametric_sigma(phi, uncertainty.covariance)
    rates = excursion_rates(
        phi, env.parametric[skip:], true_env, uncertainty.covariance, draws=draws,
        seed=derived_seed(config.seed, f"coverage-{label or observer.label}"),
    )  # fmt: skip
    outside_d = np.abs(analysis.differentiation_error[skip:]) > env.differentiation[skip:]
    return [
        {
            "detector": observer.label,
            "axis": j + 1,
            "draws": draws,
            "k": config.k,
            "nominal_rate": nominal_rate(config.k),
            "outside_p_rate": rates["online"][0, j],
            "outside_p_trajectories": rates["online"][1, j],
            "outside_p_rate_true_states": rates["true"][0, j],
            "outside_p_trajectories_true_states": rates["true"][1, j],
            "outside_d_rate": float(outside_d[:, j].mean()),
            "outside_d_any": bool(outside_d[:, j].any()),
        }
        for j in range(model.n)
    ]
