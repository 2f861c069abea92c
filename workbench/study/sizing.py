"""What a study will need, estimated before it starts, and the refusal of what cannot fit.

The study keeps every co-simulated record and every detector's analysis in memory, and its time
grows with the samples of each run and with the Monte Carlo draws. The constants below were
measured on the default study (tx40, 10 s at 1 kHz, 72 co-simulations and analyses as
:func:`study_footprint` counts them) on a 2-core machine: about 29 kB of resident memory per
sample over a 0.3 GB baseline and about 1 ms of computation per sample, which is 8.4 float64
values and 2.3 µs per axis, sample and run. They are rounded up (to 12 values and 4 µs), so an
estimate errs on the large side.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

from filters.errors import ConfigError
from workbench.study.config import StudyConfig

VALUES_PER_AXIS_SAMPLE_RUN = 12
"""float64 values kept per axis, sample and run (co-simulation or analysis)."""

SECONDS_PER_AXIS_SAMPLE_RUN = 4e-6
"""Computation per axis, sample and run (co-simulation or analysis), s."""

SECONDS_PER_DRAW_FLOP = 2e-9
"""Monte Carlo: s per multiply-add of φ δχ, counted as n axes × n_b parameters per sample and
draw: about 3 times the products' work since each axis takes only the columns it depends on
(:func:`workbench.detection.coverage.axis_rows`), so the estimate errs on the long side."""

BASELINE_BYTES = 400e6
"""Resident memory of the workbench before the study's arrays (libraries, compiled model)."""

LONGEST_STUDY_SECONDS = 24 * 3600.0
"""A study estimated to take longer is refused: split it (a campaign, a shorter duration)."""


@dataclass(frozen=True)
class StudyFootprint:
    """The memory and time a study is estimated to need.

    Parameters
    ----------
    samples : int
        Samples of each co-simulation (``duration / ts``).
    runs : int
        Co-simulations and detector analyses the study keeps.
    memory_bytes : float
        Resident memory, bytes.
    simulation_seconds : float
        Co-simulation and analyses, s.
    monte_carlo_seconds : float
        The coverage draws, s.
    """

    samples: int
    runs: int
    memory_bytes: float
    simulation_seconds: float
    monte_carlo_seconds: float

    @property
    def seconds(self) -> float:
        """The whole estimated time, s."""
        return self.simulation_seconds + self.monte_carlo_seconds


def study_footprint(config: StudyConfig, *, n: int, n_b: int) -> StudyFootprint:
    """Estimate the memory and time of a study before it starts.

    Parameters
    ----------
    config : StudyConfig
        The study.
    n : int
        Axes of the robot.
    n_b : int
        Base parameters of its model.

    Returns
    -------
    StudyFootprint
    """
    samples = int(config.duration / config.ts) + 1
    sweeps = len(config.observer_kappas) + len(config.observer_speeds)
    comparison = 1 + sweeps if config.observer_gains else 1
    simulations = len(config.trajectories) + 2 * comparison
    direct = (
        len(config.trajectories)
        * len(config.uncertainties)
        * len(config.differentiations)
        * len(config.residual_formulations())
    )
    observed = len(config.trajectories) * len(config.uncertainties) * len(config.observer_gains)
    runs = simulations + direct + observed + 2 * comparison * (1 + len(config.observer_gains))
    axis_samples = float(n) * samples * runs
    draws = float(config.monte_carlo_draws) * samples * n * n_b * (direct + comparison)
    return StudyFootprint(
        samples=samples,
        runs=runs,
        memory_bytes=BASELINE_BYTES + 8.0 * VALUES_PER_AXIS_SAMPLE_RUN * axis_samples,
        simulation_seconds=SECONDS_PER_AXIS_SAMPLE_RUN * axis_samples,
        monte_carlo_seconds=SECONDS_PER_DRAW_FLOP * draws,
    )


def available_memory_bytes() -> float:
    """Memory this machine can still give, bytes (``MemAvailable`` of Linux, else physical).

    Returns
    -------
    float
        Bytes; infinite where the system does not tell.
    """
    try:
        with open("/proc/meminfo", encoding="ascii") as stream:
            for line in stream:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024.0
    except OSError:
        pass
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return math.inf


def check_study_size(
    config: StudyConfig, *, n: int, n_b: int, available: float | None = None
) -> StudyFootprint:
    """Refuse a study that cannot fit in memory or would run for more than a day.

    Parameters
    ----------
    config : StudyConfig
        The study.
    n : int
        Axes of the robot.
    n_b : int
        Base parameters of its model.
    available : float, optional
        Memory available, bytes; default :func:`available_memory_bytes`.

    Returns
    -------
    StudyFootprint
        The estimate, for a study that fits.

    Raises
    ------
    ConfigError
        Naming the keys that drive the estimate, the estimate and the limit.
    """
    footprint = study_footprint(config, n=n, n_b=n_b)
    limit = available_memory_bytes() if available is None else available
    where = f"{config.source}: study.duration / study.ts"
    if footprint.memory_bytes > 0.8 * limit:
        raise ConfigError(
            f"{where} = {config.duration:g} s / {config.ts:g} s = {footprint.samples:,} samples "
            f"per run × {footprint.runs} runs need about {footprint.memory_bytes / 1e9:,.1f} GB; "
            f"{limit / 1e9:,.1f} GB are available: shorten the duration, raise ts or run fewer "
            "configurations"
        )
    if footprint.seconds > LONGEST_STUDY_SECONDS:
        if footprint.monte_carlo_seconds > footprint.simulation_seconds:
            where = f"{config.source}: study.monte_carlo_draws = {config.monte_carlo_draws:,}"
        else:
            where += f" = {footprint.samples:,} samples per run"
        raise ConfigError(
            f"{where}: the study would take about {footprint.seconds / 3600:,.0f} h "
            f"(more than {LONGEST_STUDY_SECONDS / 3600:g} h): reduce it or split it into a "
            "campaign"
        )
    return footprint
