"""Numpydoc validation of the public API, one test per package (after python-control's test).

Every module of a package (found by walking it with :mod:`pkgutil`) is imported, and every public
name *defined* in it (not re-exported from elsewhere) is validated with
:func:`numpydoc.validate.validate`: functions, classes, and the public methods and properties of
public classes. Names starting with ``_`` are skipped, and so are the methods a dataclass generates
(all of them dunders). A dataclass's fields are its constructor's parameters, so its docstring
documents them under ``Parameters``; a :class:`typing.Protocol` cannot be instantiated, so its
placeholder signature ``(*args, **kwargs)`` is not held against its docstring. A method without
a docstring of its own that implements a documented method of a base class, with the same
signature, is documented there (the detectors document their methods once, on the protocol);
with another signature it is checked like any other.

Codes that fail the test (:data:`CHECKED_CODES`):

- ``GL08``: the object has no docstring (style guide, habit 6: every public function and class).
- ``PR01``, ``PR02``: a parameter of the signature is not documented, or a documented parameter is
  not in the signature, so that the docstring says exactly what the signature takes.
- ``PR03``: the documented parameters are not in the signature's order; free once PR01 and PR02
  pass, and it lets a reader match the two side by side.
- ``RT01``: a function that returns a value has no ``Returns`` section (numpydoc looks for a
  ``return`` with a value in the source; properties document their value in the summary).
- ``YD01``: a generator has no ``Yields`` section (same reason).
- ``SS01``, ``SS03``, ``SS06``: no summary, a summary that does not end with a period, or one that
  does not fit on one line. Cheap, and the summary is what ``help()`` and API tables show.

Not checked: ``ES01``, ``SA01``, ``EX01`` (an extended summary, See Also and Examples on every
small helper would be noise), ``SS05`` (its "infinitive verb" heuristic misfires on summaries
such as "Gains of …" or "Regressors and …"), and the formatting codes ``GL01``–``GL03``,
``PR04``–``PR10``, ``RT02``–``RT05`` (layout and punctuation that Sphinx renders anyway).

:data:`PACKAGES` is the one list of packages checked: every package of the project.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
import inspect
import pkgutil
from collections.abc import Iterator
from types import ModuleType

import pytest
from numpydoc.validate import validate

PACKAGES = ("filters", "identification", "reports", "fmus", "workbench")
"""Packages whose public API is validated: all five."""

CHECKED_CODES = frozenset({"GL08", "PR01", "PR02", "PR03", "RT01", "YD01", "SS01", "SS03", "SS06"})
"""Numpydoc error codes that fail the test (see the module docstring for the choice)."""


def package_modules(package: str) -> list[ModuleType]:
    """Import a package and every module below it.

    Parameters
    ----------
    package : str
        Importable name of the package, e.g. ``"filters"``.

    Returns
    -------
    list of module
        The package itself, then its modules and subpackages in walk order.
    """
    root = importlib.import_module(package)
    modules = [root]
    for info in pkgutil.walk_packages(root.__path__, prefix=f"{package}."):
        modules.append(importlib.import_module(info.name))
    return modules


def _is_public(name: str) -> bool:
    return not name.startswith("_")


def _defined_in(obj: object, module: ModuleType) -> bool:
    return getattr(obj, "__module__", None) == module.__name__


def _is_member(value: object) -> bool:
    """Whether a class attribute is a method or a property (not a field value)."""
    if isinstance(value, (staticmethod, classmethod)):
        value = value.__func__
    return inspect.isfunction(value) or isinstance(value, (property, functools.cached_property))


def _documented_above(cls: type, name: str, value: object) -> bool:
    """Whether an undocumented method implements a base class's documented one with the same
    signature (a strategy documents its methods once, on the protocol it derives from)."""
    if getattr(value, "__doc__", None) or not inspect.isfunction(value):
        return False
    for base in cls.__mro__[1:]:
        above = vars(base).get(name)
        if inspect.isfunction(above) and above.__doc__:
            return inspect.signature(above) == inspect.signature(value)
    return False


def _class_members(cls: type) -> Iterator[str]:
    # Dataclass-generated methods are all dunders, hence never public.
    fields = {f.name for f in dataclasses.fields(cls)} if dataclasses.is_dataclass(cls) else set()
    for name, value in vars(cls).items():
        public = _is_public(name) and name not in fields and _is_member(value)
        if public and not _documented_above(cls, name, value):
            yield name


def public_objects(module: ModuleType) -> Iterator[tuple[str, object]]:
    """Yield the dotted names of the public objects a module defines, with the objects.

    Parameters
    ----------
    module : module
        An imported module.

    Yields
    ------
    tuple of (str, object)
        ``module.function``, ``module.Class`` and ``module.Class.member`` for the public
        functions and classes defined in `module` and the public methods and properties of
        those classes.
    """
    for name, obj in vars(module).items():
        if not _is_public(name) or not _defined_in(obj, module):
            continue
        if inspect.isclass(obj):
            yield f"{module.__name__}.{name}", obj
            for member in _class_members(obj):
                yield f"{module.__name__}.{name}.{member}", vars(obj)[member]
        elif inspect.isroutine(obj):
            yield f"{module.__name__}.{name}", obj


def name_errors(name: str, obj: object, codes: frozenset[str] = CHECKED_CODES) -> list:
    """Validate one object and keep the errors whose code is in `codes`.

    Parameters
    ----------
    name : str
        The object's importable dotted name.
    obj : object
        The object itself.
    codes : frozenset of str, optional
        Numpydoc error codes to keep, by default :data:`CHECKED_CODES`.

    Returns
    -------
    list of tuple of (str, str)
        ``(code, message)`` pairs.
    """
    if inspect.isclass(obj) and getattr(obj, "_is_protocol", False):
        codes = codes - {"PR01", "PR02", "PR03"}  # typing's placeholder (*args, **kwargs)
    return [(code, message) for code, message in validate(name)["errors"] if code in codes]


def docstring_errors(package: str, codes: frozenset[str] = CHECKED_CODES) -> dict[str, list]:
    """Validate the public names of a package and keep the errors whose code is in `codes`.

    Parameters
    ----------
    package : str
        Importable name of the package.
    codes : frozenset of str, optional
        Numpydoc error codes to keep, by default :data:`CHECKED_CODES`.

    Returns
    -------
    dict
        Dotted name → list of ``(code, message)`` pairs, for the names that have any.
    """
    errors = {}
    for module in package_modules(package):
        for name, obj in public_objects(module):
            found = name_errors(name, obj, codes)
            if found:
                errors[name] = found
    return errors


def _badly_documented(x, y):
    """return x, but says nothing of y

    Parameters
    ----------
    x : float
        A number.
    z : float
        Not a parameter.
    """
    return x


def test_the_checks_catch_a_bad_docstring():
    """A docstring with a wrong parameter list and no Returns fails, with each code named."""
    name = f"{__name__}._badly_documented"
    codes = {code for code, _ in name_errors(name, _badly_documented)}
    assert codes == {"PR01", "PR02", "RT01", "SS03"}


def test_the_walk_finds_members_and_skips_reexports():
    """The walk reaches submodules and members of classes, and skips names a module imports."""
    names = {name for module in package_modules("filters") for name, _ in public_objects(module)}
    assert "filters.discrete.DiscreteFilter" in names
    assert "filters.discrete.DiscreteFilter.power" in names
    assert "filters.noise.noise_gains" in names
    assert "filters.DiscreteFilter" not in names  # re-exported by the package, defined elsewhere
    assert "filters.bounds.DiscreteFilter" not in names  # imported by the module


@pytest.mark.parametrize("package", PACKAGES)
def test_numpydoc(package):
    """Every public name of the package passes the numpydoc checks in :data:`CHECKED_CODES`."""
    errors = docstring_errors(package)
    report = "\n".join(
        f"  {name}: {code} {message}"
        for name, found in sorted(errors.items())
        for code, message in found
    )
    assert not errors, f"{len(errors)} names of {package} fail numpydoc validation:\n{report}"
