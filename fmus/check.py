"""Check whether an FMU can serve as the arm plant, and say exactly what is missing.

:func:`check_fmu` reads an FMU, finds each of our variables under the FMU's names (structured
names, FMI 3.0 arrays or a mapping file, see :mod:`fmus.variables`), checks causalities, types,
units, value references and capability flags, then loads the binary, instantiates it and takes
one step in a child process (:mod:`fmus.probe`), and returns an :class:`FMUCheck`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from fmus.fmu_file import read_checked_description
from fmus.probe import probe_fmu
from fmus.variables import ELASTIC_BLOCKS, VariableMap, interface_problems

COARSE_STEP = 1e-3
"""Communication step of the paper's co-simulation (s): a default experiment step above it
hints at a plant whose outputs change more coarsely than the master steps it."""


@dataclass(frozen=True)
class FMUCheck:
    """What an FMU provides of the plant interface.

    Parameters
    ----------
    path : pathlib.Path
        The FMU.
    fmi_version, model_name : str
        From its model description.
    n_axes : int
        Number of ``q[j]`` outputs found.
    elastic : bool
        Whether it provides ``theta`` and ``thetad`` (an elastic-joint plant).
    provided : tuple of (str, str, int, str)
        (our name, its name, value reference, unit or "") of every variable found.
    missing : tuple of str
        Our names not found.
    problems : tuple of str
        Reasons it cannot be used (empty when it can).
    notes : tuple of str
        Warnings that do not prevent its use.
    capabilities : dict
        Co-simulation capability flags.
    """

    path: Path
    fmi_version: str
    model_name: str
    n_axes: int
    elastic: bool
    provided: tuple[tuple[str, str, int, str], ...]
    missing: tuple[str, ...]
    problems: tuple[str, ...]
    notes: tuple[str, ...]
    capabilities: dict = field(default_factory=dict)

    @property
    def usable(self) -> bool:
        """True when the master can drive it as a plant."""
        return not self.problems

    def to_frame(self) -> pd.DataFrame:
        """The provided variables as a table, one row each.

        Returns
        -------
        pandas.DataFrame
            Columns ``ours``, ``theirs``, ``value_reference`` and ``unit``.
        """
        return pd.DataFrame(
            list(self.provided), columns=["ours", "theirs", "value_reference", "unit"]
        )

    def format(self) -> str:
        """A plain-text report.

        Returns
        -------
        str
            One line for the FMU, one per variable block, then the missing names, notes,
            problems and the verdict.
        """
        kind = "elastic" if self.elastic else "rigid"
        lines = [
            f"{self.path.name}: FMI {self.fmi_version} co-simulation, model "
            f"{self.model_name!r}, {self.n_axes} axes ({kind} plant interface)"
        ]
        lines += self._block_lines()
        lines += [f"  missing: {', '.join(self.missing)}"] if self.missing else []
        lines += [f"  note: {note}" for note in self.notes]
        lines += [f"  PROBLEM: {problem}" for problem in self.problems]
        lines.append("usable as the plant" if self.usable else "NOT usable as the plant")
        return "\n".join(lines)

    def _block_lines(self) -> list[str]:
        blocks: dict[str, list[tuple[str, str]]] = {}
        for ours, theirs, _, unit in self.provided:
            blocks.setdefault(ours.split("[")[0], []).append((theirs, unit))
        lines = []
        for block, entries in blocks.items():
            names = [theirs for theirs, _ in entries]
            shown = ", ".join(names) if len(names) <= 2 else f"{names[0]} … {names[-1]}"
            unit = f" [{entries[0][1]}]" if entries[0][1] else ""
            lines.append(f"  {block + f'[1..{len(names)}]':<14} <- {shown}{unit}")
        return lines


def _capabilities(description) -> dict:
    cs = description.coSimulation
    names = (
        "canHandleVariableCommunicationStepSize",
        "canGetAndSetFMUstate",
        "canSerializeFMUstate",
        "canInterpolateInputs",
        "maxOutputDerivativeOrder",
    )
    return {name: getattr(cs, name, None) for name in names}


def _notes(description, found: dict, capabilities: dict, ts: float) -> list[str]:
    notes = []
    if "tau_ext" not in found:
        notes.append("no tau_ext input: the external torque is added to the motor torque")
    if "qdd" not in found:
        notes.append("no qdd output: the acceleration is recorded as NaN")
    if "q0" not in found:
        notes.append("no q0 parameters: the plant starts where the FMU starts it")
    if not capabilities.get("canGetAndSetFMUstate"):
        notes.append("canGetAndSetFMUstate is false: states cannot be saved and replayed")
    experiment = description.defaultExperiment
    step = getattr(experiment, "stepSize", None) if experiment is not None else None
    if step is not None and float(step) > ts * (1 + 1e-9):
        notes.append(
            f"its default step is {float(step):g} s, coarser than the {ts:g} s communication "
            "step: its outputs may change only every few steps"
        )
    return notes


def check_fmu(
    path: str | Path,
    *,
    mapping: VariableMap | None = None,
    ts: float = COARSE_STEP,
    load: bool = True,
) -> FMUCheck:
    """Check an FMU against the plant interface (module docstring).

    Parameters
    ----------
    path : path
        The FMU file.
    mapping : VariableMap, optional
        Our names → its names (see :func:`fmus.variables.read_variable_map`).
    ts : float
        The communication step it will be driven at (s).
    load : bool
        When the model description has no problem, also load its binary, instantiate it and
        take one step, in a child process (:func:`fmus.probe.probe_fmu`), so that a binary
        that fails or crashes is reported, not suffered.

    Returns
    -------
    FMUCheck
        What the FMU provides and lacks; :attr:`FMUCheck.usable` tells whether it can be the
        plant.

    Raises
    ------
    FMUFileError
        When the file is not an FMU the master can load at all (not a zip, not FMI 2/3, not
        co-simulation, no binary for this platform, a binary that is not a shared library
        of this platform).
    """
    path = Path(path)
    description = read_checked_description(path)
    mapping = mapping or VariableMap()
    n, found, missing, problems = interface_problems(description, mapping)
    elastic = all(block in found for block in ELASTIC_BLOCKS)
    if load and not problems:
        problems += [problem for problem in (probe_fmu(path, mapping=mapping),) if problem]
    provided = tuple(
        (v.ours, v.theirs, v.value_reference, v.unit or "")
        for variables in found.values()
        for v in variables
    )
    capabilities = _capabilities(description)
    optional = {"theta", "thetad", "thetadd"} if not elastic else set()
    return FMUCheck(
        path=path,
        fmi_version=str(description.fmiVersion),
        model_name=str(description.modelName),
        n_axes=n,
        elastic=elastic,
        provided=provided,
        missing=tuple(name for name in missing if name.split("[")[0] not in optional),
        problems=tuple(problems),
        notes=tuple(_notes(description, found, capabilities, ts)),
        capabilities=capabilities,
    )
