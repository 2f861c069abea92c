"""The identification pipeline: exciting trajectory → data → base parameters with covariance.

:func:`identify` chains the building blocks of :mod:`identification` with the co-simulation of
:mod:`workbench.simulation.closed_loop` (the first use of design.md):

1. an exciting Fourier trajectory optimized with IPOPT from a seeded start
   (:func:`identification.excitation.optimize_excitation`, on the rigid model of the robot);
2. data: the closed loop around the plant FMU (encoders of resolution κ, optional white torque
   noise on the motor torque), or a user's CSV/Parquet file with design.md's column names;
3. conditioning (:mod:`identification.conditioning`: zero-phase low-pass, differentiation,
   parallel filtering and decimation, settle drop), then *stiction rows dropped*: the row of
   equation j at sample k is removed when the estimated speed of its axis (q̇_j, or θ̇_j for the
   motor equations of (6)) falls below ``min_speed`` anywhere within the decimation filter's
   reach. Near q̇ = 0 the plant sticks (its friction is anything in [−F_s, F_s], not
   F_s sign(q̇)), so those rows violate (5) and would bias F_s and F_v (measured on tx40: without
   the selection only 71 % of the parameters lie within 3σ of the truth);
4. ordinary or weighted least squares, (5)–(8) (:mod:`identification.least_squares`);
5. cross-validation: the torques of a second trajectory (seed + 1) predicted by the estimate.

Configuration files hold an ``[identify]`` table (:mod:`workbench.identify.config`).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Literal, get_args

import pandas as pd
import scipy.signal

from filters.errors import ConfigError
from identification import DynamicModel, load_robot
from identification.conditioning import Conditioning, conditioned_problem, sampling_time_of
from identification.estimate import Estimate
from identification.excitation import ExcitationResult, FourierTrajectory, optimize_excitation
from identification.least_squares import (
    CrossValidation,
    OrdinaryLeastSquares,
    WeightedLeastSquares,
    cross_validate,
    estimate,
)
from identification.observation import IdentificationError, ObservationProblem
from workbench.blas import fixed_blas_threads
from workbench.identify.data import Recording, read_recording
from workbench.keys import setting, with_key_docs
from workbench.simulation.controller import DEFAULT_BANDWIDTH_HZ
from workbench.simulation.sensors import DEFAULT_RESOLUTION

logger = logging.getLogger(__name__)

Method = Literal["ols", "wls"]
Criterion = Literal["condition", "d-optimality"]
Progress = Callable[[str, int, int], None]
"""``progress(stage, done, total)``; stages ``"excitation"``, ``"co-simulation"`` and the same
prefixed ``"validation "``."""

ELASTIC_BANDWIDTH = 5.0
"""PID bandwidth (Hz) for elastic plants (see :class:`IdentifyOptions`)."""


@with_key_docs
@dataclass(frozen=True)
class IdentifyOptions:
    """Options of :func:`identify`: one field a key of the ``[identify]`` table.

    The defaults: κ is 2π/(2¹⁵·32) ≈ 6.0e-6 rad
    (:data:`workbench.simulation.sensors.DEFAULT_RESOLUTION`, the project's default in
    paper-notes); 0.5 N·m of torque noise makes the residual noise-dominated, so that the
    covariance is meaningful; the PID's bandwidth is 10 Hz for rigid plants and 5 Hz for elastic
    ones, because with 10 Hz on motor encoders the elastic tx40 goes unstable on the exciting
    trajectories (also with 32 RK4 substeps, so it is the loop, not the integration); either is
    lowered where the coupled loop would be too fast for the sampling on the excitation
    (:func:`workbench.simulation.controller.gains_for_motion`). Without
    ``validation_data`` (and without ``data``) a second trajectory, ``seed + 1``, is
    co-simulated for the cross-validation, unless ``cross_validation`` is false (half the
    time: its excitation is optimized too).

    Parameters
    ----------
    conditioning : Conditioning
        Data conditioning (the ``[identify.conditioning]`` table).
    """

    robot: str = setting("tx40", "catalog name or robot file (TOML or URDF)")
    tip: str = setting("", "a URDF robot's tip link (default: the file's, else its one chain)")
    elastic: bool = setting(False, "identify the elastic-joint model (6) (uses theta_meas)")
    harmonics: int = setting(5, "harmonics L of the exciting Fourier trajectory", positive=True)
    base_frequency: float = setting(0.1, "its base frequency (Hz)", positive=True)
    duration: float = setting(20.0, "co-simulated time (s), at ts = 1 ms", positive=True)
    kappa: float = setting(
        DEFAULT_RESOLUTION, "encoder resolution κ (rad), joint and motor side", minimum=0.0
    )
    torque_noise: float = setting(
        0.5, "std (N·m) of the white noise added to the motor torque; 0 for none", minimum=0.0
    )
    method: Method = setting(
        "wls", "ordinary or per-joint weighted least squares", choices=get_args(Method)
    )
    criterion: Criterion = setting("condition", "excitation criterion", choices=get_args(Criterion))
    max_iterations: int = setting(30, "IPOPT iterations of the excitation optimization", minimum=0)
    seed: int = setting(
        0, "seed of the excitation start and the torque noise (validation: seed + 1)", minimum=0
    )
    min_speed: float = setting(
        0.05, "speed (rad/s) under which rows are dropped as stiction; 0 keeps all", minimum=0.0
    )
    bandwidth: float | None = setting(
        None, "closed-loop bandwidth (Hz) of the PID gains (default: 10 rigid, 5 elastic)",
        kind=float, positive=True,
    )  # fmt: skip
    data: Path | None = setting(
        None, "recorded data (CSV/Parquet) instead of the co-simulation", kind=str
    )
    validation_data: Path | None = setting(None, "recorded validation data", kind=str)
    cross_validation: bool = setting(
        True, "without validation_data, co-simulate a second trajectory to validate the estimate"
    )
    conditioning: Conditioning = field(default_factory=Conditioning)


@dataclass(frozen=True)
class IdentificationRun:
    """Result of :func:`identify`.

    Parameters
    ----------
    estimate : Estimate
        χ*, covariance, %σ (7)–(8), and the true values when the data are simulated.
    excitation : ExcitationResult or None
        The optimized trajectory (None when the data come from a file).
    validation : CrossValidation or None
        Torque prediction error on the second trajectory (None without validation data).
    data : pandas.DataFrame
        The recorded signals (design.md's columns).
    kept_fraction : float
        Fraction of the conditioned rows kept after the stiction selection.
    options : IdentifyOptions
        What was run.
    """

    estimate: Estimate
    excitation: ExcitationResult | None
    validation: CrossValidation | None
    data: pd.DataFrame
    kept_fraction: float
    options: IdentifyOptions

    def to_frame(self) -> pd.DataFrame:
        """The parameter table of the estimate (see :meth:`Estimate.to_frame`).

        Returns
        -------
        pandas.DataFrame
            One row per base parameter: χ*, σ, %σ (8) and, when simulated, the truth.
        """
        return self.estimate.to_frame()


def identify(
    options: IdentifyOptions | None = None, *, progress: Progress | None = None
) -> IdentificationRun:
    """Run the identification pipeline of the module docstring.

    Parameters
    ----------
    options : IdentifyOptions, optional
        Default :class:`IdentifyOptions` (tx40, rigid, 20 s co-simulated, WLS).
    progress : callable, optional
        ``progress(stage, done, total)`` during the optimizations and co-simulations.

    Returns
    -------
    IdentificationRun
        The estimate, the excitation, the cross-validation and the data.

    Raises
    ------
    ConfigError
        A robot without elastic data for ``elastic``; an unreadable data file.
    IdentificationError
        A data file that cannot be used (:class:`workbench.identify.data.DataFileError`, naming
        the file, the column and the row), a record too short for the conditioning, data that
        cannot identify the parameters.

    Notes
    -----
    Computed on :data:`workbench.blas.BLAS_THREADS` BLAS threads, like the study: the
    excitation optimization amplifies the last bits that OpenBLAS changes with its thread count,
    and the estimate must not depend on the machine's cores.
    """
    with fixed_blas_threads():
        return _identify(options or IdentifyOptions(), progress)


def _identify(options: IdentifyOptions, progress: Progress | None) -> IdentificationRun:
    robot = load_robot(options.robot, tip=options.tip or None)
    if options.elastic and not robot.is_elastic:
        raise ConfigError(f"robot {robot.name!r} has no elastic data: choose e.g. tx40-elastic")
    # Data files are read and checked before the model is built: a bad file fails at once.
    files = {
        key: _read(path, robot, options)
        for key, path in (("data", options.data), ("validation", options.validation_data))
        if path is not None
    }
    model = DynamicModel(robot, elastic=options.elastic)
    if "data" in files:
        excitation, recording = None, files["data"]
    else:
        excitation, recording = _simulated(robot, model, options, options.seed, progress, "")
    problem, kept = _problem(model, recording, options)
    metadata = _metadata(options, excitation, recording, kept)
    if options.data is not None:
        problem = replace(problem, true_values=None)
    # The validation data are checked against ts before the estimation runs.
    validation = _validation(
        robot, model, options, progress, files.get("validation"), ts=problem.metadata["ts"]
    )
    result = estimate(
        replace(problem, metadata={**problem.metadata, **metadata}), method=_method(options)
    )
    return IdentificationRun(
        estimate=result,
        excitation=excitation,
        validation=None if validation is None else cross_validate(result, validation),
        data=recording.frame,
        kept_fraction=kept,
        options=options,
    )


def _method(options: IdentifyOptions):
    return OrdinaryLeastSquares() if options.method == "ols" else WeightedLeastSquares()


def _read(path: Path, robot, options: IdentifyOptions) -> Recording:
    return read_recording(path, n=robot.n, elastic=options.elastic, q_limits=robot.q_limits)


def _validation(robot, model, options, progress, recording, *, ts) -> ObservationProblem | None:
    """The cross-validation problem: the validation file's ``recording``, or a second
    co-simulated trajectory; its sampling time must be the identification data's ``ts``."""
    if recording is None and (options.data is not None or not options.cross_validation):
        return None
    if recording is None:
        _, recording = _simulated(robot, model, options, options.seed + 1, progress, "validation ")
    return _problem(model, recording, options, ts=ts)[0]


def _simulated(robot, model, options, seed, progress, prefix):
    """Optimize an exciting trajectory and co-simulate it on the plant FMU."""
    from fmus.build import build_plant_fmu
    from workbench.simulation.closed_loop import ClosedLoopConfig, simulate_closed_loop
    from workbench.simulation.controller import gains_for_motion
    from workbench.simulation.sensors import EncoderQuantization, TorqueNoise

    rigid = model if not model.elastic else DynamicModel(robot)
    excitation = optimize_excitation(
        rigid,
        harmonics=options.harmonics,
        base_frequency=options.base_frequency,
        criterion=options.criterion,
        max_iterations=options.max_iterations,
        seed=seed,
        progress=_stage(progress, prefix + "excitation"),
    )
    noise = TorqueNoise(options.torque_noise, seed=seed) if options.torque_noise > 0 else None
    gains = gains_for_motion(
        model,
        excitation.trajectory,
        duration=options.duration,
        ts=ClosedLoopConfig.ts,
        bandwidth_hz=_bandwidth(options),
    )
    config = ClosedLoopConfig(
        trajectory=excitation.trajectory,
        gains=gains,
        duration=options.duration,
        quantization=EncoderQuantization(joint=options.kappa, motor=options.kappa),
        noise=noise,
    )
    fmu = build_plant_fmu(robot, elastic=options.elastic)
    result = simulate_closed_loop(fmu, config, progress=_stage(progress, prefix + "co-simulation"))
    recording = Recording(
        timepts=result.timepts,
        q=result.q_meas,
        tau_m=result.tau_m,
        theta=result.theta_meas,
        frame=result.to_frame(),
        source="co-simulation",
    )
    return excitation, recording


def _bandwidth(options: IdentifyOptions) -> float:
    if options.bandwidth is not None:
        return options.bandwidth
    return ELASTIC_BANDWIDTH if options.elastic else DEFAULT_BANDWIDTH_HZ


def _stage(progress: Progress | None, stage: str):
    if progress is None:
        return None
    return lambda done, total: progress(stage, done, total)


def _problem(model, recording: Recording, options: IdentifyOptions, *, ts=None):
    """Conditioned observation problem of (5)/(6) without the stiction rows, and the kept
    fraction (``ts``: the sampling time the record must have, when given)."""
    conditioning = replace(options.conditioning, min_speed=options.min_speed)
    try:
        check_length(len(recording.timepts), conditioning, sampling_time_of(recording.timepts))
        problem = conditioned_problem(
            model,
            recording.timepts,
            recording.q,
            recording.tau_m,
            theta=recording.theta if model.elastic else None,
            conditioning=conditioning,
            ts=ts,
        )
    except IdentificationError as error:
        if recording.source == "co-simulation":
            raise
        raise type(error)(f"{recording.source}: {error}") from None
    return problem, problem.metadata["conditioning"]["kept_fraction"]


def check_length(samples: int, conditioning: Conditioning, ts: float) -> None:
    """Refuse a record too short for the conditioning's filters and settle drop.

    The zero-phase position low-pass needs more samples than its padding
    (:func:`scipy.signal.sosfiltfilt`), and the decimated record must keep at least two rows
    once ``settle_time`` is dropped at each end.

    Parameters
    ----------
    samples : int
        Samples N of the record.
    conditioning : Conditioning
        The conditioning it will go through.
    ts : float
        Its sampling time (s).

    Raises
    ------
    IdentificationError
        Naming the samples needed and why; or the conditioning's own refusal
        (:meth:`Conditioning.check`) of a setting that cannot work at ``ts``.
    """
    conditioning.check(ts)
    factor = int(conditioning.decimation)
    drop = round(conditioning.settle_time / (ts * factor))
    needed = {"the settle drop": factor * (2 * drop + 1) + 1 + factor}
    if conditioning.position_cutoff is not None:
        sos = scipy.signal.butter(
            conditioning.filter_order, conditioning.position_cutoff, fs=1.0 / ts, output="sos"
        )
        zeros = min(int((sos[:, 2] == 0).sum()), int((sos[:, 5] == 0).sum()))
        needed["the position low-pass"] = 3 * (2 * len(sos) + 1 - zeros) + 1
    reason, minimum = max(needed.items(), key=lambda item: item[1])
    if samples < minimum:
        raise IdentificationError(
            f"{samples} rows: too few for the conditioning, which needs at least {minimum} at "
            f"ts = {ts:g} s for {reason} (decimation {factor}, settle_time "
            f"{conditioning.settle_time:g} s at each end)"
        )


def _metadata(options, excitation, recording, kept) -> dict:
    metadata = {
        "source": recording.source,
        "seed": options.seed,
        "kappa": options.kappa,
        "torque_noise": options.torque_noise,
        "min_speed": options.min_speed,
        "kept_fraction": kept,
    }
    if excitation is not None:
        metadata["trajectory"] = _trajectory_dict(excitation.trajectory)
        metadata["excitation"] = {
            "criterion": excitation.criterion,
            "condition_before": excitation.before,
            "condition_after": excitation.after,
            "iterations": excitation.iterations,
            "status": excitation.status,
        }
    return metadata


def _trajectory_dict(trajectory: FourierTrajectory) -> dict:
    return {
        "base_frequency": trajectory.base_frequency,
        "offsets": trajectory.offsets.tolist(),
        "sine": trajectory.sine.tolist(),
        "cosine": trajectory.cosine.tolist(),
    }
