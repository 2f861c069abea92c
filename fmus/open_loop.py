"""fmpy's own master as a peer of :class:`fmus.driver.FMUDriver`: one open-loop run of an FMU.

``workbench bench cosim`` times it against the driver's closed loop; it lives here because fmpy
is imported only inside :mod:`fmus` (design.md, layers).
"""

from __future__ import annotations

from pathlib import Path

import fmpy
import numpy as np


def simulate_open_loop(
    path: str | Path,
    *,
    stop_time: float,
    ts: float,
    output_interval: float,
    start_values: dict[str, float] | None = None,
) -> np.ndarray:
    """Simulate an FMU open loop with :func:`fmpy.simulate_fmu`, from its start values.

    The inputs keep their start values (the FMU's, or ``start_values``); fmpy validates
    the FMU, instantiates, initializes and steps it, recording every output. Like every fmpy
    load, it changes the process's working directory while it runs (not thread-safe).

    Parameters
    ----------
    path : str or pathlib.Path
        The FMU file.
    stop_time : float
        End of the simulation (s); it starts at the FMU's default start time (0 when none).
    ts : float
        Communication step (s), fmpy's ``step_size``.
    output_interval : float
        Interval between recorded samples (s).
    start_values : dict of str to float, optional
        Start values by variable name (inputs are then held at them); none by default.

    Returns
    -------
    numpy.ndarray
        fmpy's structured array: a ``time`` field and one field per output variable.
    """
    return fmpy.simulate_fmu(
        str(path),
        stop_time=stop_time,
        step_size=ts,
        output_interval=output_interval,
        start_values=dict(start_values or {}),
    )


__all__ = ["simulate_open_loop"]
