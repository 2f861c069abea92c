"""The study report's time figures (:mod:`reports.study_figures`) and its head-to-head figure
(:mod:`reports.comparison_figure`), on synthetic signals whose answers are known by
construction."""

from __future__ import annotations

import itertools
import pickle

import numpy as np
import pandas as pd
import pytest

from reports.comparison_figure import comparison_figure
from reports.study_figures import (
    HEADROOM,
    PLOT_POINTS,
    CollisionSeries,
    EnvelopeSeries,
    collision_run_figure,
    collision_zoom_figure,
    error_traces,
    error_traces_figure,
    minmax_decimate,
)
from reports.study_report import _figure_jobs

TS = 1e-3


def test_minmax_decimation_keeps_every_spike():
    """Reference: the construction — single-sample spikes of ±5 on noise of ±0.1 among 20 000
    samples survive the reduction to 1500 buckets exactly (their values, at their times)."""
    rng = np.random.default_rng(3)
    timepts = np.arange(20_000) * TS
    values = rng.uniform(-0.1, 0.1, timepts.size)
    spikes = [1234, 9876, 15_001]
    values[spikes] = [5.0, -5.0, 4.5]
    t, kept = minmax_decimate(timepts, values)
    assert len(kept) <= 3000 and np.all(np.diff(t) > 0)
    for index in spikes:
        assert timepts[index] in t and values[index] in kept
    values[spikes[0] + 1] = np.nan  # a gap beside a spike: both are kept
    t, kept = minmax_decimate(timepts, values)
    gap = np.flatnonzero(t == timepts[spikes[0] + 1])
    assert values[spikes[0]] in kept and gap.size == 1 and np.isnan(kept[gap[0]])


def _first_min_and_max_per_bucket(timepts, values, buckets):
    """The reference: in each bucket, the first sample of its minimum and of its maximum among
    the samples that are not NaN, and its first NaN (one sample where they coincide; a bucket
    of NaN alone keeps its first sample), in time order."""
    edges = [*np.linspace(0, len(values), buckets + 1).astype(int)[:-1], len(values)]
    index = []
    for start, stop in itertools.pairwise(edges):
        chunk = values[start:stop]
        nan = np.flatnonzero(np.isnan(chunk))
        first = {start + int(nan[0])} if nan.size else set()
        if nan.size < chunk.size:
            low, high = np.nanmin(chunk), np.nanmax(chunk)
            first |= {start + int(np.argmax(chunk == low)), start + int(np.argmax(chunk == high))}
        index += sorted(first)
    return timepts[index], values[index]


