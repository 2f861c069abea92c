"""A report's figures drawn with a worker process (:mod:`reports.rendering`): the same files in
the same order as drawn in one process, each reported once, a worker's error raised here, no
worker left behind."""

from __future__ import annotations

import functools
import multiprocessing
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from reports.rendering import POOLED_FIGURES, FigureJob, drawn_figures
from reports.series import time_series_figure

TIMEPTS = np.linspace(0.0, 1.0, 200)
REPOSITORY = Path(__file__).resolve().parents[1]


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


@pytest.mark.slow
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


@pytest.mark.slow
def test_a_workers_error_is_raised_here_and_the_workers_stop():
    """A figure that cannot be drawn (a series of the wrong length, drawn by the worker: jobs
    are taken from the back) raises its DimensionError here; no worker is left."""
    from filters.errors import DimensionError

    draw = functools.partial(time_series_figure, ylabel="x")
    bad = FigureJob("bad", draw, (TIMEPTS, {"x": [0.0]}))
    with pytest.raises(DimensionError, match="one value per time point"):
        drawn_figures([*jobs(POOLED_FIGURES), bad], workers=2)
    assert multiprocessing.active_children() == []


@pytest.mark.slow
def test_a_worker_that_dies_fails_the_drawing_with_the_figures_name():
    """A worker killed while it draws (``os._exit`` in the worker: the kill of an
    out-of-memory killer) gives an OutputError naming the figures in its hands, not a hang or
    a bare BrokenProcessPool."""
    from filters.errors import OutputError

    dying = FigureJob("dying", _dies_in_a_worker, ())
    with pytest.raises(OutputError, match=r"worker process died with the figures .*'dying'"):
        drawn_figures([*jobs(POOLED_FIGURES), dying], workers=2)
    assert multiprocessing.active_children() == []


@pytest.mark.slow
def test_a_worker_ends_when_its_parent_is_killed(tmp_path):
    """A parent killed with SIGKILL while its worker draws a figure of a minute: the worker
    ends within seconds (it watches its parent), where it would have gone on drawing."""
    script = tmp_path / "parent.py"
    script.write_text(  # a script that draws with workers keeps its work under the guard
        "from tests.test_reports_rendering import jobs, slow_job\n"
        "from reports.rendering import drawn_figures\n"
        "if __name__ == '__main__':\n"
        "    drawn_figures([*jobs(8), slow_job()], workers=2)\n"
    )
    environment = dict(os.environ, PYTHONPATH=str(REPOSITORY))
    parent = subprocess.Popen([sys.executable, str(script)], env=environment, cwd=tmp_path)
    try:
        deadline = time.monotonic() + 60.0
        while not (tmp_path / "slow-started").exists() and time.monotonic() < deadline:
            assert parent.poll() is None, "the parent ended first"
            time.sleep(0.1)
        worker = int((tmp_path / "slow-started").read_text())
        parent.kill()
        parent.wait()
        deadline = time.monotonic() + 10.0
        while _alive(worker) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not _alive(worker), "the worker outlived its killed parent"
    finally:
        parent.kill()
        parent.wait()


def slow_job() -> FigureJob:
    """A job that marks its start in the working folder with its process id, then takes a
    minute."""
    return FigureJob("slow", _slow, (str(Path.cwd() / "slow-started"),))


def _slow(marker: str):
    Path(marker).write_text(str(os.getpid()))
    time.sleep(60.0)
    return _titled_by_its_process(0)


def _alive(pid: int) -> bool:
    """``pid`` runs (a zombie does not)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _dies_in_a_worker():
    """End the process at once when it is a worker; draw when it is not."""
    if multiprocessing.parent_process() is not None:
        os._exit(3)
    return _titled_by_its_process(0)


def _titled_by_its_process(index: int):
    """A figure titled with the drawing process's id (module level: a worker imports it)."""
    return time_series_figure(TIMEPTS, {"x": TIMEPTS * 0}, ylabel="x", title=f"pid {os.getpid()}")


def _png(figure) -> bytes:
    from reports.canvas import figure_bytes

    return figure_bytes(figure)
