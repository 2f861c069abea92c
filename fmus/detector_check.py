"""Check a detector FMU: the variables of :mod:`fmus.detector_fmu`, then one step in a child.

A detector FMU has, per axis j = 1…n, Real inputs ``q_meas[j]``, ``tau_m[j]`` (and
``theta_meas[j]`` when elastic), Real outputs ``r[j]``, ``threshold[j]``, Boolean outputs
``alarm[j]`` and ``alarm``, and the parameters ``k`` (Real) and ``persistence`` (Integer). The
binary is loaded, instantiated and stepped once at rest in a child process, so that a broken
one is reported with its exit status rather than suffered.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from fmus.fmu_file import read_checked_description

PROBE = (
    "import sys, numpy as np\n"
    "from fmus.detector_runner import DetectorFMU\n"
    "fmu = DetectorFMU(sys.argv[1])\n"
    "n = fmu.n\n"
    "r, th, al = fmu.run(np.zeros((2, n)), np.zeros((2, n)), np.zeros((2, n)))\n"
    "fmu.close()\n"
    "assert np.isfinite(r).all() and np.isfinite(th).all()\n"
)


def is_detector_description(path: str | Path) -> bool:
    """Whether an FMU declares the detector's outputs (``r[1]`` and ``alarm``).

    Parameters
    ----------
    path : str or pathlib.Path
        The FMU.

    Returns
    -------
    bool
    """
    names = {v.name for v in read_checked_description(path).modelVariables}
    return "r[1]" in names and "alarm" in names


def detector_problems(path: str | Path, *, load: bool = True) -> tuple[int, bool, list[str]]:
    """What a detector FMU lacks, and whether its binary steps.

    Parameters
    ----------
    path : str or pathlib.Path
        The FMU.
    load : bool
        Also step it once in a child process.

    Returns
    -------
    tuple
        (axes, elastic, problems): the problems empty when the FMU can be the detector.
    """
    variables = {v.name: v for v in read_checked_description(path).modelVariables}
    n = sum(1 for name in variables if name.startswith("r["))
    elastic = "theta_meas[1]" in variables
    wanted = [("alarm", "output", "Boolean"), ("k", "parameter", "Real"),
              ("persistence", "parameter", "Integer")]  # fmt: skip
    blocks = [("q_meas", "input", "Real"), ("tau_m", "input", "Real"), ("r", "output", "Real"),
              ("threshold", "output", "Real"), ("alarm", "output", "Boolean")]  # fmt: skip
    if elastic:
        blocks.append(("theta_meas", "input", "Real"))
    wanted += [(f"{b}[{j}]", c, t) for b, c, t in blocks for j in range(1, n + 1)]
    problems = []
    for name, causality, kind in wanted:
        variable = variables.get(name)
        if variable is None:
            problems.append(f"no {kind} {causality} {name!r}")
        elif variable.causality != causality or variable.type != kind:
            problems.append(f"{name!r} is a {variable.type} {variable.causality}, not a {kind} "
                            f"{causality}")  # fmt: skip
    if load and not problems:
        done = subprocess.run([sys.executable, "-c", PROBE, str(path)], capture_output=True,
                              text=True, timeout=120, check=False)  # fmt: skip
        if done.returncode != 0:
            last = (done.stderr.strip().splitlines() or [f"exit status {done.returncode}"])[-1]
            problems.append(f"loading and stepping it failed: {last}")
    return n, elastic, problems
