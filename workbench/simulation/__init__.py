"""The closed loop around the plant: trajectories, controller, sensors, recording.

The public face: :func:`simulate_trajectory` co-simulates one of the paper's trajectories
(:data:`PAPER_TRAJECTORIES`) on a plant from :func:`plant_for`; :func:`simulate_closed_loop`
runs any :class:`ClosedLoopConfig`; a run's signals are a :class:`ClosedLoopResult`, what
detectors read is a :class:`Recording`.
"""

from workbench.simulation.closed_loop import ClosedLoopConfig, simulate_closed_loop
from workbench.simulation.controller import gains_from_model, gains_from_robot
from workbench.simulation.recording import ClosedLoopResult, Recording, save_frame
from workbench.simulation.runs import SimulationSettings, plant_for, simulate_trajectory
from workbench.simulation.sensors import DEFAULT_RESOLUTION, EncoderQuantization, ExternalTorque
from workbench.simulation.trajectories import PAPER_TRAJECTORIES

__all__ = [
    "DEFAULT_RESOLUTION",
    "PAPER_TRAJECTORIES",
    "ClosedLoopConfig",
    "ClosedLoopResult",
    "EncoderQuantization",
    "ExternalTorque",
    "Recording",
    "SimulationSettings",
    "gains_from_model",
    "gains_from_robot",
    "plant_for",
    "save_frame",
    "simulate_closed_loop",
    "simulate_trajectory",
]
