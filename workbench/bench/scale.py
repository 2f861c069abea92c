"""``workbench bench scale``: time and peak memory of the study against the length of its data.

Each run is a study of one trajectory, uncertainty and filter and one observer (T1, U1, D1,
K_O = 30; no κ or speed sweep; the default collision scenario and Monte Carlo draws) on the
default robot, of 10 s, 60 s and 300 s of co-simulated data, each in its own process so that its
peak resident memory (``ru_maxrss``) is its own. Reported per run: the wall time and the peak
RSS; over the runs, the slopes between the longest and the shortest, per second of data: time,
RSS, and the recorded signals' own size (the closed-loop records, which a study keeps). Goal:
the RSS slope at most 1 MB per second of data beyond the signals.
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import time

DURATIONS = (10.0, 60.0, 300.0)
"""Seconds of data of the runs."""

RSS_TARGET_MB_PER_S = 1.0
"""Goal for the RSS slope beyond the signals' own, MB per second of data."""


def study_config(duration: float):
    """The study of one run (module docstring).

    Parameters
    ----------
    duration : float
        Seconds of co-simulated data.

    Returns
    -------
    workbench.study.StudyConfig
        T1, U1, D1 and one observer, no sweep.
    """
    from workbench.study import StudyConfig

    return StudyConfig(
        duration=duration,
        trajectories=("T1",),
        uncertainties=("U1",),
        differentiations=("D1",),
        observer_gains=(30.0,),
        observer_kappas=(),
        observer_speeds=(),
    )


def measure_run(duration: float) -> dict:
    """Run one study in this process and measure it.

    Parameters
    ----------
    duration : float
        Seconds of co-simulated data.

    Returns
    -------
    dict
        ``{duration_s, wall_s, peak_rss_mb, signals_mb, pid}``.
    """
    from workbench.study import run_study

    config = study_config(duration)
    start = time.perf_counter()
    result = run_study(config)
    wall = time.perf_counter() - start
    signals = sum(
        value.nbytes
        for record in result.records.values()
        for value in vars(record).values()
        if hasattr(value, "nbytes")
    )
    return {
        "duration_s": duration,
        "wall_s": wall,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "signals_mb": signals / 2**20,
        "pid": os.getpid(),
    }


def benchmark_scale(*, durations: tuple[float, ...] = DURATIONS) -> dict:
    """Measure each duration in a child process and fit the slopes.

    Parameters
    ----------
    durations : tuple of float
        Seconds of data, at least two.

    Returns
    -------
    dict
        ``runs`` (a list of ``{duration_s, wall_s, peak_rss_mb, signals_mb, pid}``),
        ``seconds_per_data_second``, ``rss_mb_per_data_second``,
        ``signals_mb_per_data_second``, ``rss_beyond_signals_mb_per_data_second``, the target
        and ``met``.
    """
    runs = []
    for duration in durations:
        child = subprocess.run(
            [sys.executable, "-m", "workbench.bench.scale", repr(float(duration))],
            capture_output=True,
            text=True,
            check=True,
        )
        runs.append(json.loads(child.stdout.strip().splitlines()[-1]))
    shortest, longest = min(runs, key=_length), max(runs, key=_length)
    span = longest["duration_s"] - shortest["duration_s"]

    def slope(key: str) -> float:
        return (longest[key] - shortest[key]) / span

    beyond = slope("peak_rss_mb") - slope("signals_mb")
    return {
        "robot": "tx40",
        "runs": runs,
        "seconds_per_data_second": slope("wall_s"),
        "rss_mb_per_data_second": slope("peak_rss_mb"),
        "signals_mb_per_data_second": slope("signals_mb"),
        "rss_beyond_signals_mb_per_data_second": beyond,
        "rss_target_mb_per_data_second": RSS_TARGET_MB_PER_S,
        "met": {"rss": beyond <= RSS_TARGET_MB_PER_S},
    }


def _length(run: dict) -> float:
    return run["duration_s"]


def format_scale_benchmark(result: dict) -> str:
    """Plain-text lines of :func:`benchmark_scale`'s result.

    Parameters
    ----------
    result : dict
        What :func:`benchmark_scale` returns.

    Returns
    -------
    str
        One line per run, then the slopes and the verdict.
    """
    lines = [
        f"{run['duration_s']:>6.0f} s of data: {run['wall_s']:7.1f} s, peak RSS "
        f"{run['peak_rss_mb']:7.0f} MB (signals {run['signals_mb']:.0f} MB)"
        for run in result["runs"]
    ]
    lines.append(
        f"per second of data: {result['seconds_per_data_second']:.3f} s, "
        f"{result['rss_mb_per_data_second']:.2f} MB of RSS of which the signals "
        f"{result['signals_mb_per_data_second']:.2f} MB; beyond the signals "
        f"{result['rss_beyond_signals_mb_per_data_second']:.2f} MB/s (target ≤ "
        f"{result['rss_target_mb_per_data_second']:g} MB/s: "
        f"{'met' if result['met']['rss'] else 'not met'})"
    )
    return "\n".join(lines)


if __name__ == "__main__":  # one run, in its own process (benchmark_scale)
    print(json.dumps(measure_run(float(sys.argv[1]))))
