"""Public names of a package imported on first use (PEP 562), for the packages' ``__init__``."""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping
from typing import Any


def lazy_exports(
    package: str, exports: Mapping[str, str]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The module-level ``__getattr__`` and ``__dir__`` of a package importing its names on use.

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    exports : mapping of str to str
        Public name → the module that defines it.

    Returns
    -------
    getattr : callable
        ``getattr(name)``: the name's value, its module imported on the first use and the value
        then kept in the package; an :class:`AttributeError` for a name it does not export.
    dir : callable
        ``dir()``: the public names, sorted (``dir(package)`` and completion).
    """

    def __getattr__(name: str) -> Any:
        if name not in exports:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(exports[name]), name)
        setattr(sys.modules[package], name, value)
        return value

    def __dir__() -> list[str]:
        return sorted(exports)

    return __getattr__, __dir__
