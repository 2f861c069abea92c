"""One configuration of the study: the detectors it runs, their χ*, and their summary rows.

:func:`workbench.study.run.run_study` and the campaigns (:mod:`workbench.campaign`) both build
on these, so that a campaign run and the study with the same inputs give the same rows.
"""

from __future__ import annotations

import numpy as np

from filters import DiscreteFilter
from identification import DynamicModel
from identification.compatibility import check_estimate_for
from identification.estimate import Estimate
from workbench.detection.detector import Detector
from workbench.detection.detectors import ElasticResidual, MomentumResidual, RigidResidual
from workbench.detection.kalman import KalmanDesign
from workbench.detection.kalman_detector import KalmanResidual
from workbench.detection.observer import MomentumObserver
from workbench.detection.runs import DetectorRun
from workbench.detection.uncertainty import (
    ParameterUncertainty,
    UConfiguration,
    derived_seed,
    draw_uncertainty,
    uncertainty_from_estimate,
)
from workbench.study.config import StudyConfig


def direct_detector(scheme: DiscreteFilter, name: str, formulation: str) -> Detector:
    """The direct residual with filter ``scheme`` (named ``name``) in ``formulation``.

    Parameters
    ----------
    scheme : filters.DiscreteFilter
        The differentiation filter.
    name : str
        Its name in the tables.
    formulation : {"rigid", "fl1", "fl2"}
        The rigid residual, or an elastic formulation.

    Returns
    -------
    Detector
    """
    if formulation == "rigid":
        return RigidResidual(scheme, name)
    return ElasticResidual(scheme, name, formulation)


def observer_detectors(
    observers: list[MomentumObserver], scheme: DiscreteFilter, name: str, *, elastic: bool
) -> list[MomentumResidual]:
    """One momentum-observer detector per observer, all with the velocity filter ``scheme``.

    Parameters
    ----------
    observers : list of MomentumObserver
        Gains and forms.
    scheme : filters.DiscreteFilter
        The velocity filter.
    name : str
        Its name in the tables.
    elastic : bool
        Total momentum of elastic joints.

    Returns
    -------
    list of MomentumResidual
    """
    return [MomentumResidual(observer, scheme, name, elastic) for observer in observers]


def kalman_detectors(
    designs: list[KalmanDesign], scheme: DiscreteFilter, name: str, *, elastic: bool = False
) -> list[KalmanResidual]:
    """One Kalman detector per design, all with the velocity filter ``scheme``.

    Parameters
    ----------
    designs : list of KalmanDesign
        Intensities, model and gain.
    scheme : filters.DiscreteFilter
        The velocity filter of ĥ and of the reversal zone.
    name : str
        Its name in the tables.
    elastic : bool
        The link-side form of an elastic-joint model.

    Returns
    -------
    list of KalmanResidual
    """
    return [KalmanResidual(design, scheme, name, elastic) for design in designs]


def draw_parameters(
    configuration: UConfiguration, model: DynamicModel, seed: int
) -> ParameterUncertainty:
    """χ* drawn from a U-configuration with the seed derived from ``seed`` and its name.

    Parameters
    ----------
    configuration : UConfiguration
        Its name and maximum %σ.
    model : identification.DynamicModel
        The true base parameters and their names.
    seed : int
        The study's or the run's seed.

    Returns
    -------
    ParameterUncertainty
    """
    return draw_uncertainty(
        configuration,
        model.base_names,
        model.base_values,
        seed=derived_seed(seed, configuration.name),
    )


def estimate_parameters(path: str, model: DynamicModel, label: str) -> ParameterUncertainty:
    """χ* and Σ_χ* of an identification estimate, refused when not the model's.

    Parameters
    ----------
    path : str
        The ``estimate.json`` file.
    model : identification.DynamicModel
        The study's model.
    label : str
        The uncertainty's name in the tables (``"estimate"``).

    Returns
    -------
    ParameterUncertainty

    Raises
    ------
    ConfigError
        The estimate is not of the model (:func:`identification.compatibility.check_estimate_for`).
    """
    estimate = Estimate.load(path)
    check_estimate_for(estimate, model, source=f"{path} (study.estimate)")
    return uncertainty_from_estimate(estimate, label=label)


def uncertainties_of(config: StudyConfig, model: DynamicModel) -> dict[str, ParameterUncertainty]:
    """χ* and Σ_χ* of each of the config's uncertainties.

    Drawn U-configurations (seeded by the config's seed and the name) or the identification
    estimate.

    Parameters
    ----------
    config : StudyConfig
        Its ``uncertainties``, ``estimate`` and ``seed``.
    model : identification.DynamicModel
        The study's model.

    Returns
    -------
    dict
        Name → ParameterUncertainty.
    """
    return {name: uncertainty_named(config, model, name) for name in config.uncertainties}


def uncertainty_named(config: StudyConfig, model: DynamicModel, name: str) -> ParameterUncertainty:
    """χ* and Σ_χ* of one uncertainty of the config (any known name, listed or not).

    Parameters
    ----------
    config : StudyConfig
        Its ``estimate``, extra U-configurations and ``seed``.
    model : identification.DynamicModel
        The study's model.
    name : str
        ``"U1"``, ``"U2"``, a ``[study.uncertainty.NAME]`` or ``"estimate"``.

    Returns
    -------
    ParameterUncertainty
    """
    configuration = config.uncertainty_configuration(name)
    if configuration is None:
        return estimate_parameters(config.estimate, model, name)
    return draw_parameters(configuration, model, config.seed)


def summary_rows(run: DetectorRun, skip: int) -> list[dict]:
    """The summary table's rows of one detector run, one per axis.

    Parameters
    ----------
    run : DetectorRun
        A run with the truth (its error terms).
    skip : int
        Samples of the initial transient left out.

    Returns
    -------
    list of dict
    """
    a, env = run.analysis, run.envelopes
    window = slice(skip, None)
    dtau_p, dtau_d = np.abs(a.parametric_error[window]), np.abs(a.differentiation_error[window])
    env_p, env_d = env.parametric[window], env.differentiation[window]
    threshold = env.threshold()[window]
    alarms = np.abs(a.residual[window]) > threshold
    rows = []
    for j in range(dtau_p.shape[1]):
        row = {
            "trajectory": run.trajectory,
            "uncertainty": run.uncertainty,
            "differentiation": run.differentiation,
            "axis": j + 1,
            "env_p_max": env_p[:, j].max(),
            "env_d_max": env_d[:, j].max(),
            "dtau_p_max": dtau_p[:, j].max(),
            "dtau_d_max": dtau_d[:, j].max(),
            "eps_max": a.gap[window, j].max(),
            "outside_p": int(np.count_nonzero(dtau_p[:, j] > env_p[:, j])),
            "outside_d": int(np.count_nonzero(dtau_d[:, j] > env_d[:, j])),
            "formulation": run.formulation,
            "detector": run.detector.label,
            "env_c_max": env.coulomb[window, j].max(),
            "dtau_c_max": np.abs(a.coulomb_error[window, j]).max(),
            "threshold_max": threshold[:, j].max(),
            "threshold_median": float(np.median(threshold[:, j])),
            "false_alarm_samples": int(np.count_nonzero(alarms[:, j])),
            "parametric_dominant_fraction": float(np.mean(env_p[:, j] >= env_d[:, j])),
        }
        if run.position_error is not None:
            row["position_max"] = np.abs(run.position_error[window, j]).max()
            row["env_q_max"] = 0.0 if env.position is None else env.position[window, j].max()
        rows.append(row)
    return rows
