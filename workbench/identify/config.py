"""The ``[identify]`` table of a configuration file: a small validated reader.

Keys are those of :class:`workbench.identify.pipeline.IdentifyOptions`; ``[identify.conditioning]``
holds the fields of :class:`identification.conditioning.Conditioning`. Unknown keys and values
of the wrong type or range are refused with the key's path and the accepted values.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

from filters.errors import ConfigError
from identification.conditioning import Conditioning
from workbench.identify.pipeline import IdentifyOptions

_OPTION_TYPES: dict[str, tuple[type, ...] | tuple[str, ...]] = {
    "robot": (str,),
    "elastic": (bool,),
    "harmonics": (int,),
    "base_frequency": (float,),
    "duration": (float,),
    "kappa": (float,),
    "torque_noise": (float,),
    "method": ("ols", "wls"),
    "criterion": ("condition", "d-optimality"),
    "max_iterations": (int,),
    "seed": (int,),
    "min_speed": (float,),
    "bandwidth": (float,),
    "data": (Path,),
    "validation_data": (Path,),
}
_CONDITIONING_TYPES: dict[str, tuple[type, ...] | tuple[str, ...]] = {
    "position_cutoff": (float, bool),
    "filter_order": (int,),
    "derivative": ("central", "D1", "D2", "backward"),
    "decimation": (int,),
    "settle_time": (float,),
}
_POSITIVE = {"bandwidth", "harmonics", "base_frequency", "duration", "filter_order", "decimation"}


def load_identify_config(path: str | Path) -> IdentifyOptions:
    """Read the ``[identify]`` table of a TOML file (keys of :class:`IdentifyOptions`).

    ``[identify.conditioning]`` holds the fields of :class:`Conditioning`
    (``position_cutoff = false`` for no position filter). Relative data paths are taken from the
    file's folder.

    Parameters
    ----------
    path : str or pathlib.Path
        The TOML file.

    Returns
    -------
    IdentifyOptions
        The options, defaults for the keys not given.

    Raises
    ------
    ConfigError
        Unreadable or invalid TOML; an unknown key or a value of the wrong type or range, named
        by its path (``identify.conditioning.decimation``) with the accepted values.
    """
    path = Path(path)
    try:
        document = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as error:
        raise ConfigError(f"{path}: cannot read the configuration ({error.strerror})") from None
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"{path}: not valid TOML ({error})") from None
    unknown = sorted(set(document) - {"identify"})
    if unknown:
        raise ConfigError(f"{path}: unknown table or key {unknown[0]!r} (accepted: identify)")
    return options_from_table(document.get("identify", {}), source=str(path), folder=path.parent)


def options_from_table(
    table: dict, *, source: str = "configuration", folder: Path | None = None
) -> IdentifyOptions:
    """:class:`IdentifyOptions` from a parsed ``[identify]`` table.

    The keys and their checks are those of :func:`load_identify_config`.

    Parameters
    ----------
    table : dict
        The table, with an optional ``conditioning`` sub-table.
    source : str
        The file name, for messages.
    folder : pathlib.Path, optional
        Folder relative data paths are taken from; None leaves them as given.

    Returns
    -------
    IdentifyOptions
        The checked options.

    Raises
    ------
    ConfigError
        On an unknown key or a value of the wrong type or range, named by its path.
    """
    values = dict(table)
    conditioning = values.pop("conditioning", {})
    if not isinstance(conditioning, dict):
        raise ConfigError(f"{source}: identify.conditioning must be a table")
    options = _checked(values, _OPTION_TYPES, "identify", source)
    for key in ("data", "validation_data"):
        if key in options and folder is not None:
            options[key] = folder / options[key]
    settings = _checked(conditioning, _CONDITIONING_TYPES, "identify.conditioning", source)
    if settings.get("position_cutoff") is True:
        raise ConfigError(
            f"{source}: identify.conditioning.position_cutoff = true: give Hz or false"
        )
    if settings.get("position_cutoff") is False:
        settings["position_cutoff"] = None
    return IdentifyOptions(**options, conditioning=Conditioning(**settings))


def _checked(table: dict, types: dict, prefix: str, source: str) -> dict:
    result = {}
    for key, value in table.items():
        where = f"{source}: {prefix}.{key}"
        if key not in types:
            raise ConfigError(f"{where}: unknown key (accepted: {', '.join(types)})")
        result[key] = _value(value, types[key], key, where)
    return result


def _value(value, accepted: tuple, key: str, where: str):
    if isinstance(accepted[0], str):
        if value not in accepted:
            choices = ", ".join(repr(a) for a in accepted)
            raise ConfigError(f"{where} = {value!r}: must be one of {choices}")
        return value
    kind = accepted[0]
    if kind is Path and isinstance(value, str):
        return Path(value)
    if isinstance(value, bool) and bool in accepted:
        return value
    if kind is float and isinstance(value, int | float) and not isinstance(value, bool):
        value = float(value)
    elif kind in (str, bool, int) and type(value) is kind:
        pass
    else:
        names = {float: "a number", int: "an integer", str: "a string", bool: "true or false"}
        raise ConfigError(f"{where} = {value!r}: must be {names.get(kind, 'a file path')}")
    if kind in (int, float) and (value <= 0 if key in _POSITIVE else value < 0):
        bound = "> 0" if key in _POSITIVE else "≥ 0"
        raise ConfigError(f"{where} = {value!r}: must be {bound}")
    return value
