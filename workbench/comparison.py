"""The direct residual (16) and the momentum observer head to head, on the same data and χ*.

:func:`compare_detectors` takes the study's co-simulated records (collision-free and with the
paper's collisions), one parameter estimate χ* with its covariance, the differentiation schemes
of the direct residual and the observer gains, and returns a :class:`DetectorComparison`: per
detector (``direct-D1``, ``direct-D2``, ``observer-K30`` …) and axis, the median adaptive
threshold on the free run, the minimum detectable amplitude (median threshold over the collision
window, as :mod:`workbench.detection`), the measured detection delay beside the lag's prediction
t_d = −ln(1 − h/F)/K_O (h the threshold at the onset), false alarms, and verdicts stated from
those numbers. :func:`observer_coverage_rows` is the Monte Carlo coverage of the observer's
parametric envelope, as :mod:`workbench.coverage` does for the direct residual.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from filters import DiscreteFilter
from workbench.coverage import excursion_rates, nominal_rate
from workbench.detection import Collision, count_excursions, detect
from workbench.elastic_residuals import elastic_envelopes, elastic_residual
from workbench.envelopes import envelopes, motion_bounds, parametric_sigma
from workbench.momentum import MomentumObserver, observer_residual, true_velocities
from workbench.momentum_envelopes import observer_envelopes, observer_phi
from workbench.residuals import coulomb_indices, estimate_states, rigid_residual
from workbench.uncertainty import ParameterUncertainty, derived_seed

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
    arguments of :func:`workbench.momentum_envelopes.observer_envelopes`."""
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


def _observer(model, record, uncertainty, scheme, observer, config, bounds):
    analysis = observer_residual(model, record, uncertainty, scheme, observer, with_truth=False)
    env = observer_envelopes(
        model, analysis.states, uncertainty, scheme, observer, timepts=record.timepts,
        kappa=config.kappa, k=config.k, **bounds,
    )  # fmt: skip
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

    ``config`` is a :class:`workbench.study_config.StudyConfig` (``ts, kappa, k, settle_time,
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
        observer = MomentumObserver(float(gain), ts=config.ts)
        free = _observer(model, free_record, uncertainty, observer_scheme, observer, config, bounds)
        hit = _observer(
            model, collision_record, uncertainty, observer_scheme, observer, config, bounds
        )
        runs.append(DetectorRun(observer.label, *free, *hit, gain=float(gain)))
    return runs


def comparison_rows(
    run: DetectorRun, timepts, collisions, skip: int, deadline: float = 0.05
) -> list[dict]:
    """The comparison table's rows of one detector, one per collision (= axis).

    ``min_detectable_by_deadline`` is the smallest step collision the detector would flag
    within ``deadline`` seconds: the observer's lag reaches F(1 − e^{−K_O t}), so it needs
    F = h/(1 − e^{−K_O·deadline}); the direct residual follows τ_ext without a lag, so its figure
    is its minimum detectable amplitude itself.
    """
    verdict = detect(
        timepts, run.collision_residual, run.collision_threshold, collisions, skip=skip
    )
    rows = []
    for collision, row in zip(collisions, verdict.table.to_dict("records"), strict=True):
        j = collision.axis - 1
        free_alarm = np.abs(run.free_residual[skip:, j]) > run.free_threshold[skip:, j]
        predicted = np.nan  # the direct residual has no lag to predict from
        by_deadline = row["min_detectable"]
        if run.gain is not None:
            by_deadline = by_deadline / -np.expm1(-run.gain * deadline)
            lag = MomentumObserver(run.gain)
            predicted = float(lag.step_delay(collision.amplitude, row["threshold_at_collision"])[0])
        rows.append(
            {
                "detector": run.detector,
                "axis": collision.axis,
                "threshold_median": float(np.median(run.free_threshold[skip:, j])),
                "min_detectable": row["min_detectable"],
                "deadline_s": deadline,
                "min_detectable_by_deadline": float(by_deadline),
                "detected": row["detected"],
                "delay_s": row["delay_s"],
                "predicted_delay_s": predicted,
                "false_alarms_free": count_excursions(free_alarm),
                "false_alarms": row["false_alarms"],
            }
        )
    return rows


def comparison_verdicts(table: pd.DataFrame) -> tuple[str, ...]:
    """Per axis the detector with the lowest minimum detectable amplitude and the fastest
    detection, and overall counts, from the numbers of ``table``."""
    verdicts = []
    for axis, group in table.groupby("axis"):
        best = group.loc[group["min_detectable"].idxmin()]
        detected = group[group["detected"]]
        fastest = detected.loc[detected["delay_s"].idxmin()] if len(detected) else None
        line = (
            f"axis {axis}: lowest minimum detectable amplitude {best['min_detectable']:.3g} N·m "
            f"with {best['detector']}"
        )
        direct = group[group["detector"].str.startswith("direct")]
        if (
            len(direct)
            and best["detector"] != direct.loc[direct["min_detectable"].idxmin()]["detector"]
        ):
            ref = direct.loc[direct["min_detectable"].idxmin()]
            line += f" ({_relation(ref['min_detectable'] / best['min_detectable'], ref)})"
        if fastest is not None:
            line += (
                f"; fastest detection {1e3 * fastest['delay_s']:.0f} ms with {fastest['detector']}"
            )
        verdicts.append(line)
    wins = table.loc[table.groupby("axis")["min_detectable"].idxmin(), "detector"].value_counts()
    verdicts.append(
        "lowest threshold per axis: "
        + ", ".join(f"{name} on {count} axes" for name, count in wins.items())
    )
    if "min_detectable_by_deadline" in table:
        quick = table.loc[table.groupby("axis")["min_detectable_by_deadline"].idxmin()]
        deadline = 1e3 * float(table["deadline_s"].iloc[0])
        verdicts.append(
            f"lowest amplitude detected within {deadline:g} ms (the observer's lag counted): "
            + ", ".join(f"{d} on {n} axes" for d, n in quick["detector"].value_counts().items())
        )
    alarms = table.groupby("detector")[["false_alarms_free", "false_alarms"]].sum()
    verdicts.append(
        "false alarms (free run / collision run, all axes): "
        + ", ".join(
            f"{d} {int(r.false_alarms_free)}/{int(r.false_alarms)}" for d, r in alarms.iterrows()
        )
    )
    return tuple(verdicts)


def _relation(ratio: float, reference) -> str:
    """How much lower than the reference detector, in words that survive a ratio near 1."""
    if ratio < 1.05:
        return f"on par with {reference['detector']}, within 5 %"
    return f"{ratio:.2g}× below {reference['detector']}"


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
            for r in comparison_rows(run, timepts, collisions, skip, config.detection_deadline)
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
    if computed is None:
        analysis = observer_residual(model, record, uncertainty, scheme, observer)
        env = observer_envelopes(
            model, analysis.states, uncertainty, scheme, observer, timepts=record.timepts,
            kappa=config.kappa, k=config.k, **observer_bounds(model, record, scheme, config, skip),
        )  # fmt: skip
    else:
        analysis, env = computed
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
