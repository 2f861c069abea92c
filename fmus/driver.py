"""Step one FMI 2.0 or 3.0 co-simulation FMU on a fixed grid, fast, checking every status.

:class:`FMUDriver` loads the FMU with fmpy, initializes it, then bypasses fmpy's per-call
wrappers: it calls ``fmi2SetReal``, ``fmi2GetReal`` and ``fmi2DoStep`` (FMI 3.0:
``fmi3SetFloat64``, ``fmi3GetFloat64``, ``fmi3DoStep``) through function pointers cached once,
on preallocated buffers whose rows are the recorded signals (no copies, no list↔ctypes
conversion). What differs between the two standards is the FMU's call set
(:mod:`fmus.fmi_calls`), chosen once when the FMU is loaded. Time is t_k = t0 + k·ts, never
accumulated.
"""

from __future__ import annotations

import ctypes
import logging
from pathlib import Path

import numpy as np
from fmpy import extract
from fmpy.fmi1 import FMICallException

from fmus.errors import FMUFault, FMUFileError, FMUNonFiniteError, FMUStatusError, status_name
from fmus.extraction import extraction_folder
from fmus.fmi_calls import fmi_calls, loading
from fmus.fmu_file import binary_name, read_checked_description
from fmus.native_step import TERMINATE_SIMULATION, Stepper
from fmus.plant_interface import PlantInterface, plant_interface
from fmus.start_values import start_references
from fmus.variables import VariableMap

logger = logging.getLogger(__name__)

CHECK_EVERY = 64
"""Outputs are scanned for NaN/Inf every this many steps (and after any failed call); the
error names the first non-finite sample, so checking in blocks changes no result."""


