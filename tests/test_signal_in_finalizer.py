"""A signal whose exception Python would only report: raised while a weak-reference callback
runs (a finalizer), where an exception does not unwind the program. The command must still stop
as interrupted, without a traceback, keeping its folder as failed (:class:`workbench.cli._Signals`,
:func:`reports.folders.add_publishing_check`)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from reports.folders import MANIFEST
from tests.helpers import interruptible

REPOSITORY = Path(__file__).resolve().parents[1]

# `workbench report filters`, with the signal sent to itself from inside a weak-reference
# callback when its first figure is saved (the callback runs when the last reference to an
# object goes: Python reports an exception raised there and goes on).
CHILD = """
import os, sys, time, weakref
import reports.filters_report as report
from workbench.cli import main

number = int(sys.argv[1])
saved = report.save_figure

class Held:
    pass

def callback(_):
    os.kill(os.getpid(), number)
    time.sleep(0.5)  # the handler runs here, inside the callback

held = [Held()]
reference = weakref.ref(held[0], callback)

def save_figure(*args, **kwargs):
    held.clear()  # the callback runs now
    return saved(*args, **kwargs)

report.save_figure = save_figure
sys.exit(main(["report", "filters", "--out", "out"]))
"""


@pytest.mark.slow
@pytest.mark.parametrize(
    ("number", "status", "said"),
    [(signal.SIGTERM, 143, "terminated (SIGTERM)"), (signal.SIGINT, 130, "interrupted")],
    ids=["TERM", "INT"],
)
def test_signal_in_a_weakref_callback_still_stops_the_command(tmp_path, number, status, said):
    done = subprocess.run(
        [sys.executable, "-c", CHILD, str(int(number))], cwd=tmp_path, capture_output=True,
        text=True, timeout=300, env=dict(os.environ, PYTHONPATH=str(REPOSITORY)), check=False,
        preexec_fn=interruptible,
    )  # fmt: skip
    assert done.returncode == status, done.stderr
    assert "Traceback" not in done.stderr and "Exception ignored" not in done.stderr
    assert f"workbench report: {said}" in done.stderr
    assert not (tmp_path / "out").exists()
    failed = json.loads((tmp_path / "out.failed" / MANIFEST).read_text(encoding="utf-8"))
    assert failed["status"] == "failed"


def test_a_publishing_check_that_raises_keeps_the_folder_as_failed(tmp_path):
    """The backstop: a block that ended well is not published while a check raises (the
    command line's check raises a recorded signal); once removed, the next run is published."""
    from reports.folders import add_publishing_check, remove_publishing_check, staged_output_folder

    def interrupted():
        raise KeyboardInterrupt

    add_publishing_check(interrupted)
    try:
        with (
            pytest.raises(KeyboardInterrupt),
            staged_output_folder(tmp_path / "out", kind="test", config_text="") as staging,
        ):
            (staging / "done.txt").write_text("written\n")
    finally:
        remove_publishing_check(interrupted)
    assert not (tmp_path / "out").exists()
    assert (tmp_path / "out.failed" / "done.txt").is_file()
    with staged_output_folder(tmp_path / "out", kind="test", config_text="") as staging:
        (staging / "done.txt").write_text("written\n")
    assert json.loads((tmp_path / "out" / MANIFEST).read_text())["status"] == "complete"
