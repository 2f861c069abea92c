"""Progress on the command line (library code only calls ``progress(stage, done, total)``).

On a terminal, a live line drawn by `rich <https://github.com/Textualize/rich>`_: a spinner,
the stage, a bar, done/total and the elapsed time. rich redraws it from its own thread ten
times a second, so a stage that calls back seldom (a co-simulation, the report's figures) still
shows a turning spinner and a running clock: no stage looks hung. On a stream that is not a
terminal (a log file, CI), one plain line per stage with the elapsed time, no control codes.
With ``quiet``, nothing. rich is imported only when a live line is drawn, so ``workbench
--help`` does not pay for it.
"""

from __future__ import annotations

import sys
import time
from contextlib import contextmanager
from typing import TextIO

REFRESH_PER_SECOND = 10
"""Redraws of the live line per second (its spinner and clock move between callbacks)."""


class ProgressBar:
    """Show ``progress(stage, done, total)`` callbacks on a stream.

    Live on a terminal, one line per stage elsewhere, nothing when ``quiet``.

    Call it as ``bar(stage, done, total)``; :meth:`close` (or leaving a ``with`` block) ends
    the live line.

    Parameters
    ----------
    quiet : bool
        Show nothing.
    stream : file, optional
        Default ``sys.stderr``.
    """

    def __init__(self, *, quiet: bool = False, stream: TextIO | None = None):
        self.quiet = quiet
        self.stream = stream or sys.stderr
        self.started = time.perf_counter()
        self._last_stage: str | None = None
        self._live = None
        self._task = None
        if not quiet and _is_terminal(self.stream):
            self._start_live()  # from the start: the first stage may take seconds

    def __enter__(self) -> ProgressBar:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __call__(self, stage: str, done: int, total: int) -> None:
        if self.quiet:
            return
        if not _is_terminal(self.stream):
            if stage != self._last_stage:
                elapsed = time.perf_counter() - self.started
                print(f"{stage} ({elapsed:.1f} s)", file=self.stream, flush=True)
                self._last_stage = stage
            return
        if self._live is None:  # closed, then called again: a new live line
            self._start_live()
        self._live.update(self._task, description=stage, completed=done, total=max(total, 1))

    def _start_live(self) -> None:
        from rich.console import Console
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            SpinnerColumn,
            TextColumn,
            TimeElapsedColumn,
        )
        from rich.text import Text

        class Spinner(SpinnerColumn):
            """Turns also on a finished step: the command goes on until the line closes."""

            def render(self, task):
                return self.spinner.render(task.get_time())

        class Clock(TimeElapsedColumn):
            """Seconds since the command started, also between steps."""

            def render(self, task, started=self.started):
                return Text(f"{time.perf_counter() - started:5.0f} s", style="progress.elapsed")

        self._live = Progress(
            Spinner(),
            TextColumn("{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            Clock(),
            console=Console(file=self.stream),
            refresh_per_second=REFRESH_PER_SECOND,
            transient=True,
        )
        self._live.start()
        self._task = self._live.add_task("starting", total=1)

    def close(self) -> None:
        """End the live line (it is cleared: what follows is the command's answer)."""
        if self._live is not None:
            self._live.stop()
            self._live = None


def _is_terminal(stream: TextIO) -> bool:
    isatty = getattr(stream, "isatty", None)
    return bool(isatty and isatty())


@contextmanager
def working(stage: str, *, quiet: bool = False, stream: TextIO | None = None):
    """Show one stage while the block runs.

    A spinner and a clock on a terminal, one line elsewhere.

    Parameters
    ----------
    stage : str
        What the block does, e.g. ``"building the plant FMU"``.
    quiet : bool
        Show nothing.
    stream : file, optional
        Default ``sys.stderr``.

    Yields
    ------
    ProgressBar
        The bar, for further stages.
    """
    bar = ProgressBar(quiet=quiet, stream=stream)
    bar(stage, 0, 1)
    try:
        yield bar
    finally:
        bar.close()
