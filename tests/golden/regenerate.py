"""Regenerate the golden tables of ``tests/test_golden_outputs.py``.

Run from the repository root only when a change is meant to change the numbers (say so in the
commit): ``python tests/golden/regenerate.py``. It runs the commands of :data:`COMMANDS` on the
configurations beside this file, copies their tables into ``expected/`` and records the
environment they were computed in (``fingerprint.json``): bit-identity is only promised within one
environment (library versions, compiler, BLAS kernel).

Elsewhere the test compares to a tolerance, so a change that moves only the last bits (the closed
loop's per-step work moved to C, 5498af3, agrees with the numpy loop to rounding) passes there
unseen and fails later on a machine of the recorded environment. Before a change to the numerics
lands, run the test where ``fingerprint()`` equals the file, or regenerate the tables there.
"""

from __future__ import annotations

import json
import platform
import shutil
import subprocess
import sys
import tempfile
from importlib.metadata import version
from pathlib import Path

HERE = Path(__file__).resolve().parent
EXPECTED = HERE / "expected"
COMMANDS = {
    "study-rigid": ["study", "study-rigid.toml", "--quiet"],
    "study-elastic": ["study", "study-elastic.toml", "--quiet"],
    "campaign": ["campaign", "campaign.toml", "--quiet"],
    "identify": ["identify", "identify.toml", "--quiet"],
}
"""Output folder → the ``workbench`` command that writes it (run in this folder)."""
TABLES = ("*.csv", "estimate.json")
LIBRARIES = ("numpy", "scipy", "casadi", "pandas", "pyarrow", "control", "threadpoolctl")


def fingerprint() -> dict[str, str]:
    """What the last bits of the tables depend on besides the code."""
    import numpy  # noqa: F401  (loads the BLAS that threadpool_info reports)
    from threadpoolctl import threadpool_info

    compiler = subprocess.run(["cc", "--version"], capture_output=True, text=True, check=False)
    blas = sorted(  # numpy's own BLAS: other libraries loaded in the process may bring theirs
        f"{i['internal_api']} {i.get('architecture')}"
        for i in threadpool_info()
        if "numpy" in i["filepath"]
    )
    return {
        "python": platform.python_version(),
        "machine": platform.machine(),
        "compiler": compiler.stdout.splitlines()[0] if compiler.stdout else "",
        "blas": ", ".join(blas),
        **{name: version(name) for name in LIBRARIES},
    }


def tables(folder: Path) -> list[Path]:
    """The golden files of one output folder, relative to it, sorted."""
    return sorted(p.relative_to(folder) for pattern in TABLES for p in folder.glob(pattern))


def run(out: Path) -> None:
    """Run every command of :data:`COMMANDS`, each into ``out / NAME``."""
    for name, arguments in COMMANDS.items():
        command = [sys.executable, "-m", "workbench", *arguments, "--out", str(out / name)]
        subprocess.run(command, cwd=HERE, check=True, stdout=subprocess.DEVNULL)


def main() -> None:
    with tempfile.TemporaryDirectory() as scratch:
        run(Path(scratch))
        shutil.rmtree(EXPECTED, ignore_errors=True)
        for name in COMMANDS:
            for relative in tables(Path(scratch) / name):
                target = EXPECTED / name / relative
                target.parent.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(Path(scratch) / name / relative, target)
    text = json.dumps(fingerprint(), indent=2, sort_keys=True) + "\n"
    (HERE / "fingerprint.json").write_text(text)


if __name__ == "__main__":
    main()
