"""A text progress bar for the command line (library code only calls progress callbacks)."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class ProgressBar:
    """Draw ``[#####.....] done/total stage`` on a terminal stream, in place.

    Call it as ``bar(stage, done, total)``; :meth:`close` ends the line. With ``quiet`` it draws
    nothing. On a stream that is not a terminal it prints one line per stage change instead.

    Parameters
    ----------
    quiet : bool
        Draw nothing.
    stream : file, optional
        Default ``sys.stderr``.
    width : int
        Characters of the bar.
    """

    def __init__(self, *, quiet: bool = False, stream: TextIO | None = None, width: int = 30):
        self.quiet = quiet
        self.stream = stream or sys.stderr
        self.width = width
        self.started = time.perf_counter()
        self._last_stage = None
        self._drawn = False

    def __call__(self, stage: str, done: int, total: int) -> None:
        if self.quiet:
            return
        elapsed = time.perf_counter() - self.started
        if not self.stream.isatty():
            if stage != self._last_stage:
                print(f"{stage} ({elapsed:.1f} s)", file=self.stream, flush=True)
                self._last_stage = stage
            return
        filled = round(self.width * done / max(total, 1))
        bar = "#" * filled + "." * (self.width - filled)
        self.stream.write(f"\r[{bar}] {done}/{total} {stage[:40]:<40} {elapsed:6.1f} s")
        self.stream.flush()
        self._drawn = True

    def close(self) -> None:
        """End the bar's line."""
        if self._drawn and not self.quiet:
            self.stream.write("\n")
            self.stream.flush()
