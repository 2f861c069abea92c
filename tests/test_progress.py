"""Progress on the command line (:mod:`workbench.progress`): a live line on a terminal that
moves between callbacks, one line per stage elsewhere, nothing with ``--quiet``."""

from __future__ import annotations

import io
import os
import select
import time

from workbench.cli import main
from workbench.progress import REFRESH_PER_SECOND, ProgressBar, working


def test_one_line_per_stage_when_not_a_terminal():
    stream = io.StringIO()
    bar = ProgressBar(stream=stream)
    for stage, done in (("co-simulation T1", 1), ("analysis", 2), ("analysis", 3), ("end", 4)):
        bar(stage, done, 4)
    bar.close()
    lines = stream.getvalue().splitlines()
    assert [line.rsplit(" (", 1)[0] for line in lines] == ["co-simulation T1", "analysis", "end"]
    assert all(line.endswith(" s)") for line in lines)
    assert "\x1b" not in stream.getvalue() and "\r" not in stream.getvalue()  # no control codes


def test_quiet_shows_nothing():
    stream = io.StringIO()
    with working("building", quiet=True, stream=stream) as bar:
        bar("more", 1, 2)
    assert stream.getvalue() == ""


def test_the_live_line_moves_while_a_stage_calls_nothing():
    """On a pseudo-terminal the line is redrawn between callbacks (rich's refresh thread at
    REFRESH_PER_SECOND): over 1.5 s without a callback, at least half of the 15 expected
    redraws arrive (the rest may be lost to a loaded machine), and the stage is shown."""
    master, slave = os.openpty()
    stream = os.fdopen(slave, "w", buffering=1)
    written = bytearray()
    try:
        bar = ProgressBar(stream=stream)
        bar("co-simulation T1", 1, 3)
        deadline = time.monotonic() + 1.5
        while time.monotonic() < deadline:
            if select.select([master], [], [], 0.05)[0]:
                written += os.read(master, 65536)
        bar.close()
    finally:
        stream.close()
        os.close(master)
    text = written.decode("utf-8", "replace")
    assert "co-simulation T1" in text and "1/3" in text
    assert text.count("\r") + text.count("\x1b[2K") >= 1.5 * REFRESH_PER_SECOND / 2, text[-300:]


def test_every_long_command_takes_quiet(capsys):
    """Each command that can run for seconds accepts --quiet (its parser says so in --help)."""
    commands = (
        ["run"],
        ["study"],
        ["identify"],
        ["campaign"],
        ["fmu", "build"],
        ["report", "filters"],
        ["report", "identification"],
        ["bench"],
        ["bench", "cosim"],
    )
    for command in commands:
        try:
            main([*command, "--help"])
        except SystemExit as stop:
            assert stop.code == 0
        assert "--quiet" in capsys.readouterr().out, command
