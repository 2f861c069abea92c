"""Closing a detector FMU frees its instance, unloads its library once and removes its extracted
files, whatever its calls returned: after a faulted step (a NaN input) and when its
``Terminate`` itself fails (an external FMU may refuse it: the FMI 2.0 and 3.0 state machines
then still allow ``FreeInstance``, sections 2.1.6 and 2.2.6.4).

References: the process's own map of loaded libraries (``/proc/self/maps``) and one extra
reference of the test's own to the FMU's library, which survives the close exactly when the
library is unloaded once; the file system for the extracted folder.
"""

from __future__ import annotations

import _ctypes
import ctypes
import gc
import logging
import tempfile
from pathlib import Path

import numpy as np
import pytest

from fmus.detector_runner import DetectorFMU
from fmus.errors import FMUStatusError
from tests.helpers import count_frees, mapped, refuse_terminate
from workbench.cli import main

pytestmark = pytest.mark.skipif(not Path("/proc/self/maps").exists(), reason="Linux maps")


@pytest.fixture(scope="module", params=["2.0", "3.0"])
def detector_fmu(request, tmp_path_factory) -> Path:
    """A direct-residual detector FMU of the tx40 of the given FMI version."""
    folder = tmp_path_factory.mktemp(f"detector{request.param}")
    config = folder / "detector.toml"
    config.write_text("[detector]\nduration = 1.2\nkappa = 2e-5\npersistence = 2\n")
    fmu = folder / "detector.fmu"
    assert main(["detector", "build", str(config), "-o", str(fmu),
                 "--fmi-version", request.param]) == 0  # fmt: skip
    return fmu


def closed_once(instance: DetectorFMU) -> None:
    """Close ``instance`` twice and require its instance freed once, its library unloaded once
    and its folder removed."""
    fmu = instance.fmu
    freed = count_frees(fmu, instance.fmi_version)
    library = Path(fmu.dll._name)
    ours = ctypes.CDLL(str(library))
    instance.close()
    instance.close()
    assert len(freed) == 1, "the instance was not freed once"
    assert mapped(library), "the detector's library was unloaded twice (our reference too)"
    _ctypes.dlclose(ours._handle)
    assert not mapped(library), "the detector's library was left loaded"
    assert not Path(instance._folder).exists(), "the extracted files were left behind"


def test_a_refused_initialization_leaves_nothing_behind(detector_fmu, tmp_path, monkeypatch):
    # A temporary folder of this test's own: the other test workers extract detectors too.
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    with pytest.raises(FMUStatusError, match=r"while initializing with k = -1\.0"):
        DetectorFMU(detector_fmu, k=-1.0)
    assert list(tmp_path.glob("detector-fmu-*")) == [], "the extracted files were left behind"


def test_closing_after_a_faulted_step(detector_fmu):
    instance = DetectorFMU(detector_fmu)
    q, tau = np.zeros((3, 6)), np.zeros((3, 6))
    q[1, 2] = np.nan
    with pytest.raises(FMUStatusError, match="sample 1"):
        instance.run(q, tau)
    closed_once(instance)


def test_closing_when_terminate_fails(detector_fmu, caplog):
    """The FMU's terminate is made to report Error (as fmpy raises it for such a status): the
    close logs it and still frees, unloads and removes."""
    instance = DetectorFMU(detector_fmu)
    instance.run(np.zeros((2, 6)), np.zeros((2, 6)))
    refuse_terminate(instance.fmu)
    with caplog.at_level(logging.WARNING):
        closed_once(instance)
    assert "terminating failed" in caplog.text


def test_an_instance_never_closed_removes_its_files_when_collected(detector_fmu):
    """The extracted files go with the instance (:func:`fmus.extraction.extraction_folder`):
    when it is collected, and at the latest at the interpreter's exit."""
    instance = DetectorFMU(detector_fmu)
    folder = Path(instance._folder)
    assert (folder / "modelDescription.xml").exists()
    del instance
    gc.collect()
    assert not folder.exists(), "an instance never closed left its extracted files"
