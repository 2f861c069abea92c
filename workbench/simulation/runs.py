"""Co-simulating one of the paper's trajectories on a plant: the closed loop as the study runs it.

:func:`simulate_trajectory` drives the plant FMU around a named trajectory (T1, T2) with the
robot's PID, encoder quantization on both encoder sides and scheduled collision torques;
:func:`plant_for` gives the FMU to drive, the robot's own (built once, cached) or an external
one with its variable map, checked first in a child process.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from filters.errors import ConfigError
from fmus import VariableMap, build_plant_fmu, read_variable_map
from fmus.probe import check_loads
from identification import DynamicModel, Robot
from identification.defaults import home_posture, study_amplitudes, study_frequencies
from workbench.simulation.closed_loop import ClosedLoopConfig, Monitor, simulate_closed_loop
from workbench.simulation.controller import gains_for_motion
from workbench.simulation.recording import ClosedLoopResult
from workbench.simulation.sensors import EncoderQuantization, ExternalTorque
from workbench.simulation.trajectories import PAPER_TRAJECTORIES

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class SimulationSettings:
    """How a trajectory is co-simulated.

    Parameters
    ----------
    duration : float
        Length of the run (s).
    ts : float
        Sampling time of the controller, encoders and record (s).
    speed : float
        The trajectory's speed factor: q_s(t) = q(speed·t).
    kappa : float
        Encoder resolution κ (rad) of the joint and motor encoders.
    """

    duration: float
    ts: float
    speed: float
    kappa: float


def simulate_trajectory(
    fmu: Path,
    model: DynamicModel,
    trajectory: str,
    settings: SimulationSettings,
    collisions: Sequence[ExternalTorque] = (),
    *,
    mapping: VariableMap | None = None,
    monitor: Monitor | None = None,
) -> ClosedLoopResult:
    """Co-simulate the closed loop on one of the paper's trajectories.

    A warning is logged where the reference passes a joint's ``qd_max``.

    Parameters
    ----------
    fmu : pathlib.Path
        The plant FMU.
    model : identification.DynamicModel
        The plant's model (its robot gives the PID gains and the velocity limits).
    trajectory : {"T1", "T2"}
        Name in :data:`workbench.simulation.trajectories.PAPER_TRAJECTORIES`.
    settings : SimulationSettings
        Duration, sampling time, speed and encoder resolution.
    collisions : sequence of ExternalTorque
        Scheduled external torques.
    mapping : fmus.VariableMap, optional
        Variable names of an external FMU.
    monitor : callable, optional
        A detector stepped in the same loop
        (:func:`workbench.simulation.closed_loop.simulate_closed_loop`).

    Returns
    -------
    ClosedLoopResult
    """
    reference = robot_trajectory(trajectory, model.robot).at_speed(settings.speed)
    _warn_above_velocity_limits(reference, model.robot, trajectory, settings)
    closed_loop = ClosedLoopConfig(  # the elastic plant feeds back the motor encoder
        trajectory=reference,
        gains=gains_for_motion(
            model,
            reference,
            duration=settings.duration,
            ts=settings.ts,
            q=home_posture(model.robot),
        ),
        duration=settings.duration,
        ts=settings.ts,
        quantization=EncoderQuantization(joint=settings.kappa, motor=settings.kappa),
        collisions=tuple(collisions),
    )
    return simulate_closed_loop(fmu, closed_loop, mapping=mapping, monitor=monitor)


def robot_trajectory(trajectory: str, robot: Robot):
    """The paper's T1 or T2 fitted to ``robot`` (the paper's own for the TX40).

    Centred at the robot's home posture, with the amplitudes and frequencies of
    :mod:`identification.defaults`.

    Parameters
    ----------
    trajectory : {"T1", "T2"}
        Name in :data:`workbench.simulation.trajectories.PAPER_TRAJECTORIES`.
    robot : identification.Robot
        The robot, for its number of axes and its limits.

    Returns
    -------
    SinusoidalTrajectory or FilteredTriangularTrajectory
        The trajectory with per-axis ``amplitude``, ``frequency`` and ``offset``.
    """
    return replace(
        PAPER_TRAJECTORIES[trajectory],
        amplitude=study_amplitudes(robot),
        frequency=study_frequencies(robot.n),
        offset=home_posture(robot),
    )


def _warn_above_velocity_limits(reference, robot, trajectory: str, settings) -> None:
    timepts = np.arange(0.0, settings.duration, settings.ts)
    peak = np.abs(reference.sample(timepts).qd).max(axis=0)
    over = np.flatnonzero(peak > robot.qd_max)
    if over.size:
        axes = ", ".join(f"{j + 1} ({peak[j]:.3g} > {robot.qd_max[j]:.3g} rad/s)" for j in over)
        logger.warning(
            "%s at speed ×%g passes the velocity limit of %s on axes %s: results describe a motion "
            "the robot cannot make",
            trajectory, settings.speed, robot.name, axes,
        )  # fmt: skip


def plant_for(
    robot: Robot, model: DynamicModel, *, fmu: str = "", variables: str = ""
) -> tuple[Path, VariableMap | None]:
    """The plant FMU to drive and its variable map.

    Parameters
    ----------
    robot : identification.Robot
        The robot whose built-in plant is used when no ``fmu`` is given.
    model : identification.DynamicModel
        Its model (rigid or elastic plant).
    fmu : str
        An external plant FMU ("" for the built-in one, built once and cached).
    variables : str
        The external FMU's variable map (TOML), "" for our names.

    Returns
    -------
    tuple
        (FMU path, variable map or None).

    Raises
    ------
    FMUFileError
        When the map cannot be read, or the external FMU cannot be the plant: checked by
        loading it, instantiating it and taking one step in a child process
        (:func:`fmus.probe.check_loads`), so that a broken binary is reported instead of
        killing this process.
    ConfigError
        When a map is given without an external FMU.
    """
    if fmu:
        mapping = read_variable_map(variables) if variables else None
        check_loads(fmu, mapping=mapping)
        return Path(fmu), mapping
    if variables:
        raise ConfigError(
            f"map {variables!r} is given without fmu: a variable map belongs to an external "
            "plant FMU"
        )
    return build_plant_fmu(robot, elastic=model.elastic), None
