"""Helpers of the test suite: random states and comparison with stated tolerances."""

from __future__ import annotations

import contextlib
import signal
import struct
from pathlib import Path

import numpy as np


def random_states(robot, count: int, *, seed: int, speed: float = 2.0):
    """Seeded random (q, qd, qdd): q uniform in the joint ranges, qd, qdd uniform in ±speed."""
    rng = np.random.default_rng(seed)
    limits = robot.q_limits
    q = rng.uniform(limits[:, 0], limits[:, 1], size=(count, robot.n))
    qd, qdd = (rng.uniform(-speed, speed, size=(count, robot.n)) for _ in range(2))
    return q, qd, qdd


def assert_relative_close(actual, desired, *, rtol: float, scale_axis=None):
    """Assert |actual − desired| ≤ rtol · max|desired| (per slice along ``scale_axis`` if given).

    A relative tolerance on the largest entry, because many entries of M, C, G are exact zeros
    where an element-wise relative tolerance means nothing.
    """
    actual, desired = np.asarray(actual), np.asarray(desired)
    scale = np.max(np.abs(desired), axis=scale_axis, keepdims=scale_axis is not None)
    bound = np.broadcast_to(rtol * scale + 1e-300, desired.shape)
    np.testing.assert_array_less(np.abs(actual - desired), bound)


@contextlib.contextmanager
def read_only_folder(folder):
    """A folder nobody can create files in, for the block: mode 0o555 and, for root (who writes
    through permission bits), the immutable attribute (``chattr +i``); both undone at the end.
    Skips the test where root cannot set the attribute."""
    import os
    import subprocess

    import pytest

    folder.mkdir(exist_ok=True)
    folder.chmod(0o555)
    immutable = os.geteuid() == 0
    if immutable:
        done = subprocess.run(["chattr", "+i", str(folder)], capture_output=True, check=False)
        if done.returncode != 0:
            folder.chmod(0o755)
            pytest.skip(f"root cannot make a folder read-only here: {done.stderr.decode()}")
    try:
        yield folder
    finally:
        if immutable:
            subprocess.run(["chattr", "-i", str(folder)], check=True)
        folder.chmod(0o755)


MINIMAL_JOINT = """
[[joint]]
alpha = 0.0
d = 0.1
theta = 0.0
r = 0.0
XX = 0.02
XY = 0.0
XZ = 0.0
YY = 0.02
YZ = 0.0
ZZ = 0.01
MX = 0.05
MY = 0.0
MZ = 0.0
M = 1.0
Ia = 0.1
Fv = 0.5
Fs = 0.2
q_min = -3.0
q_max = 3.0
"""


def write_robot(tmp_path: Path, body: str, *, joints: int = 2, header: str | None = None) -> Path:
    """A robot file ``arm.toml`` of ``joints − 1`` minimal joints and ``body`` (the last)."""
    path = tmp_path / "arm.toml"
    header = header if header is not None else 'name = "arm"\ngravity = [0.0, 0.0, -9.81]\n'
    path.write_text(header + MINIMAL_JOINT * (joints - 1) + body)
    return path


def assert_detector_fmu_matches(fmu, parts, inputs, *, atol: float) -> None:
    """A detector FMU against the Python online detector on the same inputs, with the FMU's own
    k and persistence and with k = 4, persistence = 3 set on both: r and the threshold within
    ``atol`` (N·m), the alarms identical, and axis 3 flagged in samples 800–1000 (where the
    records of these tests hold their collision)."""
    from fmus.detector_runner import DetectorFMU
    from workbench.deploy import OnlineDetector

    for k, persistence in ((None, None), (4.0, 3)):
        expected = OnlineDetector(parts, k=k, persistence=persistence).run(*inputs)
        instance = DetectorFMU(fmu, k=k, persistence=persistence)
        try:
            r, threshold, alarm = instance.run(*inputs)
        finally:
            instance.close()
        np.testing.assert_allclose(r, expected.residual, rtol=0, atol=atol)
        np.testing.assert_allclose(threshold, expected.threshold, rtol=0, atol=atol)
        np.testing.assert_array_equal(alarm, expected.alarm)
        assert alarm[800:1000, 2].any(), "the collision on axis 3 is flagged"


def mapped(library: Path) -> bool:
    """Whether the shared library ``library`` is mapped into this process (``/proc/self/maps``)."""
    return str(library) in Path("/proc/self/maps").read_text()


def count_frees(fmu, fmi_version: str) -> list:
    """Record every ``fmi2FreeInstance`` / ``fmi3FreeInstance`` call of an fmpy instance (the
    real call still made); returns the list the freed components are appended to."""
    name = "fmi3FreeInstance" if fmi_version == "3.0" else "fmi2FreeInstance"
    free, freed = getattr(fmu, name), []

    def counted(component):
        freed.append(component)
        return free(component)

    setattr(fmu, name, counted)
    return freed


def refuse_terminate(fmu) -> None:
    """Make an fmpy instance's terminate report Error after the real call, as fmpy raises it
    for an FMU that refuses ``Terminate``."""
    from fmpy.fmi1 import FMICallException

    terminate = fmu.terminate

    def refused():
        terminate()
        raise FMICallException(function="Terminate", status=3)

    fmu.terminate = refused


def interruptible() -> None:
    """``preexec_fn`` of a child that a test interrupts: SIGINT back to its default.

    Python then installs its ``KeyboardInterrupt`` handler in the child even when the test run
    itself was started with SIGINT ignored (a background job of a non-interactive shell).
    """
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def text_section(data: bytes) -> tuple[int, int]:
    """(offset, size) of the library's ``.text`` section, from its ELF section headers."""
    shoff, (shnum, shstrndx) = (
        struct.unpack_from("<Q", data, 40)[0],
        struct.unpack_from("<HH", data, 60),
    )

    def header(i):
        return struct.unpack_from("<IIQQQQ", data, shoff + 64 * i)

    names = header(shstrndx)[4]
    for i in range(shnum):
        name, _, _, _, offset, size = header(i)
        if data[names + name : names + name + 6] == b".text\0":
            return offset, size
    raise AssertionError("no .text section")


def zero_text(data: bytes) -> bytes:
    offset, size = text_section(data)
    return data[:offset] + bytes(size) + data[offset + size :]
