"""``workbench bench scale``: each run in its own process, the slopes computed from the runs.

Reference: the slopes recomputed in the test from the runs' own figures (exact); the peak RSS of
a child is at least the signals it recorded. Speed and memory are not asserted (the benchmark
says met or not met against its own target).
"""

from __future__ import annotations

import os

import pytest

from workbench.bench.scale import RSS_TARGET_MB_PER_S, benchmark_scale, format_scale_benchmark


@pytest.mark.slow
def test_scale_benchmark_measures_each_duration_in_a_child(compiled_cache):
    result = benchmark_scale(durations=(10.0, 12.0))
    runs = result["runs"]
    assert [run["duration_s"] for run in runs] == [10.0, 12.0]
    for run in runs:
        assert run["wall_s"] > 0
        assert run["peak_rss_mb"] > run["signals_mb"] > 0
    shortest, longest = runs
    assert result["rss_mb_per_data_second"] == pytest.approx(
        (longest["peak_rss_mb"] - shortest["peak_rss_mb"]) / 2.0, rel=1e-12
    )
    beyond = result["rss_mb_per_data_second"] - result["signals_mb_per_data_second"]
    assert result["rss_beyond_signals_mb_per_data_second"] == pytest.approx(beyond, rel=1e-12)
    assert result["met"]["rss"] == (beyond <= RSS_TARGET_MB_PER_S)
    assert "per second of data" in format_scale_benchmark(result)
    pids = {run["pid"] for run in runs}
    assert len(pids) == 2 and os.getpid() not in pids
