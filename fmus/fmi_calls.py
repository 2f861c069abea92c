"""The FMI 2.0 and FMI 3.0 call sets of :class:`fmus.driver.FMUDriver`, one object per standard.

The driver picks the call set of an FMU once, with :func:`fmi_calls`, when it loads it, and
then calls through it without asking for the version again. A call set holds what differs
between the standards: fmpy's slave class, initialization (FMI 2.0: ``fmi2SetupExperiment``,
then Initialization Mode; FMI 3.0: :func:`fmus.fmi3_slave.initialize_fmu3`), the variable types
a start value may be given for, the three per-step calls through cached function pointers and
their names in errors, the compiled stepper (:mod:`fmus.native_step`), FMU state, and shutdown.
"""

from __future__ import annotations

import contextlib
import ctypes
import logging
import os
import threading
from collections.abc import Callable, Iterator

from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave
from fmpy.model_description import ModelDescription

from fmus.fmi3_slave import SETTERS3, addresses3, bind_calls3, close_fmu3, initialize_fmu3
from fmus.native_step import CALL_NAMES, CALL_NAMES3, stepper3_function, stepper_function

logger = logging.getLogger(__name__)

_SET_GET = ctypes.CFUNCTYPE(
    ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p
)
_DO_STEP = ctypes.CFUNCTYPE(
    ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int
)

_LOADING = threading.Lock()


@contextlib.contextmanager
def loading() -> Iterator[None]:
    """Load an FMU's library in the block, one load at a time, the working directory kept.

    fmpy changes the process's working directory to the FMU's binaries folder for the load and
    back after it (not when the load fails): two loads at once on two threads could leave the
    process in the other FMU's extracted folder, deleted since.

    Yields
    ------
    None
    """
    with _LOADING:
        folder = os.getcwd()
        try:
            yield
        finally:
            os.chdir(folder)


SETTERS2 = {"Real": float, "Integer": int, "Boolean": int}
"""FMI 2.0 variable types a start value may be given for, with their Python conversion."""

PerStepCalls = tuple[Callable[..., int], Callable[..., int], Callable[..., int]]
"""``set(c, refs, n, values)``, ``get(c, refs, n, values)`` and ``do_step(c, t, h, no_set)``."""


