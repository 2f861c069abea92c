"""A report's figures drawn with a worker process (:mod:`reports.rendering`): the same files in
the same order as drawn in one process, each reported once, a worker's error raised here, no
worker left behind."""

from __future__ import annotations

import functools
import multiprocessing
import os

import numpy as np
import pytest

from reports.rendering import POOLED_FIGURES, FigureJob, drawn_figures
from reports.series import time_series_figure

TIMEPTS = np.linspace(0.0, 1.0, 200)


def jobs(count: int) -> list[FigureJob]:
    """``count`` small time-series figures, each with other values; every third with an SVG."""
    draw = functools.partial(time_series_figure, ylabel="x (rad)")
    return [
        FigureJob(f"f{j}", draw, (TIMEPTS, {f"x{j}": np.sin((j + 1) * TIMEPTS)}), svg=j % 3 == 0)
        for j in range(count)
    ]


def test_a_worker_draws_the_same_files_in_the_same_order():
    """Reference: the same jobs drawn one after another in this process. Byte for byte, the
    same PNGs and SVGs in the jobs' order, and ``done`` called once per job with its files."""
    figures = jobs(POOLED_FIGURES + 1)
    alone = drawn_figures(figures, workers=1)
    reported = {}
    beside = drawn_figures(
        figures, workers=2, done=lambda index, files: reported.setdefault(index, files)
    )
    assert beside == alone
    assert reported == dict(enumerate(alone)), "each job reported once, with its files"
    assert [svg is not None for _, svg in beside] == [job.svg for job in figures]
    assert multiprocessing.active_children() == [], "a worker was left running"


def test_the_worker_takes_its_share_and_a_short_list_stays_here():
    """Each figure's title names the process that drew it. With a worker, some figures come
    from another process; below :data:`POOLED_FIGURES`, none does."""
    pooled = drawn_figures(
        [FigureJob(f"p{j}", _titled_by_its_process, (j,), svg=False) for j in range(12)],
        workers=2,
    )
    here = _titled_by_its_process(0)
    assert any(png != _png(here) for png, _ in pooled), "the worker drew none of them"
    short = drawn_figures(
        [FigureJob(f"s{j}", _titled_by_its_process, (0,), svg=False) for j in range(3)],
        workers=2,
    )
    assert all(png == _png(here) for png, _ in short)


def test_a_workers_error_is_raised_here_and_the_workers_stop():
    """A figure that cannot be drawn (a series of the wrong length, drawn by the worker: jobs
    are taken from the back) raises its DimensionError here; no worker is left."""
    from filters.errors import DimensionError

    draw = functools.partial(time_series_figure, ylabel="x")
    bad = FigureJob("bad", draw, (TIMEPTS, {"x": [0.0]}))
    with pytest.raises(DimensionError, match="one value per time point"):
        drawn_figures([*jobs(POOLED_FIGURES), bad], workers=2)
    assert multiprocessing.active_children() == []


def _titled_by_its_process(index: int):
    """A figure titled with the drawing process's id (module level: a worker imports it)."""
    return time_series_figure(TIMEPTS, {"x": TIMEPTS * 0}, ylabel="x", title=f"pid {os.getpid()}")


def _png(figure) -> bytes:
    from reports.canvas import figure_bytes

    return figure_bytes(figure)
