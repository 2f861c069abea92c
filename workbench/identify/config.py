"""The ``[identify]`` table of a configuration file: a small validated reader.

The keys are declared once: those of :class:`workbench.identify.pipeline.IdentifyOptions` with
:func:`workbench.keys.setting`, those of ``[identify.conditioning]`` in :data:`CONDITIONING_KEYS`
(the fields of :class:`identification.conditioning.Conditioning`, which holds their defaults).
Unknown keys and values of the wrong type or range are refused with the key's path and the
accepted values (:func:`workbench.keys.read_table`).
"""

from __future__ import annotations

import tomllib
from dataclasses import fields
from pathlib import Path
from typing import get_args

from filters.errors import ConfigError
from identification.conditioning import Conditioning, DerivativeScheme
from workbench.identify.pipeline import IdentifyOptions
from workbench.keys import Field, read_table, robot_from_file, schema_of

CONDITIONING_KEYS = {
    "position_cutoff": {"kind": (float, bool), "doc": "Hz of the position low-pass; false: none"},
    "filter_order": {"positive": True, "doc": "order of that Butterworth filter"},
    "derivative": {"choices": get_args(DerivativeScheme), "doc": "derivative scheme"},
    "decimation": {"positive": True, "doc": "keep one sample in this many"},
    "settle_time": {"minimum": 0.0, "doc": "s dropped at each end"},
}
"""The ``[identify.conditioning]`` keys: fields of :class:`Conditioning` (which holds their
defaults), with their checks."""


def _conditioning_schema() -> dict[str, Field]:
    defaults = {f.name: f.default for f in fields(Conditioning)}
    return {
        key: Field(spec.pop("kind", type(defaults[key])), defaults[key], **spec)
        for key, spec in ((key, dict(spec)) for key, spec in CONDITIONING_KEYS.items())
    }


def load_identify_config(path: str | Path) -> IdentifyOptions:
    """Read the ``[identify]`` table of a TOML file (keys of :class:`IdentifyOptions`).

    ``[identify.conditioning]`` holds the fields of :class:`Conditioning`
    (``position_cutoff = false`` for no position filter). Relative data paths and a robot file
    are taken from the file's folder.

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
    except UnicodeDecodeError as error:
        raise ConfigError(f"{path}: byte {error.start} is not UTF-8; save it as UTF-8") from None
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
        Folder relative data paths and a robot file are taken from; None leaves them as given.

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
    options = read_table(values, schema_of(IdentifyOptions), path="identify", source=source)
    for key in ("data", "validation_data"):
        if options[key] is not None:
            options[key] = Path(options[key]) if folder is None else folder / options[key]
    options["robot"] = robot_from_file(options["robot"], folder)
    settings = read_table(
        conditioning, _conditioning_schema(), path="identify.conditioning", source=source
    )
    if settings["position_cutoff"] is True:
        raise ConfigError(
            f"{source}: identify.conditioning.position_cutoff = true: give Hz or false"
        )
    if settings["position_cutoff"] is False:
        settings["position_cutoff"] = None
    return IdentifyOptions(**options, conditioning=Conditioning(**settings))
