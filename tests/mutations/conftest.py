"""Every test of this folder is a mutation run: marked ``mutation`` (left out of the developer
loop by the default selection, run by CI) and kept on one pytest-xdist worker (their module
fixture starts every mutant's child run at once)."""

from __future__ import annotations

from pathlib import Path

import pytest

HERE = Path(__file__).parent


def pytest_collection_modifyitems(items):
    for item in items:
        if Path(item.path).is_relative_to(HERE):
            item.add_marker(pytest.mark.mutation)
            item.add_marker(pytest.mark.xdist_group("mutations"))
