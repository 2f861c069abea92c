"""The project's packages are this repository's (PyPI has unrelated ``filters``, ``reports``,
``workbench`` packages), and the tree passes the linter configured in pyproject.toml."""

from __future__ import annotations

import importlib
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("name", ["workbench", "filters", "identification", "fmus", "reports"])
def test_package_imports_from_this_repository(name):
    module = importlib.import_module(name)
    assert Path(module.__file__).resolve().parent == ROOT / name


def test_catalog_files_ship_with_the_package():
    from identification import catalog_names

    assert len(catalog_names()) >= 3


@pytest.mark.skipif(shutil.which("ruff") is None, reason="ruff is in the test extra")
def test_tree_passes_ruff():
    for command in (["ruff", "check", "."], ["ruff", "format", "--check", "."]):
        done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, check=False)
        assert done.returncode == 0, done.stdout + done.stderr