class FMUDriver:
    """One FMI 2.0 or 3.0 co-simulation FMU instance, stepped on t_k = t0 + k·ts.

    ``inputs[k]`` holds our inputs ``tau_m[1..n], tau_ext[1..n]`` applied over [t_k, t_k+1);
    ``outputs[k]`` the FMU's outputs at t_k in the order :attr:`output_names`. When the FMU has
    no ``tau_ext`` input, τ_m + τ_ext is sent to its motor torque input.

    Parameters
    ----------
    path : path
        The FMU file.
    n_steps : int
        Communication steps to preallocate (outputs get ``n_steps + 1`` rows).
    ts : float
        Communication step (s).
    t0 : float
        Start time (s).
    mapping : VariableMap, optional
        Our names → the FMU's names.
    start_values : dict, optional
        Our parameter names (``"q0[2]"``) or FMU names → start values.

    Raises
    ------
    FMUFileError
        When the FMU cannot be driven (see :func:`fmus.fmu_file.read_checked_description`).
    FMUStatusError
        When instantiation or initialization fails (an FMI call returned Error or Fatal, or
        the FMU refused to instantiate).
    """

    def __init__(
        self,
        path,
        *,
        n_steps: int,
        ts: float = 1e-3,
        t0: float = 0.0,
        mapping: VariableMap | None = None,
        start_values: dict | None = None,
    ):
        self.path = Path(path).absolute()
        self.description = read_checked_description(self.path)
        self._calls = fmi_calls(self.description)
        self.fmi_major = self._calls.major
        self.interface = plant_interface(self.description, mapping or VariableMap(), path=self.path)
        self.ts, self.t0, self.n_steps = float(ts), float(t0), int(n_steps)
        self.n = self.interface.n
        self.inputs = np.zeros((self.n_steps, 2 * self.n))
        self.outputs = np.full((self.n_steps + 1, self.n * len(self.interface.outputs)), np.nan)
        self._scratch = np.zeros(self.n)
        self._checked = 0
        self._worst_status = 0
        folder, self._remove_unzip = extraction_folder(self, "fmu-")
        self._unzip = Path(folder)
        self._fmu = None
        try:
            self._instantiate(start_values or {}, mapping or VariableMap())
        except FMICallException as error:
            self._worst_status = max(self._worst_status, error.status)  # no terminate after it
            self.close()
            raise FMUStatusError(
                f"FMU {self.path.name}: {error.function} returned {status_name(error.status)} "
                f"while initializing at t = {self.t0:.6g} s",
                call=error.function,
                status=status_name(error.status),
                time=self.t0,
                step=0,
            ) from error
        except BaseException:
            self.close()
            raise

    @property
    def output_refs(self) -> np.ndarray:
        """Value references of :attr:`output_names`, in order."""
        return self.interface.output_refs

    @property
    def output_names(self) -> tuple[str, ...]:
        """Our names of the output columns (``q[1]`` … ``qd[1]`` …)."""
        return tuple(f"{b}[{j}]" for b in self.interface.outputs for j in range(1, self.n + 1))

    def columns(self, block: str) -> slice | None:
        """Columns of ``outputs`` that hold block ``block``, or None if absent.

        Parameters
        ----------
        block : str
            One of our output blocks, ``"q"``, ``"qd"``, ``"qdd"``, ``"theta"`` ….

        Returns
        -------
        slice or None
            Its n columns in :attr:`outputs`.
        """
        if block not in self.interface.outputs:
            return None
        start = self.interface.outputs.index(block) * self.n
        return slice(start, start + self.n)

    def _instantiate(self, start_values: dict, mapping: VariableMap) -> None:
        extract(str(self.path), unzipdir=str(self._unzip))
        starts = start_references(
            self.description, start_values, mapping, types=self._calls.start_types, path=self.path
        )
        try:
            with loading():
                self._fmu = self._calls.slave(
                    guid=self.description.guid,
                    modelIdentifier=self.description.coSimulation.modelIdentifier,
                    unzipDirectory=str(self._unzip),
                    instanceName="plant",
                )
        except Exception as error:  # fmpy: bare Exception (dlopen), AttributeError (symbol)
            raise FMUFileError(
                f"FMU {self.path}: cannot load its binary {binary_name(self.description)}: "
                f"{_one_line(error)}"
            ) from error
        try:
            self._calls.initialize(self._fmu, t0=self.t0, start_values=starts)
        except FMICallException:
            raise
        except Exception as error:  # fmpy: bare Exception when fmi2Instantiate returns NULL
            raise FMUStatusError(
                f"FMU {self.path.name}: instantiating it failed ({_one_line(error)}); check "
                "its GUID and binary",
                call="fmi2Instantiate" if self.fmi_major == 2 else "fmi3InstantiateCoSimulation",
                status="Error",
                time=self.t0,
                step=0,
            ) from error
        self._bind_fast_path()

    def _bind_fast_path(self) -> None:
        dll = self._fmu.dll
        # Values behind the references: n per block, also where one FMI 3 array holds a block.
        self._n_in_values = self.n * (2 if self.interface.has_tau_ext else 1)
        self._n_out_values = self.outputs.shape[1]
        self._set, self._get, self._do_step = self._calls.bind(
            dll, input_values=self._n_in_values, output_values=self._n_out_values
        )
        self._component = ctypes.c_void_p(self._fmu.component)
        self._in_refs = self.interface.input_refs.ctypes.data
        self._out_refs = self.interface.output_refs.ctypes.data
        self._n_in, self._n_out = len(self.interface.input_refs), len(self.output_refs)
        self._in_base, self._in_stride = self.inputs.ctypes.data, self.inputs.strides[0]
        self._out_base, self._out_stride = self.outputs.ctypes.data, self.outputs.strides[0]
        self._native = self._calls.native_stepper()
        if self._native is not None:
            self._stepper = self._make_stepper(dll)
            self._stepper_address = ctypes.addressof(self._stepper)
        self.read_outputs(0)

    def _make_stepper(self, dll: ctypes.CDLL) -> Stepper:
        return Stepper(
            component=self._fmu.component,
            **self._calls.addresses(dll),
            input_refs=self._in_refs,
            n_inputs=self._n_in,
            n_input_values=self._n_in_values,
            output_refs=self._out_refs,
            n_outputs=self._n_out,
            n_output_values=self._n_out_values,
            t0=self.t0,
            ts=self.ts,
            inputs=self._in_base,
            input_stride=self.inputs.strides[0] // 8,
            outputs=self._out_base,
            output_stride=self.outputs.strides[0] // 8,
            add_external=int(not self.interface.has_tau_ext),
            scratch=self._scratch.ctypes.data,
        )

    def read_outputs(self, k: int) -> None:
        """Read the FMU's outputs into ``outputs[k]`` (fmi2GetReal or fmi3GetFloat64).

        Parameters
        ----------
        k : int
            Row of :attr:`outputs`, the time index of t_k.

        Raises
        ------
        FMUStatusError
            The call returned Discard, Error or Fatal.
        """
        status = self._get(
            self._component, self._out_refs, self._n_out, self._out_base + k * self._out_stride
        )
        if status:
            self._status(status, self._calls.call_names[2], k)

    def step(self, k: int) -> None:
        """Advance the FMU by one communication step, from t_k to t_k+1.

        Sends ``inputs[k]``, reads ``outputs[k]`` (direct feedthrough), steps to t_k+1 and
        reads ``outputs[k + 1]``.

        Parameters
        ----------
        k : int
            Communication step, from t_k to t_k+1; 0 ≤ k < ``n_steps``.

        Raises
        ------
        FMUStatusError
            A call returned Discard, Error or Fatal.
        FMUNonFiniteError
            An output was NaN or Inf (found at most :data:`CHECK_EVERY` steps late).
        """
        if not 0 <= k < self.n_steps:
            raise IndexError(f"step {k} outside the preallocated 0…{self.n_steps - 1}")
        if self._native is not None:
            code = self._native(self._stepper_address, k)
            if code:
                self.step_code(code, k)
        else:
            self._step_through_ctypes(k)
        if k + 1 - self._checked >= CHECK_EVERY:
            self.check_finite(k + 1)

    @property
    def native_step(self) -> tuple[int, int] | None:
        """The compiled step for a compiled caller: two addresses, or None without a compiler.

        The addresses are those of ``stepper_step(const Stepper*, long) -> int`` of
        :mod:`fmus.native_step` and of its Stepper. A caller that steps through it hands any
        non-zero code to :meth:`step_code` and calls :meth:`check_finite` at least every
        :data:`CHECK_EVERY` steps, as :meth:`step` does.
        """
        if self._native is None:
            return None
        function = ctypes.cast(self._native, ctypes.c_void_p).value
        return int(function), int(self._stepper_address)

    def step_code(self, code: int, k: int) -> None:
        """Act on the non-zero code of a compiled step k: log a Warning, raise on worse.

        Parameters
        ----------
        code : int
            ``8·call + status`` (:mod:`fmus.native_step`).
        k : int
            The step.

        Raises
        ------
        FMUStatusError
            The call returned Discard, Error or Fatal, or the FMU asked to terminate.
        """
        self._status(code & 7, self._calls.call_names[code >> 3], k)

    def _step_through_ctypes(self, k: int) -> None:
        c = self._component
        address = self._in_base + k * self._in_stride
        if not self.interface.has_tau_ext:
            row = self.inputs[k]
            np.add(row[: self.n], row[self.n :], out=self._scratch)
            address = self._scratch.ctypes.data
        status = self._set(c, self._in_refs, self._n_in, address)
        if status:
            self._status(status, self._calls.call_names[1], k)
        self.read_outputs(k)
        status = self._do_step(c, self.t0 + k * self.ts, self.ts, 1)
        if status:
            self._status(status, self._calls.call_names[3], k)
        self.read_outputs(k + 1)

    def check_finite(self, k: int) -> None:
        """Raise :class:`FMUNonFiniteError` if ``outputs[:k + 1]`` holds NaN or Inf.

        Rows already checked are not scanned again.

        Parameters
        ----------
        k : int
            Last row of :attr:`outputs` to check.

        Raises
        ------
        FMUNonFiniteError
            Naming the first non-finite output and its time.
        """
        block = self.outputs[self._checked : k + 1]
        bad = ~np.isfinite(block)
        if bad.any():
            row, column = np.argwhere(bad)[0]
            index = self._checked + int(row)
            value = block[row, column]
            kind = "NaN" if np.isnan(value) else "Inf"
            raise FMUNonFiniteError(
                f"FMU {self.path.name}: output {self.output_names[column]} is {kind} at "
                f"t = {self.time(index):.6g} s (step {index})",
                call=self._calls.call_names[2],
                status=kind,
                time=self.time(index),
                step=index,
            )
        self._checked = k

    def time(self, k: int) -> float:
        """t_k = t0 + k·ts.

        Parameters
        ----------
        k : int
            Time index.

        Returns
        -------
        float
            t_k (s), computed from k, never accumulated.
        """
        return self.t0 + k * self.ts

    def _status(self, status: int, call: str, k: int) -> None:
        terminate = status == TERMINATE_SIMULATION
        name = "terminateSimulation" if terminate else status_name(status)
        if status == 1:
            logger.warning(
                "FMU %s: %s returned Warning at t = %g s", self.path.name, call, self.time(k)
            )
            return
        self._worst_status = max(self._worst_status, 0 if terminate else status)
        self.check_finite(k)
        raise FMUStatusError(
            f"FMU {self.path.name}: {call} returned {name} at t = {self.time(k):.6g} s (step "
            f"{k}) with {self.values_text(k)}",
            call=call,
            status=name,
            time=self.time(k),
            step=k,
        )

    def values_text(self, k: int) -> str:
        """Our inputs over step k and outputs at t_k, for error messages.

        Parameters
        ----------
        k : int
            Communication step.

        Returns
        -------
        str
            ``"tau_m = [0.1, …], tau_ext = […], q = […], qd = […]"`` (4 significant digits;
            the output row holds NaN where it was not read).
        """
        if not self.n_steps:
            return "no step taken"
        k = min(max(k, 0), self.n_steps - 1)
        n = self.n
        blocks = [("tau_m", self.inputs[k, :n]), ("tau_ext", self.inputs[k, n:])]
        row = self.outputs[min(k, self.outputs.shape[0] - 1)]
        blocks += [(b, row[self.columns(b)]) for b in ("q", "qd") if self.columns(b)]
        return ", ".join(
            f"{name} = [{', '.join(f'{v:.4g}' for v in values)}]" for name, values in blocks
        )

    def get_state(self):
        """The FMU's state (fmi2GetFMUstate, fmi3GetFMUState).

        Returns
        -------
        ctypes.c_void_p
            The state, to restore with :meth:`set_state` and release with :meth:`free_state`.
        """
        return self._calls.get_state(self._fmu)

    def set_state(self, state) -> None:
        """Restore a state from :meth:`get_state` (fmi2SetFMUstate, fmi3SetFMUState).

        Parameters
        ----------
        state : ctypes.c_void_p
            A state from :meth:`get_state`, not yet freed.
        """
        self._calls.set_state(self._fmu, state)

    def free_state(self, state) -> None:
        """Free a state from :meth:`get_state`.

        Parameters
        ----------
        state : ctypes.c_void_p
            A state from :meth:`get_state`; not to be used afterwards.
        """
        self._calls.free_state(self._fmu, state)

    def close(self) -> None:
        """Terminate and free the instance and delete the extracted files."""
        fmu, self._fmu = self._fmu, None
        try:
            if fmu is not None:
                self._calls.close(fmu, self._worst_status, name=self.path.name)
        finally:  # an interruption while the FMU terminates still removes the files
            self._remove_unzip()

    def __enter__(self) -> FMUDriver:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _one_line(error: BaseException) -> str:
    return " ".join(str(error).split()) or type(error).__name__


__all__ = ["FMUDriver", "FMUFault", "PlantInterface", "plant_interface"]
