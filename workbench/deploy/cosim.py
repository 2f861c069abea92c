"""Plant FMU and detector FMU co-simulated in one loop: the detector stepped at every sample.

The closed loop of :mod:`workbench.simulation.closed_loop` calls its monitor after each plant
step with the encoders at t_k and the torque applied from t_k; here the monitor sets them as
the detector FMU's inputs and takes its ``fmi2DoStep`` (:class:`fmus.detector_runner.DetectorFMU`),
so that r, the threshold and the alarms come out of the co-simulation itself. The plant may be
the robot's own FMU or a foreign one with its variable map.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fmus import VariableMap
from fmus.detector_runner import DetectorFMU
from identification import DynamicModel
from workbench.deploy.online import DetectorSamples
from workbench.simulation.recording import ClosedLoopResult
from workbench.simulation.runs import SimulationSettings, simulate_trajectory
from workbench.simulation.sensors import ExternalTorque


@dataclass(frozen=True)
class CosimulatedDetection:
    """The co-simulated record and the detector FMU's outputs, sample by sample.

    Parameters
    ----------
    record : ClosedLoopResult
        The closed loop's signals.
    detection : DetectorSamples
        r, threshold and alarms of the detector FMU at every t_k.
    """

    record: ClosedLoopResult
    detection: DetectorSamples


def cosimulate_with_detector(
    detector_fmu: str | Path,
    plant_fmu: str | Path,
    model: DynamicModel,
    trajectory: str,
    settings: SimulationSettings,
    collisions: Sequence[ExternalTorque] = (),
    *,
    mapping: VariableMap | None = None,
) -> CosimulatedDetection:
    """Co-simulate the plant on a trajectory with the detector FMU stepped in the same loop.

    Parameters
    ----------
    detector_fmu : str or pathlib.Path
        The detector FMU (:func:`workbench.deploy.codegen.build_detector_fmu`).
    plant_fmu : str or pathlib.Path
        The plant FMU.
    model : identification.DynamicModel
        The plant's model (the PID gains and limits of its robot).
    trajectory : {"T1", "T2"}
        The trajectory.
    settings : SimulationSettings
        Duration, ts, speed, κ.
    collisions : sequence of ExternalTorque
        Scheduled external torques.
    mapping : fmus.VariableMap, optional
        A foreign plant's variable names.

    Returns
    -------
    CosimulatedDetection
    """
    detector = DetectorFMU(detector_fmu, ts=settings.ts)
    rows: list[tuple[np.ndarray, ...]] = []

    def monitor(k, q_meas, tau_m, theta_meas) -> None:
        theta = None if theta_meas is None else theta_meas[None]
        rows.append(detector.run(q_meas[None], tau_m[None], theta))

    try:
        record = simulate_trajectory(plant_fmu, model, trajectory, settings, collisions,
                                     mapping=mapping, monitor=monitor)  # fmt: skip
    finally:
        detector.close()
    r, threshold, alarm = (np.vstack([row[i] for row in rows]) for i in range(3))
    return CosimulatedDetection(record, DetectorSamples(r, threshold, alarm))


class FMUDetector:
    """A detector FMU behind the interface of :class:`OnlineDetector` (``run``, ``reset``).

    Closed after use (:meth:`close`): that frees the instance and removes its extracted files.

    Parameters
    ----------
    path : str or pathlib.Path
        The detector FMU (:func:`workbench.deploy.codegen.build_detector_fmu`).
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self._instance = DetectorFMU(self.path)
        self.n, self.elastic, self.ts = self._instance.n, self._instance.elastic, self._instance.ts
        self.label = self._instance.description.modelName

    def reset(self) -> None:
        """A new instance: the next sample starts the filters at rest."""
        self._instance.close()
        self._instance = DetectorFMU(self.path)

    def run(self, q_meas, tau_m, theta_meas=None) -> DetectorSamples:
        """Step the FMU once per sample of the chunk.

        Parameters
        ----------
        q_meas, tau_m : numpy.ndarray
            (N, n) encoders (rad) and motor torques (N·m).
        theta_meas : numpy.ndarray, optional
            (N, n) motor encoders (elastic detectors).

        Returns
        -------
        DetectorSamples
        """
        return DetectorSamples(*self._instance.run(q_meas, tau_m, theta_meas))

    def close(self) -> None:
        """Free the instance and remove its extracted files."""
        self._instance.close()
