"""The provenance block of a report: configuration, seed, settings and package versions."""

from __future__ import annotations

import importlib.metadata
import platform
from collections.abc import Mapping, Sequence

import pandas as pd

from reports.html import HtmlDocument, Section

DEFAULT_PACKAGES = (
    "impact-workbench",
    "numpy",
    "scipy",
    "control",
    "pandas",
    "matplotlib",
    "casadi",
    "fmpy",
)
"""Distributions whose versions the provenance block lists by default."""


def package_versions(names: Sequence[str] = DEFAULT_PACKAGES) -> dict[str, str]:
    """Return the installed version of each distribution, ``"not installed"`` when absent.

    Parameters
    ----------
    names : sequence of str, optional
        Distribution names as on the package index.

    Returns
    -------
    dict of str to str
        ``python`` first, then each name.
    """
    versions = {"python": platform.python_version()}
    for name in names:
        try:
            versions[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return versions


def add_provenance(
    document: HtmlDocument,
    *,
    config_text: str | None = None,
    seed: int | None = None,
    settings: Mapping[str, object] | None = None,
    versions: Mapping[str, str] | None = None,
) -> Section:
    """Append the section saying what produced the report: configuration, seed, versions.

    Parameters
    ----------
    document : HtmlDocument
        The page.
    config_text : str, optional
        The configuration as written (e.g. the TOML file); shown verbatim, escaped.
    seed : int, optional
        The random seed; None when nothing random was drawn.
    settings : mapping, optional
        Further named settings (sampling time, resolution, …), shown in a table.
    versions : mapping, optional
        Distribution → version; :func:`package_versions` by default.

    Returns
    -------
    Section
        The new section.
    """
    section = document.section("Provenance")
    seed_text = "none (nothing random is drawn)" if seed is None else str(int(seed))
    rows = {"seed": seed_text, **(settings or {})}
    section.table(_two_columns(rows, "setting", "value"), caption="Settings", index=False)
    chosen = package_versions() if versions is None else dict(versions)
    section.table(_two_columns(chosen, "package", "version"), caption="Versions", index=False)
    if config_text is not None:
        section.paragraph("Configuration:")
        section.preformatted(config_text)
    return section


def _two_columns(rows: Mapping[str, object], key: str, value: str) -> pd.DataFrame:
    return pd.DataFrame({key: list(rows), value: list(rows.values())})
