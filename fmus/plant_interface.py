"""How an FMU provides the plant: the axes, our blocks and their value references in our order.

:func:`plant_interface` resolves our variables (:mod:`fmus.variables`) in a model description of
FMI 2.0 or 3.0 and refuses, with a message naming what is missing, FMUs that cannot be the plant.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fmus.errors import FMUFileError
from fmus.variables import VariableMap, block_references, interface_problems

logger = logging.getLogger(__name__)

OUTPUT_ORDER = ("q", "qd", "qdd", "theta", "thetad", "thetadd")


@dataclass(frozen=True)
class PlantInterface:
    """How an FMU provides the plant: axes, blocks and value references in our order.

    Parameters
    ----------
    n : int
        Number of axes.
    outputs : tuple of str
        Our output blocks it provides, in :data:`OUTPUT_ORDER`.
    has_tau_ext : bool
        Whether it has ``tau_ext`` inputs.
    input_refs, output_refs : numpy.ndarray
        Value references (uint32) of our inputs and outputs, block by block: n per block of
        scalars, one per block held by an FMI 3.0 array variable; either way each block has n
        values.
    """

    n: int
    outputs: tuple[str, ...]
    has_tau_ext: bool
    input_refs: np.ndarray
    output_refs: np.ndarray


def plant_interface(description, mapping: VariableMap, *, path: Path) -> PlantInterface:
    """Resolve our variables in ``description``; raise :class:`FMUFileError` if unusable.

    Parameters
    ----------
    description : fmpy.model_description.ModelDescription
        The FMU's model description (FMI 2.0 or 3.0).
    mapping : VariableMap
        Our names → the FMU's names.
    path : pathlib.Path
        The FMU file, for messages.

    Returns
    -------
    PlantInterface
        Its axes, blocks and value references.

    Raises
    ------
    FMUFileError
        When it has no ``q[1]`` output, lacks a required block, has a variable of the wrong
        causality, type or unit, a map entry naming a variable it lacks, two of our variables
        on one value reference, maps a block to part of an array, or has only one of
        ``theta`` and ``thetad`` (:func:`fmus.variables.interface_problems`).
    """
    n, found, missing, problems = interface_problems(description, mapping)
    if problems:
        raise FMUFileError(f"FMU {path}: cannot be used as a plant: {'; '.join(problems)}")
    outputs = tuple(block for block in OUTPUT_ORDER if block in found)
    inputs = ("tau_m", "tau_ext") if "tau_ext" in found else ("tau_m",)

    def refs(blocks):
        return np.array([r for b in blocks for r in block_references(found[b])], dtype=np.uint32)

    logger.debug("FMU %s: %d axes, missing %s", path, n, missing)
    return PlantInterface(n, outputs, "tau_ext" in found, refs(inputs), refs(outputs))
