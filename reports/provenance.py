"""The provenance block of a report: date, version and commit, configuration as given and as
run, seed, settings, the SHA-256 of the input files, and package versions."""

from __future__ import annotations

import datetime
import hashlib
import importlib.metadata
import platform
import subprocess
from collections.abc import Mapping, Sequence
from pathlib import Path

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


def sha256_of(path: str | Path) -> str:
    """Return the SHA-256 of a file's bytes, in hex.

    Parameters
    ----------
    path : str or Path
        The file.

    Returns
    -------
    str
    """
    digest = hashlib.sha256()
    with open(path, "rb") as stream:
        for block in iter(lambda: stream.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def git_commit(folder: str | Path) -> str:
    """Return the git commit of the checkout holding ``folder``.

    ``+ changes`` follows it when the tracked files differ from it; ``"not a git checkout"``
    stands for an installed package or a machine without git.

    Parameters
    ----------
    folder : str or Path
        A folder of the source tree.

    Returns
    -------
    str
    """

    def git(*arguments: str) -> str:
        done = subprocess.run(
            ["git", "-C", str(folder), *arguments], capture_output=True, text=True, timeout=10,
            check=True,
        )  # fmt: skip
        return done.stdout.strip()

    try:
        commit = git("rev-parse", "HEAD")
        changed = git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError):
        return "not a git checkout"
    return f"{commit} + changes" if changed else commit


def utc_now() -> str:
    """Return the date and time now, UTC, to the second (ISO 8601).

    Returns
    -------
    str
        E.g. ``"2026-03-01T12:00:00+00:00"``.
    """
    return datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")


def add_provenance(
    document: HtmlDocument,
    *,
    config_text: str | None = None,
    seed: int | None = None,
    settings: Mapping[str, object] | None = None,
    versions: Mapping[str, str] | None = None,
    files: Mapping[str, str | Path] | None = None,
    effective_config: str | None = None,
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
    files : mapping, optional
        What a file is (``"robot file"``, ``"plant FMU"``) → its path; listed with its SHA-256.
    effective_config : str, optional
        The configuration as run, every key with its value (defaults merged in).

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
    if files:
        rows = pd.DataFrame(
            {
                "input": list(files),
                "file": [Path(p).name for p in files.values()],
                "SHA-256": [sha256_of(p) for p in files.values()],
            }
        )
        section.table(rows, caption="Input files", index=False, compact=True)
    if config_text is not None:
        section.paragraph("Configuration, as given:")
        section.preformatted(config_text)
    if effective_config is not None:
        section.paragraph("Configuration, as run (every key, the defaults merged in):")
        section.preformatted(effective_config)
    return section


def _two_columns(rows: Mapping[str, object], key: str, value: str) -> pd.DataFrame:
    return pd.DataFrame({key: list(rows), value: list(rows.values())})
