"""One configuration of the study: co-simulating a trajectory, the residual and envelopes of one
[T, U, D] (and formulation), and its rows of the summary table.

:func:`workbench.study.run.run_study` and the campaigns (:mod:`workbench.campaign.spec`) both
build on these, so that a campaign run and the study with the same inputs give the same rows.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from filters.errors import ConfigError
from fmus.build import build_plant_fmu
from fmus.variables import read_variable_map
from workbench.detection.elastic import elastic_envelopes, elastic_residual
from workbench.detection.envelopes import Envelopes, envelopes, motion_bounds
from workbench.detection.residuals import ResidualAnalysis, rigid_residual
from workbench.detection.uncertainty import (
    ParameterUncertainty,
    derived_seed,
    draw_uncertainty,
    uncertainty_from_estimate,
)
from workbench.simulation.closed_loop import ClosedLoopConfig, simulate_closed_loop
from workbench.simulation.controller import gains_from_robot
from workbench.simulation.sensors import EncoderQuantization
from workbench.study.config import TRAJECTORIES, StudyConfig

logger = logging.getLogger(__name__)

BLAS_THREADS = 1
"""Runs and models are computed on one BLAS thread: OpenBLAS splits products differently with
more threads, which changes last bits (measured: env_d_max differs by 1 ulp between 1 and 2
threads), and a run's rows must not depend on the machine it lands on. Parallelism is across
runs."""


@dataclass(frozen=True)
class ConfigurationRun:
    """One [T, U, D] configuration: its parameters, residual analysis and envelopes."""

    trajectory: str
    uncertainty: str
    differentiation: str
    parameters: ParameterUncertainty
    analysis: ResidualAnalysis
    envelopes: Envelopes
    formulation: str = "rigid"
    position_error: np.ndarray | None = None
    detector: str = "direct"

    @property
    def label(self) -> str:
        """``"T1_U1_D1"`` (``…_fl1`` for an elastic formulation, ``…_observer-K30`` for the
        momentum observer)."""
        label = f"{self.trajectory}_{self.uncertainty}_{self.differentiation}"
        if self.formulation != "rigid":
            label = f"{label}_{self.formulation}"
        return label if self.detector == "direct" else f"{label}_{self.detector}"

    def signals(self) -> pd.DataFrame:
        """Residual, error terms and envelopes in one table (design.md column names)."""
        envelope = self.envelopes.to_frame().drop(columns="t")
        return pd.concat([self.analysis.to_frame(), envelope], axis=1)


def simulate_trajectory(
    fmu, model, config: StudyConfig, trajectory: str, collisions=(), *, mapping=None
):
    """Co-simulate the closed loop on one of the study's trajectories (``"T1"``, ``"T2"``), at
    the config's speed (a warning is logged where its reference passes a joint's qd_max)."""
    reference = TRAJECTORIES[trajectory].at_speed(config.speed)
    _warn_above_velocity_limits(reference, model.robot, trajectory, config)
    closed_loop = ClosedLoopConfig(  # the elastic plant feeds back the motor encoder
        trajectory=reference,
        gains=gains_from_robot(model),
        duration=config.duration,
        ts=config.ts,
        quantization=EncoderQuantization(joint=config.kappa, motor=config.kappa),
        collisions=tuple(collisions),
    )
    return simulate_closed_loop(fmu, closed_loop, mapping=mapping)


def _warn_above_velocity_limits(reference, robot, trajectory: str, config: StudyConfig) -> None:
    timepts = np.arange(0.0, config.duration, config.ts)
    peak = np.abs(reference.sample(timepts).qd).max(axis=0)
    over = np.flatnonzero(peak > robot.qd_max)
    if over.size:
        axes = ", ".join(f"{j + 1} ({peak[j]:.3g} > {robot.qd_max[j]:.3g} rad/s)" for j in over)
        logger.warning(
            "%s at speed ×%g passes the velocity limit of %s on axes %s: results describe a motion "
            "the robot cannot make",
            trajectory, config.speed, robot.name, axes,
        )  # fmt: skip


def uncertainties_of(config: StudyConfig, model) -> dict[str, ParameterUncertainty]:
    """χ* and Σ_χ* of each of the config's uncertainties: drawn U-configurations (seeded by
    the config's seed and the name) or the identification estimate."""
    result = {}
    for name, configuration in config.uncertainty_configurations().items():
        if configuration is None:
            estimate = config.load_estimate()
            if estimate.names != model.base_names:
                raise ConfigError(
                    f"{config.estimate}: its base parameters ({len(estimate.names)}) are not "
                    f"those of {model.robot.name!r} ({model.n_b})"
                )
            result[name] = uncertainty_from_estimate(estimate, label=name)
        else:
            result[name] = draw_uncertainty(
                configuration,
                model.base_names,
                model.base_values,
                seed=derived_seed(config.seed, name),
            )
    return result


def plant_of(config: StudyConfig, robot, model):
    """The plant FMU to drive and its variable map: the external ``fmu`` of the config, or the
    robot's built-in plant (built once, cached)."""
    if config.fmu:
        mapping = read_variable_map(config.map) if config.map else None
        return Path(config.fmu), mapping
    return build_plant_fmu(robot, elastic=model.elastic), None


def _bounds(config: StudyConfig, record, states, skip: int, side="joint"):
    return motion_bounds(
        record,
        states.qd,
        states.qdd,
        skip=skip,
        source=config.bounds_from,
        ts=config.ts,
        side=side,
    )


def analyse(
    model, record, uncertainty, scheme, config: StudyConfig, labels, formulation="rigid"
) -> ConfigurationRun:
    """Residual and envelopes of one configuration on one co-simulated record."""
    skip = round(config.settle_time / config.ts)
    if formulation != "rigid":
        return _analyse_elastic(model, record, uncertainty, scheme, config, labels, formulation)
    analysis = rigid_residual(model, record, uncertainty, scheme)
    v_max, a_max = _bounds(config, record, analysis.states, skip)
    env = envelopes(
        model,
        analysis.states,
        uncertainty,
        scheme,
        timepts=record.timepts,
        v_max=v_max,
        a_max=a_max,
        kappa=config.kappa,
        k=config.k,
    )
    return ConfigurationRun(*labels, parameters=uncertainty, analysis=analysis, envelopes=env)


def _analyse_elastic(model, record, uncertainty, scheme, config, labels, formulation):
    skip = round(config.settle_time / config.ts)
    analysis, states, position = elastic_residual(model, record, uncertainty, scheme, formulation)
    env = elastic_envelopes(
        model,
        states,
        uncertainty,
        scheme,
        formulation,
        timepts=record.timepts,
        joint_bounds=_bounds(config, record, states.joint, skip),
        motor_bounds=_bounds(config, record, states.motor, skip, side="motor"),
        kappa_joint=config.kappa,
        kappa_motor=config.kappa,
        k=config.k,
    )
    return ConfigurationRun(
        *labels,
        parameters=uncertainty,
        analysis=analysis,
        envelopes=env,
        formulation=formulation,
        position_error=position,
    )


def detector_name(run: ConfigurationRun) -> str:
    """``direct-D1``, ``direct-fl1-D1`` (elastic) or the observer's label."""
    if run.detector != "direct":
        return run.detector
    if run.formulation == "rigid":
        return f"direct-{run.differentiation}"
    return f"direct-{run.formulation}-{run.differentiation}"


def summary_rows(run: ConfigurationRun, skip: int) -> list[dict]:
    """The summary table's rows of one configuration, one per axis."""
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
            "detector": detector_name(run),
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
