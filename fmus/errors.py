"""Errors of the FMU layer: unusable FMU files and faults met while stepping an FMU.

Every class derives from :class:`filters.errors.WorkbenchError` and from the builtin it refines,
so that callers may catch either.
"""

from __future__ import annotations

from typing import Any

from filters.errors import ConfigError, NumericalError, WorkbenchError

STATUS_NAMES = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
"""Names of the FMI 2.0 status codes ``fmi2Status`` 0…5 (FMI 2.0 standard, section 2.1.3)."""


def status_name(status: int) -> str:
    """The FMI name of a status code (``"Discard"`` for 2), or ``"status 7"`` when unknown.

    Parameters
    ----------
    status : int
        An ``fmi2Status`` or ``fmi3Status`` code.

    Returns
    -------
    str
        Its name in :data:`STATUS_NAMES`.
    """
    return STATUS_NAMES[status] if 0 <= status < len(STATUS_NAMES) else f"status {status}"


class FMUError(WorkbenchError):
    """Root of the errors of the FMU layer."""


class FMUFileError(FMUError, ConfigError):
    """An FMU the workbench cannot use.

    Not a zip, not FMI 2/3, not co-simulation, no binary for this platform, or missing a
    variable the plant needs (the message says which).
    """


class FMUFault(FMUError):
    """A run stopped by the FMU: a call returned Discard, Error or Fatal, or outputs not finite.

    Parameters
    ----------
    message : str
        What happened, naming the FMU, the call and the time.
    call : str
        The FMI function (``"fmi2DoStep"``) or ``"outputs"`` for non-finite outputs.
    status : str
        The FMI status name, or ``"NaN"``/``"Inf"``.
    time : float
        Simulation time of the failing call (s).
    step : int
        Index k of the communication step, t = t0 + k·ts.

    Attributes
    ----------
    call, status, time, step
        The parameters of the same names.
    signals : Any
        What was recorded before the fault (a DataFrame once the application attached it;
        ``None`` until then).
    """

    def __init__(self, message: str, *, call: str, status: str, time: float, step: int):
        super().__init__(message)
        self.call = call
        self.status = status
        self.time = time
        self.step = step
        self.signals: Any = None


class FMUStatusError(FMUFault, RuntimeError):
    """An FMI call returned Discard, Error or Fatal.

    Parameters
    ----------
    message : str
        What happened, naming the FMU, the call and the time.
    call, status, time, step
        As for :class:`FMUFault`.
    """


class FMUNonFiniteError(FMUFault, NumericalError):
    """The plant's outputs hold NaN or Inf.

    Parameters
    ----------
    message : str
        What happened, naming the FMU, the output and the time.
    call, status, time, step
        As for :class:`FMUFault` (``status`` is ``"NaN"`` or ``"Inf"``).
    """