class Fmi2Calls:
    """The FMI 2.0 co-simulation calls: ``fmi2SetReal``, ``fmi2GetReal``, ``fmi2DoStep``.

    Attributes
    ----------
    major : int
        The FMI major version, 2.
    slave : type
        fmpy's :class:`~fmpy.fmi2.FMU2Slave`, which loads the FMU's library.
    call_names : dict of int to str
        Names of the stepper's calls 1…4 (:data:`fmus.native_step.CALL_NAMES`), for errors.
    start_types : dict of str to type
        :data:`SETTERS2`.
    """

    major = 2
    slave = FMU2Slave
    call_names = CALL_NAMES
    start_types = SETTERS2

    def initialize(
        self, fmu: FMU2Slave, *, t0: float, start_values: dict[str, tuple[list, list]]
    ) -> None:
        """Instantiate and initialize the loaded FMU, leaving it in Step Mode.

        Parameters
        ----------
        fmu : fmpy.fmi2.FMU2Slave
            The loaded, not yet instantiated FMU.
        t0 : float
            Start time (s), given to ``fmi2SetupExperiment``.
        start_values : dict
            FMI 2.0 type name (``"Real"``) → (value references, values), set in Initialization
            Mode.

        Raises
        ------
        fmpy.fmi1.FMICallException
            A call returned Error or Fatal (the driver turns it into a typed error).
        """
        fmu.instantiate()
        fmu.setupExperiment(startTime=t0)
        fmu.enterInitializationMode()
        for kind, (refs, values) in start_values.items():
            getattr(fmu, f"set{kind}")(refs, values)
        fmu.exitInitializationMode()

    def addresses(self, dll: ctypes.CDLL) -> dict[str, int]:
        """Addresses of ``fmi2SetReal``, ``fmi2GetReal``, ``fmi2DoStep`` (for the stepper).

        Parameters
        ----------
        dll : ctypes.CDLL
            The FMU's loaded library.

        Returns
        -------
        dict of str to int
            ``set_real``, ``get_real`` and ``do_step`` → function address.
        """
        names = {"set_real": "fmi2SetReal", "get_real": "fmi2GetReal", "do_step": "fmi2DoStep"}
        return {
            key: ctypes.cast(getattr(dll, f), ctypes.c_void_p).value for key, f in names.items()
        }

    def bind(self, dll: ctypes.CDLL, *, input_values: int, output_values: int) -> PerStepCalls:
        """The three per-step calls through cached function pointers.

        Parameters
        ----------
        dll : ctypes.CDLL
            The FMU's loaded library.
        input_values : int
            Values behind the input references; one per reference in FMI 2.0, so unused.
        output_values : int
            Values behind the output references; unused, as ``input_values``.

        Returns
        -------
        tuple of callable
            ``set(c, refs, n, values)``, ``get(c, refs, n, values)``, ``do_step(c, t, h,
            no_set)``, each returning the ``fmi2Status``.
        """
        pointers = self.addresses(dll)
        return (
            _SET_GET(pointers["set_real"]),
            _SET_GET(pointers["get_real"]),
            _DO_STEP(pointers["do_step"]),
        )

    def native_stepper(self):
        """The compiled ``stepper_step``, or None without a C compiler.

        From :func:`fmus.native_step.stepper_function`, compiled on its first call.

        Returns
        -------
        ctypes function or None
            ``stepper_step(const Stepper*, long) -> int``.
        """
        return stepper_function()

    def get_state(self, fmu: FMU2Slave):
        """The FMU's state, by ``fmi2GetFMUstate``.

        Parameters
        ----------
        fmu : fmpy.fmi2.FMU2Slave
            The instance.

        Returns
        -------
        ctypes.c_void_p
            The state, to give to :meth:`set_state` and :meth:`free_state`.
        """
        return fmu.getFMUstate()

    def set_state(self, fmu: FMU2Slave, state) -> None:
        """Restore a state by ``fmi2SetFMUstate``.

        Parameters
        ----------
        fmu : fmpy.fmi2.FMU2Slave
            The instance.
        state : ctypes.c_void_p
            A state from :meth:`get_state`.
        """
        fmu.setFMUstate(state)

    def free_state(self, fmu: FMU2Slave, state) -> None:
        """Free a state by ``fmi2FreeFMUstate``.

        Parameters
        ----------
        fmu : fmpy.fmi2.FMU2Slave
            The instance.
        state : ctypes.c_void_p
            A state from :meth:`get_state`.
        """
        fmu.freeFMUstate(state)

    def close(self, fmu: FMU2Slave, worst_status: int, *, name: str) -> None:
        """Terminate and free the instance as the FMI 2.0 state machine allows, then unload.

        After Error only ``fmi2FreeInstance`` is allowed, after Fatal nothing (FMI 2.0 standard,
        section 2.1.6); a failing call is logged, not raised.

        Parameters
        ----------
        fmu : fmpy.fmi2.FMU2Slave
            The instance (or the loaded FMU, when instantiation failed).
        worst_status : int
            The worst ``fmi2Status`` any call returned.
        name : str
            The FMU file's name, for the log.
        """
        if fmu.component is not None and worst_status < 3:
            try:
                fmu.terminate()
            except Exception as error:  # fmpy raises FMICallException for Discard/Error/Fatal
                worst_status = max(worst_status, getattr(error, "status", 3))
                logger.warning("FMU %s: terminating failed: %s", name, error)
        try:
            if fmu.component is not None and worst_status < 4:
                # the call itself: fmpy's freeInstance() also unloads the library, which would
                # then be unloaded twice (a second dlclose of a freed handle; with other threads
                # allocating meanwhile, a segmentation fault)
                fmu.fmi2FreeInstance(fmu.component)
                fmu.component = None
        except Exception as error:
            logger.warning("FMU %s: freeing the instance failed: %s", name, error)
        fmu.freeLibrary()


