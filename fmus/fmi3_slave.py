"""FMI 3.0 co-simulation FMUs through fmpy: instantiation, the per-step calls, shutdown.

:class:`fmus.driver.FMUDriver` drives FMI 2.0 and 3.0 FMUs alike, through the call set of
:class:`fmus.fmi_calls.Fmi3Calls`; this module holds what differs for FMI 3.0 (standard of the
Modelica Association, 2022): ``fmi3InstantiateCoSimulation`` without Event Mode and early return
(section 4.3.1), start values in Initialization Mode, whose entry carries the start time (2.3.3),
ctypes prototypes of ``fmi3SetFloat64``/``fmi3GetFloat64`` (2.2.6.2, with their ``nValues``
argument) and ``fmi3DoStep`` (4.2.1, with its out-arguments), and the shutdown order
(``fmi3Terminate`` unless after Error, ``fmi3FreeInstance`` unless after Fatal, then the library
is unloaded once). The FMU's log messages go to :mod:`logging`.
"""

from __future__ import annotations

import ctypes
import logging
from collections.abc import Callable

from fmpy.fmi3 import FMU3Slave

from fmus.native_step import TERMINATE_SIMULATION

logger = logging.getLogger(__name__)

_SET_GET3 = ctypes.CFUNCTYPE(
    ctypes.c_int,
    ctypes.c_void_p,
    ctypes.c_void_p,
    ctypes.c_size_t,
    ctypes.c_void_p,
    ctypes.c_size_t,
)
_DO_STEP3 = ctypes.CFUNCTYPE(
    ctypes.c_int,
    ctypes.c_void_p,
    ctypes.c_double,
    ctypes.c_double,
    ctypes.c_bool,
    ctypes.c_void_p,
    ctypes.c_void_p,
    ctypes.c_void_p,
    ctypes.c_void_p,
)
SETTERS3 = {
    "Float64": float,
    "Float32": float,
    "Int8": int,
    "UInt8": int,
    "Int16": int,
    "UInt16": int,
    "Int32": int,
    "UInt32": int,
    "Int64": int,
    "UInt64": int,
    "Boolean": bool,
}
"""FMI 3.0 variable types a start value may be given for, with their Python conversion."""

_LEVELS = (logging.DEBUG, logging.WARNING, logging.WARNING, logging.ERROR, logging.CRITICAL)


def _log_message(environment, status: int, category: bytes, message: bytes) -> None:
    level = _LEVELS[status] if 0 <= status < len(_LEVELS) else logging.ERROR
    text = message.decode("utf-8", "replace") if message else ""
    logger.log(level, "FMU [%s] %s", (category or b"").decode("utf-8", "replace"), text)


def initialize_fmu3(
    fmu: FMU3Slave, *, t0: float, start_values: dict[str, tuple[list, list]]
) -> None:
    """Instantiate and initialize a loaded FMI 3.0 co-simulation FMU, leaving it in Step Mode.

    Parameters
    ----------
    fmu : FMU3Slave
        The loaded, not yet instantiated FMU.
    t0 : float
        Start time (s), given to ``fmi3EnterInitializationMode``.
    start_values : dict
        FMI 3.0 type name → (value references, values), set in Initialization Mode.

    Raises
    ------
    fmpy.fmi1.FMICallException
        A call returned Error or Fatal (the caller turns it into a typed error).
    """
    fmu.instantiate(logMessage=_log_message)
    fmu.enterInitializationMode(startTime=t0)
    for kind, (refs, values) in start_values.items():
        getattr(fmu, f"set{kind}")(refs, [SETTERS3[kind](v) for v in values])
    fmu.exitInitializationMode()


def addresses3(dll: ctypes.CDLL) -> dict[str, int]:
    """Addresses of ``fmi3SetFloat64``, ``fmi3GetFloat64``, ``fmi3DoStep`` (for the stepper).

    Parameters
    ----------
    dll : ctypes.CDLL
        The FMU's loaded library.

    Returns
    -------
    dict of str to int
        ``set_real``, ``get_real`` and ``do_step`` → function address.
    """
    names = {"set_real": "fmi3SetFloat64", "get_real": "fmi3GetFloat64", "do_step": "fmi3DoStep"}
    return {key: ctypes.cast(getattr(dll, f), ctypes.c_void_p).value for key, f in names.items()}


def bind_calls3(
    dll: ctypes.CDLL, *, input_values: int, output_values: int
) -> tuple[Callable, Callable, Callable]:
    """The three per-step calls with the FMI 2.0 driver's signatures.

    Returns ``set(c, refs, n, values)``, ``get(c, refs, n, values)`` and ``do_step(c, t, h,
    no_set)``, calling the FMI 3.0 functions through cached pointers; ``do_step`` returns
    :data:`fmus.native_step.TERMINATE_SIMULATION` when the FMU asked to terminate. ``n`` is the
    number of value references; the calls pass ``input_values`` (set) and ``output_values``
    (get) as ``nValues``, which differ from it where array variables carry whole blocks.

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
        ``set``, ``get`` and ``do_step``, each returning the ``fmi3Status``.
    """
    pointers = addresses3(dll)
    set3 = _SET_GET3(pointers["set_real"])
    get3 = _SET_GET3(pointers["get_real"])
    step3 = _DO_STEP3(pointers["do_step"])
    # The out-arguments live as long as the closures (do_step holds both buffers).
    flags = (ctypes.c_bool * 3)()
    last_time = ctypes.c_double()
    event, terminate, early = (ctypes.addressof(flags) + i for i in range(3))
    last = ctypes.addressof(last_time)

    def set_float64(c, refs, n, values):
        return set3(c, refs, n, values, input_values)

    def get_float64(c, refs, n, values):
        return get3(c, refs, n, values, output_values)

    def do_step(c, t, h, no_set):
        status = step3(c, t, h, bool(no_set), event, terminate, early, last)
        return status or (TERMINATE_SIMULATION if flags[1] else 0)

    do_step.buffers = (flags, last_time)

    return set_float64, get_float64, do_step


def close_fmu3(fmu: FMU3Slave, worst_status: int) -> None:
    """Terminate and free the instance as the FMI 3.0 state machine allows, unload the library.

    Parameters
    ----------
    fmu : FMU3Slave
        The instance (or the loaded FMU, when instantiation failed).
    worst_status : int
        The worst ``fmi3Status`` any call returned: ``fmi3Terminate`` only below Error,
        ``fmi3FreeInstance`` only below Fatal.
    """
    if fmu.component is not None and worst_status < 3:
        try:
            fmu.terminate()
        except Exception as error:  # fmpy raises FMICallException for Error/Fatal
            worst_status = max(worst_status, getattr(error, "status", 3))
            logger.warning("FMU %s: terminating failed: %s", fmu.modelIdentifier, error)
    try:
        if fmu.component is not None and worst_status < 4:
            fmu.fmi3FreeInstance(fmu.component)  # freed even when terminating failed
    except Exception as error:
        logger.warning("FMU %s: freeing the instance failed: %s", fmu.modelIdentifier, error)
    fmu.component = None
    fmu.freeLibrary()


__all__ = ["SETTERS3", "addresses3", "bind_calls3", "close_fmu3", "initialize_fmu3"]
