"""Run a detector FMU (:mod:`fmus.detector_fmu`) sample by sample through fmpy.

At each t_k the inputs q_meas[j], tau_m[j] (theta_meas[j]) are set, ``fmi2DoStep(t_k, ts)``
computes sample k, and r[j], threshold[j], alarm[j] are read: the FMU's outputs of sample k.
"""

from __future__ import annotations

import shutil
import tempfile

import numpy as np
from fmpy import extract
from fmpy.fmi2 import FMU2Slave

from fmus.errors import FMUStatusError
from fmus.fmu_file import read_checked_description


class DetectorFMU:
    """One instance of a detector FMU, initialized and ready to step.

    Parameters
    ----------
    path : str or pathlib.Path
        The FMU.
    ts : float, optional
        Communication step (s); default the FMU's default experiment step.
    k : float, optional
        The ``k`` parameter (default the FMU's start value).
    persistence : int, optional
        The ``persistence`` parameter (default the FMU's start value).
    """

    def __init__(self, path, *, ts: float | None = None, k: float | None = None,
                 persistence: int | None = None):  # fmt: skip
        description = read_checked_description(path)
        self.description = description
        refs = {v.name: v.valueReference for v in description.modelVariables}
        self.n = sum(1 for name in refs if name.startswith("r["))
        self.elastic = "theta_meas[1]" in refs
        blocks = ["q_meas", "tau_m"] + (["theta_meas"] if self.elastic else [])
        self._inputs = [refs[f"{b}[{j}]"] for b in blocks for j in range(1, self.n + 1)]
        self._outputs = [
            refs[f"{b}[{j}]"] for b in ("r", "threshold") for j in range(1, self.n + 1)
        ]
        self._alarms = [refs[f"alarm[{j}]"] for j in range(1, self.n + 1)]
        self.ts = float(ts or description.defaultExperiment.stepSize)
        self._folder = tempfile.mkdtemp(prefix="detector-fmu-")
        extract(str(path), self._folder)
        self.fmu = FMU2Slave(guid=description.guid, unzipDirectory=self._folder,
                             modelIdentifier=description.coSimulation.modelIdentifier,
                             instanceName="detector")  # fmt: skip
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=0.0)
        if k is not None:
            self.fmu.setReal([refs["k"]], [float(k)])
        if persistence is not None:
            self.fmu.setInteger([refs["persistence"]], [int(persistence)])
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        self._k = 0

    def run(self, q_meas, tau_m, theta_meas=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Step the FMU once per sample of a chunk.

        Parameters
        ----------
        q_meas, tau_m : numpy.ndarray
            (N, n) encoders (rad) and motor torques (N·m).
        theta_meas : numpy.ndarray, optional
            (N, n) motor encoders (elastic detectors).

        Returns
        -------
        tuple of numpy.ndarray
            r (N, n), threshold (N, n), alarm (N, n) boolean.

        Raises
        ------
        FMUStatusError
            When a step does not return fmi2OK.
        """
        arrays = [q_meas, tau_m] + ([theta_meas] if self.elastic else [])
        inputs = np.hstack([np.asarray(a, dtype=float) for a in arrays])
        count = inputs.shape[0]
        outputs = np.empty((count, 2 * self.n))
        alarms = np.empty((count, self.n), dtype=bool)
        for i in range(count):
            self.fmu.setReal(self._inputs, inputs[i].tolist())
            try:
                self.fmu.doStep(self._k * self.ts, self.ts)
            except Exception as error:  # fmpy raises a bare exception on a failed status
                raise FMUStatusError(
                    f"detector FMU: fmi2DoStep at sample {self._k}: {error}"
                ) from None
            outputs[i] = self.fmu.getReal(self._outputs)
            alarms[i] = self.fmu.getBoolean(self._alarms)
            self._k += 1
        return outputs[:, : self.n], outputs[:, self.n :], alarms

    def close(self) -> None:
        """Terminate and free the instance, remove the extracted files."""
        self.fmu.terminate()
        self.fmu.freeInstance()
        shutil.rmtree(self._folder, ignore_errors=True)
