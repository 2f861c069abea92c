"""Run a detector FMU (:mod:`fmus.detector_fmu`, FMI 2.0 or 3.0) sample by sample through fmpy.

At each t_k the inputs q_meas[j], tau_m[j] (theta_meas[j]) are set, ``fmi2DoStep(t_k, ts)`` (or
``fmi3DoStep``) computes sample k, and r[j], threshold[j], alarm[j] are read: the FMU's outputs
of sample k. An FMI 3.0 detector may declare each block as n scalars ``r[j]`` or as one array
variable ``r`` of dimension n (FMI 3.0, 2.4.7.4); both are read here.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from fmpy import extract
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from fmus.errors import FMUStatusError, status_name
from fmus.extraction import extraction_folder
from fmus.fmi_calls import fmi_calls, loading
from fmus.fmu_file import read_checked_description


def detector_axes(variables) -> int:
    """The axes of a detector FMU: its ``r[j]`` scalars, or the dimension of its array ``r``.

    Parameters
    ----------
    variables : dict of str to fmpy.model_description.ModelVariable
        The FMU's variables by name.

    Returns
    -------
    int
        n (0 when it declares no residual).
    """
    array = variables.get("r")
    if array is not None and array.dimensions:
        return int(array.dimensions[0].start)
    return sum(1 for name in variables if name.startswith("r["))


def block_references(variables, block: str, n: int) -> list[int]:
    """Value references of a block: ``block[1]`` … ``block[n]``, or its array's one reference.

    Parameters
    ----------
    variables : dict of str to fmpy.model_description.ModelVariable
        The FMU's variables by name.
    block : str
        ``q_meas``, ``r``, ``alarm`` …
    n : int
        Axes.

    Returns
    -------
    list of int
    """
    array = variables.get(block)
    if array is not None and array.dimensions:
        return [array.valueReference]
    return [variables[f"{block}[{j}]"].valueReference for j in range(1, n + 1)]


class DetectorFMU:
    """One instance of a detector FMU, initialized and ready to step.

    Parameters
    ----------
    path : str or pathlib.Path
        The FMU (FMI 2.0 or 3.0 co-simulation).
    ts : float, optional
        Communication step (s); default the FMU's default experiment step.
    k : float, optional
        The ``k`` parameter (default the FMU's start value).
    persistence : int, optional
        The ``persistence`` parameter (default the FMU's start value).

    Raises
    ------
    FMUStatusError
        When the FMU refuses k or the persistence (k ≤ 0, persistence < 1), naming both.

    Attributes
    ----------
    persistence : int
        The persistence in force, read back from the instance.
    """

    def __init__(self, path, *, ts: float | None = None, k: float | None = None,
                 persistence: int | None = None):  # fmt: skip
        description = read_checked_description(path)
        self.description = description
        self.name = Path(path).name
        self.fmi_version = description.fmiVersion
        variables = {v.name: v for v in description.modelVariables}
        self.n = detector_axes(variables)
        self.elastic = "theta_meas[1]" in variables or "theta_meas" in variables
        blocks = ["q_meas", "tau_m"] + (["theta_meas"] if self.elastic else [])
        self._inputs = [r for b in blocks for r in block_references(variables, b, self.n)]
        outputs = ("r", "threshold")
        self._outputs = [r for b in outputs for r in block_references(variables, b, self.n)]
        self._alarms = block_references(variables, "alarm", self.n)
        self.ts = float(ts or description.defaultExperiment.stepSize)
        self._worst_status = 0  # the worst status a call returned: what closing may call
        self._folder, self._remove_folder = extraction_folder(self, "detector-fmu-")
        self.fmu = None
        try:  # whatever fails here, what was made is freed and the extracted files removed
            self._load(path, description)
            self._start(variables["k"].valueReference, k,
                        variables["persistence"].valueReference, persistence)  # fmt: skip
            self.persistence = self._read_persistence(variables["persistence"].valueReference)
        except BaseException as error:
            fault = isinstance(error, FMICallException)
            if fault:
                self._worst_status = max(self._worst_status, int(error.status))
            self.close()
            if not fault:
                raise
            raise FMUStatusError(
                f"detector FMU {path}: {error.function} returned {status_name(error.status)} "
                f"while initializing with k = {k!r}, persistence = {persistence!r} (k > 0 and "
                "persistence >= 1, set before initialization)",
                call=error.function, status=status_name(error.status), time=0.0, step=0,
            ) from None  # fmt: skip
        self._k = 0

    def _load(self, path, description) -> None:
        extract(str(path), self._folder)
        three = self.fmi_version == "3.0"
        slave = FMU3Slave if three else FMU2Slave
        token = description.instantiationToken if three else description.guid
        with loading():  # fmpy changes the working directory while it loads the library
            self.fmu = slave(guid=token, unzipDirectory=self._folder,
                             modelIdentifier=description.coSimulation.modelIdentifier,
                             instanceName="detector")  # fmt: skip
        self._set_real = self.fmu.setFloat64 if three else self.fmu.setReal
        if three:  # nValues: the values behind the references (n per array variable)
            self._get_real, self._get_boolean = self.fmu.getFloat64, self.fmu.getBoolean
        else:
            self._get_real = lambda refs, _: self.fmu.getReal(refs)
            self._get_boolean = lambda refs, _: self.fmu.getBoolean(refs)

    def _read_persistence(self, reference: int) -> int:
        getter = self.fmu.getInt32 if self.fmi_version == "3.0" else self.fmu.getInteger
        return int(getter([reference])[0])

    def _start(self, k_reference, k, persistence_reference, persistence) -> None:
        three = self.fmi_version == "3.0"
        self.fmu.instantiate()
        if three:
            self.fmu.enterInitializationMode(startTime=0.0)
        else:
            self.fmu.setupExperiment(startTime=0.0)
        if k is not None:
            self._set_real([k_reference], [float(k)])
        if persistence is not None:
            setter = self.fmu.setInt32 if three else self.fmu.setInteger
            setter([persistence_reference], [int(persistence)])
        if not three:
            self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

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
            When a call of a step does not return OK (``DoStep`` with an input not finite: the
            step is discarded), naming the call, its status and the sample.
        """
        arrays = [q_meas, tau_m] + ([theta_meas] if self.elastic else [])
        inputs = np.hstack([np.asarray(a, dtype=float) for a in arrays])
        count = inputs.shape[0]
        outputs = np.empty((count, 2 * self.n))
        alarms = np.empty((count, self.n), dtype=bool)
        for i in range(count):
            try:
                self._set_real(self._inputs, inputs[i].tolist())
                self.fmu.doStep(self._k * self.ts, self.ts)
                outputs[i] = self._get_real(self._outputs, 2 * self.n)
                alarms[i] = self._get_boolean(self._alarms, self.n)
            except FMICallException as error:  # its function: the C name, fmi2DoStep …
                self._worst_status = max(self._worst_status, int(error.status))
                why = ": an input is not finite" if error.function.endswith("DoStep") else ""
                raise FMUStatusError(
                    f"detector FMU: {error.function} at sample {self._k} (t = "
                    f"{self._k * self.ts:.6g} s) returned {status_name(error.status)}{why}",
                    call=error.function, status=status_name(error.status),
                    time=self._k * self.ts, step=self._k,
                ) from None  # fmt: skip
            self._k += 1
        return outputs[:, : self.n], outputs[:, self.n :], alarms

    def close(self) -> None:
        """Terminate, free and unload as the standard allows; remove the extracted files.

        Terminate below Error, free below Fatal (a failed terminate included), the library
        unloaded once; a failing call is logged (:meth:`fmus.fmi_calls.Fmi2Calls.close`). A
        second close does nothing more.
        """
        fmu, self.fmu = self.fmu, None
        try:
            if fmu is not None:
                fmi_calls(self.description).close(fmu, self._worst_status, name=self.name)
        finally:
            self._remove_folder()
