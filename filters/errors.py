"""The project's exception hierarchy.

Every error the workbench raises on purpose derives from :class:`WorkbenchError` and from the
builtin exception it refines, so callers can catch either. The module lives at the bottom of the
layers (``filters`` imports no other package of the project), so every package can use it.
"""

from __future__ import annotations


class WorkbenchError(Exception):
    """Root of the errors raised by the workbench."""


class ConfigError(WorkbenchError, ValueError):
    """A configuration or description file holds an unknown key, a missing key or a bad value."""


class DimensionError(WorkbenchError, ValueError):
    """An array has the wrong shape or length for the model it is given to."""


class ModelKindError(WorkbenchError, TypeError):
    """An operation that needs an elastic-joint model was asked of a rigid one, or the reverse."""


class NumericalError(WorkbenchError, ArithmeticError):
    """A computation met a value it cannot work with (NaN, Inf, a singular matrix)."""


class ToolchainError(WorkbenchError, RuntimeError):
    """An external tool the workbench needs (a C compiler, an FMU binary) is missing or failed."""


class OutputError(WorkbenchError, OSError):
    """An output location cannot be used: a file, a user's folder, no permission, a full disk."""