class Fmi3Calls:
    """The FMI 3.0 co-simulation calls: ``fmi3SetFloat64``, ``fmi3GetFloat64``, ``fmi3DoStep``.

    Made through :mod:`fmus.fmi3_slave`.

    Attributes
    ----------
    major : int
        The FMI major version, 3.
    slave : type
        fmpy's :class:`~fmpy.fmi3.FMU3Slave`, which loads the FMU's library.
    call_names : dict of int to str
        Names of the stepper's calls 1…4 (:data:`fmus.native_step.CALL_NAMES3`), for errors.
    start_types : dict of str to type
        :data:`fmus.fmi3_slave.SETTERS3`.
    """

    major = 3
    slave = FMU3Slave
    call_names = CALL_NAMES3
    start_types = SETTERS3

    def initialize(
        self, fmu: FMU3Slave, *, t0: float, start_values: dict[str, tuple[list, list]]
    ) -> None:
        """Instantiate and initialize the loaded FMU (:func:`fmus.fmi3_slave.initialize_fmu3`).

        Parameters
        ----------
        fmu : fmpy.fmi3.FMU3Slave
            The loaded, not yet instantiated FMU.
        t0 : float
            Start time (s), given to ``fmi3EnterInitializationMode``.
        start_values : dict
            FMI 3.0 type name (``"Float64"``) → (value references, values), set in
            Initialization Mode.

        Raises
        ------
        fmpy.fmi1.FMICallException
            A call returned Error or Fatal (the driver turns it into a typed error).
        """
        initialize_fmu3(fmu, t0=t0, start_values=start_values)

    def addresses(self, dll: ctypes.CDLL) -> dict[str, int]:
        """Addresses of the per-step calls (:func:`fmus.fmi3_slave.addresses3`).

        Parameters
        ----------
        dll : ctypes.CDLL
            The FMU's loaded library.

        Returns
        -------
        dict of str to int
            ``set_real``, ``get_real`` and ``do_step`` → address of ``fmi3SetFloat64``,
            ``fmi3GetFloat64``, ``fmi3DoStep``.
        """
        return addresses3(dll)

    def bind(self, dll: ctypes.CDLL, *, input_values: int, output_values: int) -> PerStepCalls:
        """The three per-step calls with the FMI 2.0 signatures.

        Made by :func:`fmus.fmi3_slave.bind_calls3`.

        Parameters
        ----------
        dll : ctypes.CDLL
            The FMU's loaded library.
        input_values : int
            Values behind the input references, the ``nValues`` of ``fmi3SetFloat64``.
        output_values : int
            Values behind the output references, the ``nValues`` of ``fmi3GetFloat64``.

        Returns
        -------
        tuple of callable
            ``set(c, refs, n, values)``, ``get(c, refs, n, values)``, ``do_step(c, t, h,
            no_set)``, each returning the ``fmi3Status`` (``do_step``:
            :data:`fmus.native_step.TERMINATE_SIMULATION` when the FMU asked to terminate).
        """
        return bind_calls3(dll, input_values=input_values, output_values=output_values)

    def native_stepper(self):
        """The compiled ``stepper_step3``, or None without a C compiler.

        From :func:`fmus.native_step.stepper3_function`, compiled on its first call.

        Returns
        -------
        ctypes function or None
            ``stepper_step3(const Stepper*, long) -> int``.
        """
        return stepper3_function()

    def get_state(self, fmu: FMU3Slave):
        """The FMU's state, by ``fmi3GetFMUState``.

        Parameters
        ----------
        fmu : fmpy.fmi3.FMU3Slave
            The instance.

        Returns
        -------
        ctypes.c_void_p
            The state, to give to :meth:`set_state` and :meth:`free_state`.
        """
        return fmu.getFMUState()

    def set_state(self, fmu: FMU3Slave, state) -> None:
        """Restore a state by ``fmi3SetFMUState``.

        Parameters
        ----------
        fmu : fmpy.fmi3.FMU3Slave
            The instance.
        state : ctypes.c_void_p
            A state from :meth:`get_state`.
        """
        fmu.setFMUState(state)

    def free_state(self, fmu: FMU3Slave, state) -> None:
        """Free a state by ``fmi3FreeFMUState``.

        Parameters
        ----------
        fmu : fmpy.fmi3.FMU3Slave
            The instance.
        state : ctypes.c_void_p
            A state from :meth:`get_state`.
        """
        fmu.freeFMUState(state)

    def close(self, fmu: FMU3Slave, worst_status: int, *, name: str) -> None:
        """Terminate and free the instance as the FMI 3.0 state machine allows, then unload.

        Done by :func:`fmus.fmi3_slave.close_fmu3`; a failing call is logged, not raised.

        Parameters
        ----------
        fmu : fmpy.fmi3.FMU3Slave
            The instance (or the loaded FMU, when instantiation failed).
        worst_status : int
            The worst ``fmi3Status`` any call returned.
        name : str
            The FMU file's name; unused, the FMI 3.0 log names the model identifier.
        """
        close_fmu3(fmu, worst_status)


def fmi_calls(description: ModelDescription) -> Fmi2Calls | Fmi3Calls:
    """The call set of an FMU's standard.

    Parameters
    ----------
    description : fmpy.model_description.ModelDescription
        The FMU's model description (FMI 2.0 or 3.0, checked by
        :func:`fmus.fmu_file.read_checked_description`).

    Returns
    -------
    Fmi2Calls or Fmi3Calls
        :class:`Fmi3Calls` when ``fmiVersion`` starts with 3, else :class:`Fmi2Calls`.
    """
    return Fmi3Calls() if str(description.fmiVersion).startswith("3") else Fmi2Calls()


__all__ = ["SETTERS2", "Fmi2Calls", "Fmi3Calls", "PerStepCalls", "fmi_calls"]
