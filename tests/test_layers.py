"""Imports point down only: between the packages (design.md's layers) and between the stages of
``workbench/`` (the README's architecture section); fmpy is imported only inside ``fmus/``.

Reference: the layering as the README states it. Every ``import`` of every module is read with
:mod:`ast` (function-level imports included), so a wrong one anywhere fails the test with its
file and line.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = {
    "filters": set(),
    "identification": {"filters"},
    "fmus": {"identification", "filters"},
    "reports": {"filters"},
    "workbench": {"reports", "fmus", "identification", "filters"},
}
"""Package → the project packages it may import (besides itself)."""
STAGES = {
    "workbench": 0,
    "workbench.keys": 0,
    "workbench.blas": 0,
    "workbench.simulation": 1,
    "workbench.detection": 2,
    "workbench.study": 3,
    "workbench.identify": 3,
    "workbench.campaign": 4,
    "workbench.deploy": 4,
    "workbench.cli": 5,
    "workbench.__main__": 5,
    "workbench.commands": 5,
    "workbench.bench": 5,
    "workbench.progress": 5,
    "workbench.interrupts": 5,
}
"""Stage of ``workbench/`` → its rank: a module imports from its own stage or lower ranks only;
the study and the identification (rank 3) do not import each other; the top (rank 5: the CLI,
its commands and benchmarks) may use itself freely."""
SIBLING_RANKS = {3}


def _imports(path: Path) -> list[tuple[int, str]]:
    """(line, absolute module name) of every import in a file."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level > 0:
            found.append((node.lineno, "." * node.level + (node.module or "")))
        elif isinstance(node, ast.ImportFrom) and node.module:
            found.append((node.lineno, node.module))
            found += [(node.lineno, f"{node.module}.{alias.name}") for alias in node.names]
    return found


def _module(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _stage(module: str) -> str | None:
    """The longest stage name that ``module`` is, or is inside (``workbench`` itself is only
    the package's ``__init__``)."""
    matches = [
        s for s in STAGES if module == s or (s != "workbench" and module.startswith(f"{s}."))
    ]
    return max(matches, key=len) if matches else None


def _files(package: str) -> list[Path]:
    return sorted((ROOT / package).rglob("*.py"))


@pytest.mark.parametrize("package", list(PACKAGES))
def test_packages_import_only_the_layers_below(package):
    wrong = []
    for path in _files(package):
        for line, name in _imports(path):
            top = name.split(".")[0]
            if name.startswith("."):
                wrong.append(f"{path.relative_to(ROOT)}:{line} relative import (absolute only)")
            if top in PACKAGES and top != package and top not in PACKAGES[package]:
                wrong.append(f"{path.relative_to(ROOT)}:{line} imports {name}")
            if top == "fmpy" and package != "fmus":
                wrong.append(f"{path.relative_to(ROOT)}:{line} imports fmpy (only fmus/ may)")
    assert not wrong, "\n".join(wrong)


def test_workbench_stages_import_downward():
    wrong = []
    for path in _files("workbench"):
        source = _stage(_module(path))
        assert source is not None, f"{path.relative_to(ROOT)} is in no stage of STAGES"
        for line, name in _imports(path):
            target = _stage(name)
            if target is None or target == source or not name.startswith("workbench"):
                continue
            if STAGES[target] > STAGES[source] or (
                STAGES[target] == STAGES[source] and STAGES[source] in SIBLING_RANKS
            ):
                wrong.append(f"{path.relative_to(ROOT)}:{line}: {source} imports {name}")
    assert not wrong, "\n".join(wrong)


def test_the_check_sees_a_wrong_import(tmp_path):
    """The reader finds an upward import (the test above cannot pass vacuously)."""
    module = tmp_path / "bad.py"
    module.write_text(
        "def f():\n    from workbench.study.run import run_study\nfrom ..study import run\n"
    )
    assert (2, "workbench.study.run.run_study") in _imports(module)
    assert (3, "..study") in _imports(module)
    assert _stage("workbench.study.run.run_study") == "workbench.study"
    assert STAGES[_stage("workbench.study.run")] > STAGES[_stage("workbench.detection.settings")]