@pytest.mark.parametrize(
    "signal", ["noise", "ties", "flat", "steps", "with NaN", "NaN beside spikes", "NaN runs"]
)
def test_minmax_decimation_picks_the_first_minimum_and_maximum_of_each_bucket(signal):
    """Against a loop over the buckets written here: the same samples, exactly."""
    rng = np.random.default_rng(5)
    timepts = np.arange(12_345) * TS
    values = {
        "noise": rng.normal(size=timepts.size),
        "ties": np.round(rng.normal(size=timepts.size)),
        "flat": np.ones(timepts.size),
        "steps": np.repeat(rng.normal(size=timepts.size // 7 + 1), 7)[: timepts.size],
        "with NaN": np.where(rng.random(timepts.size) < 1e-3, np.nan, 1.0),
        "NaN beside spikes": np.where(
            rng.random(timepts.size) < 2e-3, np.nan, rng.normal(size=timepts.size)
        ),
        "NaN runs": np.where(
            (timepts // (40 * TS)) % 5 == 0, np.nan, rng.normal(size=timepts.size)
        ),
    }[signal]
    t, kept = minmax_decimate(timepts, values, buckets=1500)
    t_ref, kept_ref = _first_min_and_max_per_bucket(timepts, values, 1500)
    np.testing.assert_array_equal(t, t_ref)
    np.testing.assert_array_equal(kept, kept_ref)


def _collision_series(n: int = 2) -> CollisionSeries:
    """|r| of 0.1 N·m with a 30 N·m spike outside the range and, on axis 1, 1.2 N·m during
    its collision against a 1 N·m threshold: 100 samples beyond it, by construction."""
    timepts = np.arange(4000) * TS
    residual = np.full((timepts.size, n), 0.1)
    threshold = np.full((timepts.size, n), 1.0)
    collisions = [(j + 1, 1.0 + j, 1.3 + j) for j in range(n)]
    residual[(timepts >= 1.0) & (timepts < 1.1), 0] = 1.2
    residual[1050, 0] = 30.0  # a spike inside the window: clipped and marked
    return CollisionSeries(
        label="T1-collision_U1_D1",
        timepts=timepts,
        residual=residual,
        threshold=threshold,
        static_threshold=np.array([12.0, 0.9, *[2.0] * (n - 2)]),
        collisions=collisions,
        amplitudes=np.full(n, 0.8),
    )


def test_fig5_zooms_each_axis_on_its_collision_with_one_legend():
    series = _collision_series()
    figure = collision_zoom_figure(series)
    first, second = figure.axes[:2]
    # ± half the collision (0.15 s) around [1.0, 1.3] s, to the millisecond
    np.testing.assert_allclose(first.get_xlim(), (0.85, 1.45), atol=1e-9)
    np.testing.assert_allclose(second.get_xlim(), (1.85, 2.45), atol=1e-9)
    bottom, top = first.get_ylim()
    # the range holds the threshold (1), the amplitude (0.8) and |r| during the collision
    # (1.2 on the 95th percentile): HEADROOM × 1.2, not the 30 N·m spike
    assert bottom == 0.0
    np.testing.assert_allclose(top, HEADROOM * 1.2, rtol=1e-12)
    lines = {line.get_label(): line for line in first.get_lines()}
    crossed = lines["|r| beyond the threshold"].get_xdata()
    assert len(crossed) == 100  # samples 1000–1099, |r| = 1.2 (and 30) > 1
    clipped = lines["clipped above the range"]
    np.testing.assert_allclose(clipped.get_xdata(), [1.05], atol=1e-12)
    np.testing.assert_allclose(clipped.get_ydata(), [top])
    assert "not crossed" in second.get_title() and "100 samples beyond" in first.get_title()
    assert len(figure.legends) == 1 and all(ax.get_legend() is None for ax in figure.axes)
    # axis 1's static threshold (12 N·m) is above the range: written in the title, not drawn
    assert "static threshold 12 N·m, above" in first.get_title()
    assert "static threshold" not in {line.get_label() for line in first.get_lines()}
    assert "static threshold" in {line.get_label() for line in second.get_lines()}


def test_fig5_of_seven_axes_has_seven_panels():
    figure = collision_zoom_figure(_collision_series(n=3))
    assert len([ax for ax in figure.axes if ax.get_visible()]) == 3
    series = _collision_series(n=2)
    seven = CollisionSeries(
        label="panda",
        timepts=series.timepts,
        residual=np.tile(series.residual[:, :1], (1, 7)),
        threshold=np.ones((series.timepts.size, 7)),
        static_threshold=np.full(7, 2.0),
        collisions=[(j + 1, 0.2 + 0.5 * j, 0.5 + 0.5 * j) for j in range(7)],
        amplitudes=np.full(7, 1.0),
    )
    figure = collision_zoom_figure(seven)
    visible = [ax for ax in figure.axes if ax.get_visible()]
    assert [ax.get_title().split(":")[0] for ax in visible] == [f"axis {j}" for j in range(1, 8)]
    whole = collision_run_figure(seven)
    assert len(whole.axes) == 7 and len(whole.legends) == 1


def test_error_figures_draw_the_coulomb_envelope_and_the_total_threshold():
    """Reference: the construction — a ±0.5 band, a Coulomb envelope of 4 N·m and a 6 N·m
    spike; the y-range follows the error, and the Coulomb band and threshold are drawn."""
    timepts = np.arange(2000) * TS
    error = np.zeros((timepts.size, 1))
    error[700, 0] = 6.0
    ones = np.ones((timepts.size, 1))
    series = EnvelopeSeries(
        label="T1_U1_D1",
        error_symbol="δτ",
        timepts=timepts,
        parametric_error=error,
        parametric_envelope=0.5 * ones,
        differentiation_error=error,
        differentiation_envelope=0.5 * ones,
        coulomb_envelope=4.0 * ones,
        threshold=5.0 * ones,
    )
    figure = error_traces_figure(error_traces(series, "d"))
    (ax,) = figure.axes
    labels = [c.get_label() for c in ax.collections] + [line.get_label() for line in ax.lines]
    assert "+ Coulomb envelope" in labels and "total threshold" in labels
    np.testing.assert_allclose(ax.get_ylim(), (-HEADROOM * 6.0, HEADROOM * 6.0))
    assert len(figure.legends) == 1
    error[300:320, 0] = np.nan  # a gap in the error: the range still follows the 6 N·m spike
    figure = error_traces_figure(error_traces(series, "d"))
    np.testing.assert_allclose(figure.axes[0].get_ylim(), (-HEADROOM * 6.0, HEADROOM * 6.0))


def test_error_traces_of_a_long_run_are_small_and_keep_its_extremes():
    """Reference: the construction — ten minutes at 1 kHz on two axes (spikes of 9 and −7 N·m
    on axis 2). A figure worker is sent at most 2 × PLOT_POINTS points per curve, under a
    megabyte instead of the run's 62 MB, and each curve keeps its extremes, at their times."""
    timepts = np.arange(600_000) * TS
    error = np.zeros((timepts.size, 2))
    error[[100_000, 450_000], 1] = [9.0, -7.0]
    ramp = np.linspace(0.1, 0.6, timepts.size)[:, None] * np.ones((1, 2))
    series = EnvelopeSeries("T1_U1_D1", "δτ", timepts, error, ramp, error, ramp, ramp, 3 * ramp)
    traces = error_traces(series, "p")
    assert len(traces.axes) == 2 and traces.symbol == "δτ^p"
    for curves in traces.axes:
        assert all(len(t) == len(v) <= 2 * PLOT_POINTS for t, v in curves)
    t, values = traces.axes[1][0]
    assert values.max() == 9.0 and t[values.argmax()] == timepts[100_000]
    assert values.min() == -7.0 and t[values.argmin()] == timepts[450_000]
    assert traces.axes[0][3][1].max() == 3 * ramp.max(), "the threshold's largest value"
    assert len(pickle.dumps(traces)) < 1_000_000 < series.timepts.nbytes


def test_a_reports_error_figure_jobs_carry_the_decimated_curves():
    """What :func:`reports.study_report.build_study_report` hands a figure worker for a long
    run (ten minutes on six axes: the series pickles to 34 MB): the decimated curves, under
    1.5 MB a job (2 × PLOT_POINTS points per curve), drawn by :func:`error_traces_figure`."""
    timepts = np.arange(600_000) * TS
    rng = np.random.default_rng(7)
    noise = rng.normal(size=(timepts.size, 6))
    series = EnvelopeSeries("T1_U1_D1", "δτ", timepts, *(noise for _ in range(6)))
    jobs = [job for job in _figure_jobs([], 1.0, [series], None, None) if job.name != "bode"]
    assert [job.name for job in jobs] == ["errors_T1_U1_D1_p", "errors_T1_U1_D1_d"]
    for job in jobs:
        assert job.draw is error_traces_figure
        assert len(pickle.dumps(job.args)) < 1_500_000


def test_comparison_figure_marks_the_amplitude_and_the_missed_collisions():
    rows = []
    for detector, delay in (("direct-D1", 0.004), ("observer-K10", np.nan)):
        for axis in (1, 2):
            rows.append(
                {
                    "detector": detector, "axis": axis, "amplitude": 1.0, "sweep": "none",
                    "threshold_median": 0.5 * axis, "min_detectable": 0.6 * axis,
                    "delay_s": delay, "false_alarms_free": 0, "false_alarms": axis - 1,
                }
            )  # fmt: skip
    figure = comparison_figure(pd.DataFrame(rows))
    threshold, minimum, delay, _ = figure.axes
    assert sum(t.get_text() == "not detected" for t in delay.texts) == 2  # K10 on both axes
    for ax in (threshold, minimum):
        marks = [c for c in ax.collections if c.get_label() == "collision amplitude"]
        assert marks and np.allclose(marks[0].get_segments()[0][:, 1], 1.0)
    figure.canvas.draw()
    labels = [t.get_text() for t in minimum.get_yticklabels() if t.get_text()]
    assert labels and all("10^" not in text and "$" not in text for text in labels), labels
