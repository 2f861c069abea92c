"""Check a detector FMU: the variables of :mod:`fmus.detector_fmu`, then one step in a child.

A detector FMU has, per axis j = 1…n, Real inputs ``q_meas[j]``, ``tau_m[j]`` (and
``theta_meas[j]`` when elastic), Real outputs ``r[j]``, ``threshold[j]``, Boolean outputs
``alarm[j]`` and ``alarm``, and the parameters ``k`` (Real) and ``persistence`` (Integer). In an
FMI 3.0 detector Real is Float64 and Integer Int32, and each Real block may be one array variable
of dimension n (FMI 3.0, 2.4.7.4). The binary is loaded, instantiated and stepped once at rest in
a child process, so that a broken one is reported with its exit status rather than suffered.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from fmus.detector_runner import detector_axes
from fmus.extraction import run_with_own_scratch
from fmus.fmu_file import read_checked_description

PROBE_TIMEOUT = 120.0
"""Seconds the child may take to load, instantiate and step the detector before it is killed."""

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
    """Whether an FMU declares the detector's outputs (``r[1]`` or an array ``r``, and ``alarm``).

    Parameters
    ----------
    path : str or pathlib.Path
        The FMU.

    Returns
    -------
    bool
    """
    names = {v.name for v in read_checked_description(path).modelVariables}
    return ("r[1]" in names or "r" in names) and "alarm" in names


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
    description = read_checked_description(path)
    variables = {v.name: v for v in description.modelVariables}
    real, integer = ("Float64", "Int32") if description.fmiVersion == "3.0" else ("Real", "Integer")
    n = detector_axes(variables)
    elastic = "theta_meas[1]" in variables or "theta_meas" in variables
    wanted = [("alarm", "output", "Boolean"), ("k", "parameter", real),
              ("persistence", "parameter", integer)]  # fmt: skip
    blocks = [("q_meas", "input", real), ("tau_m", "input", real), ("r", "output", real),
              ("threshold", "output", real), ("alarm", "output", "Boolean")]  # fmt: skip
    if elastic:
        blocks.append(("theta_meas", "input", real))
    for block, causality, kind in blocks:
        array = variables.get(block) if block != "alarm" else None
        if array is not None and array.dimensions:
            wanted.append((block, causality, kind))
        else:
            wanted += [(f"{block}[{j}]", causality, kind) for j in range(1, n + 1)]
    problems = []
    for name, causality, kind in wanted:
        variable = variables.get(name)
        if variable is None:
            problems.append(f"no {kind} {causality} {name!r}")
        elif variable.causality != causality or variable.type != kind:
            problems.append(f"{name!r} is a {variable.type} {variable.causality}, not a {kind} "
                            f"{causality}")  # fmt: skip
    if load and not problems:
        problems += _step_problems(path)
    return n, elastic, problems


def _step_problems(path: str | Path) -> list[str]:
    """Load, instantiate and step the detector once at rest in a child process (its extracted
    files removed however it ends): nothing, or what went wrong."""
    try:
        done = run_with_own_scratch([sys.executable, "-c", PROBE, str(path)], timeout=PROBE_TIMEOUT)
    except subprocess.TimeoutExpired:
        return [f"loading and stepping it did not finish within {PROBE_TIMEOUT:g} s (killed)"]
    if done.returncode == 0:
        return []
    last = (done.stderr.strip().splitlines() or [f"exit status {done.returncode}"])[-1]
    return [f"loading and stepping it failed: {last}"]
