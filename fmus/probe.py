"""Load an FMU's binary, instantiate it and take one step, in a child process.

A broken binary does not always fail politely: a corrupted library can kill the process that
loads it (SIGBUS, SIGSEGV, SIGILL). :func:`probe_fmu` runs ``python -m fmus.probe`` as a child
process, which drives the FMU with :class:`fmus.driver.FMUDriver` for one communication step
from rest and answers one JSON line; a child killed by a signal is reported by the signal's
name, so that the caller reports a crash instead of suffering it. An FMU file that stepped once
is not probed again by the same process (the answer is kept by its SHA-256 and the map).
"""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

from fmus.errors import FMUFileError
from fmus.extraction import run_with_own_scratch
from fmus.variable_map import VariableMap

PROBE_TIMEOUT = 120.0
"""Seconds the child may take (importing fmpy and numpy, unzipping, one step) before it is
killed and the FMU reported as hanging."""
ANSWER = "fmu-probe"
"""Key of the child's answer line, told apart from anything the FMU prints on stdout."""


def probe_fmu(
    path: str | Path, *, mapping: VariableMap | None = None, timeout: float = PROBE_TIMEOUT
) -> str | None:
    """Load, instantiate and step an FMU once in a child process (module docstring).

    Parameters
    ----------
    path : str or pathlib.Path
        The FMU file.
    mapping : VariableMap, optional
        Our names → its names.
    timeout : float
        Seconds before the child is killed (s).

    Returns
    -------
    str or None
        None when the FMU loaded, instantiated and took a step with finite outputs; else what
        went wrong (the child's error message, or the signal that killed it), without the
        FMU's name, which the caller gives.
    """
    mapping = mapping or VariableMap()
    request = {
        "fmu": str(Path(path).absolute()),
        "names": dict(mapping.names),
        "templates": dict(mapping.templates),
        "source": None if mapping.source is None else str(mapping.source),
    }
    try:
        content = hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError as error:
        return f"cannot be read: {error.strerror or error}"
    key = (content, json.dumps([request["names"], request["templates"]], sort_keys=True))
    if key in _STEPPED:
        return None
    problem = _run_child(request, timeout)
    if problem is None:
        _STEPPED.add(key)
        return None
    for name in (request["fmu"], str(path), Path(path).name):  # the caller names the FMU
        problem = problem.removeprefix(f"FMU {name}: ")
    return problem


_STEPPED: set[tuple[str, str]] = set()
"""(SHA-256 of the FMU file, map) of the FMUs this process saw step: not probed again."""


def _run_child(request: dict, timeout: float) -> str | None:
    try:
        done = run_with_own_scratch(
            [sys.executable, "-m", "fmus.probe"],
            input=json.dumps(request),
            timeout=timeout,
            env=_child_environment(),
        )
    except subprocess.TimeoutExpired:
        return (
            f"loading its binary, instantiating it and taking one step did not finish within "
            f"{timeout:g} s (the child process was killed): the FMU hangs"
        )
    if done.returncode < 0:
        return (
            f"loading its binary, instantiating it and taking one step killed the child "
            f"process with {_signal_name(-done.returncode)}: the binary is broken"
        )
    answer = _answer(done.stdout)
    if done.returncode == 0 and answer is not None and answer.get("problem") is None:
        return None
    if answer is not None and answer.get("problem"):
        return str(answer["problem"])
    last = (done.stderr.strip().splitlines() or ["no output"])[-1]
    return f"the child process that loads it exited with status {done.returncode}: {last}"


def check_loads(path: str | Path, *, mapping: VariableMap | None = None) -> None:
    """Raise unless the FMU loads, instantiates and steps in a child process.

    Parameters
    ----------
    path : str or pathlib.Path
        The FMU file.
    mapping : VariableMap, optional
        Our names → its names.

    Raises
    ------
    FMUFileError
        With :func:`probe_fmu`'s answer, naming the FMU.
    """
    problem = probe_fmu(path, mapping=mapping)
    if problem:
        raise FMUFileError(f"FMU {path}: {problem}")


def _child_environment() -> dict[str, str]:
    """This process's environment, with this package first on the child's import path."""
    root = str(Path(__file__).resolve().parents[1])
    path = os.environ.get("PYTHONPATH")
    return os.environ | {"PYTHONPATH": root if not path else root + os.pathsep + path}


def _signal_name(number: int) -> str:
    try:
        name = signal.Signals(number).name
    except ValueError:
        return f"signal {number}"
    description = signal.strsignal(number)
    return f"{name} ({description})" if description else name


def _answer(stdout: str) -> dict | None:
    for line in reversed(stdout.splitlines()):
        try:
            answer = json.loads(line)
        except ValueError:
            continue
        if isinstance(answer, dict) and ANSWER in answer:
            return answer
    return None


def step_once(path: Path, mapping: VariableMap) -> None:
    """Drive the FMU for one communication step from rest, here, in this process.

    Parameters
    ----------
    path : pathlib.Path
        The FMU file.
    mapping : VariableMap
        Our names → its names.

    Raises
    ------
    FMUError
        When it cannot be loaded or instantiated, a call fails or an output is not finite.
    """
    from fmus.driver import FMUDriver

    with FMUDriver(path, n_steps=1, mapping=mapping) as driver:
        driver.step(0)
        driver.check_finite(1)


def main() -> int:
    """The child: read the request on stdin, step the FMU once, print the answer line.

    Returns
    -------
    int
        0 when the FMU stepped, 1 when it failed (the answer says why).
    """
    request = json.loads(sys.stdin.read())
    source = request.get("source")
    mapping = VariableMap(
        names=request.get("names", {}),
        templates=request.get("templates", {}),
        source=None if source is None else Path(source),
    )
    try:
        step_once(Path(request["fmu"]), mapping)
        problem = None
    except Exception as error:  # the child reports every failure as one line
        problem = " ".join(str(error).split()) or type(error).__name__
    print(json.dumps({ANSWER: 1, "problem": problem}), flush=True)
    return 0 if problem is None else 1


if __name__ == "__main__":
    sys.exit(main())
