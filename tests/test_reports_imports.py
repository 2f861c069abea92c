"""Importing :mod:`reports` is cheap: its public names are imported when first used (PEP 562),
so that a command writing a result folder, or a figure worker, does not load matplotlib and
scipy.signal. Reference: ``sys.modules`` of a fresh interpreter; each public name is the object
its own module defines.
"""

from __future__ import annotations

import importlib
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import reports

REPOSITORY = Path(__file__).resolve().parents[1]
HEAVY = ("matplotlib", "scipy.signal", "control")


def test_result_folders_and_figure_workers_load_no_plotting_library():
    code = (
        "import json, sys\nimport reports.folders, reports.rendering\n"
        f"print(json.dumps([m for m in {HEAVY!r} if m in sys.modules]))"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True,
        env=dict(os.environ, PYTHONPATH=str(REPOSITORY)),
    )  # fmt: skip
    assert json.loads(done.stdout) == [], "imported with the result folders"


@pytest.mark.parametrize("name", reports.__all__)
def test_each_public_name_is_its_modules_own(name):
    value = getattr(reports, name)
    assert value is getattr(importlib.import_module(reports._EXPORTS[name]), name)
    assert name in dir(reports)


def test_an_unknown_name_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'render'"):
        _ = reports.render
