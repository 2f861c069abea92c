"""Closing a plant FMU unloads its shared library once: fmpy's ``freeInstance`` unloads it
itself, so a further ``freeLibrary`` was a second ``dlclose`` of a freed handle (with other
threads allocating meanwhile, a segmentation fault of the study: its co-simulations run beside
its analyses). Checked by the library's reference count: one extra reference of our own
survives the close exactly when the driver unloads once."""

from __future__ import annotations

import _ctypes
import ctypes
import gc
import logging
from pathlib import Path

import pytest

from fmus.build import build_plant_fmu
from fmus.driver import FMUDriver
from identification import load_robot
from tests.helpers import count_frees, mapped, refuse_terminate


@pytest.mark.parametrize("fmi_version", ["2.0", "3.0"])
def test_closing_the_driver_unloads_the_plant_library_once(fmi_version):
    plant = build_plant_fmu(load_robot("tx40"), fmi_version=fmi_version)
    driver = FMUDriver(plant, n_steps=10)
    library = Path(driver._fmu.dll._name)
    ours = ctypes.CDLL(str(library))  # one more reference to the same loaded library
    driver.close()
    assert mapped(library), "the driver dropped our reference too (unloaded twice)"
    _ctypes.dlclose(ours._handle)
    assert not mapped(library)


@pytest.mark.parametrize("fmi_version", ["2.0", "3.0"])
def test_a_failing_terminate_still_frees_and_unloads_once(fmi_version, caplog):
    """An external plant may refuse ``Terminate`` (made to report Error here, as fmpy raises it
    for such a status): the instance is still freed (FMI 2.0, 2.1.6; FMI 3.0, 2.2.6.4) and the
    library unloaded once."""
    plant = build_plant_fmu(load_robot("tx40"), fmi_version=fmi_version)
    driver = FMUDriver(plant, n_steps=10)
    fmu = driver._fmu
    refuse_terminate(fmu)
    freed = count_frees(fmu, fmi_version)
    library = Path(fmu.dll._name)
    ours = ctypes.CDLL(str(library))
    with caplog.at_level(logging.WARNING):
        driver.close()
    assert "terminating failed" in caplog.text
    assert len(freed) == 1, "the instance was not freed"
    assert mapped(library), "the driver dropped our reference too (unloaded twice)"
    _ctypes.dlclose(ours._handle)
    assert not mapped(library)


def test_the_extracted_files_go_with_the_driver():
    """Reference: the file system. Closed, the driver removes its extracted files, also when
    its terminate is interrupted; never closed, they go when it is collected."""
    plant = build_plant_fmu(load_robot("tx40"))
    driver = FMUDriver(plant, n_steps=10)
    folder = driver._unzip
    assert (folder / "modelDescription.xml").exists()
    driver.close()
    assert not folder.exists(), "closed, the driver left its extracted files"

    driver = FMUDriver(plant, n_steps=10)
    folder, terminate = driver._unzip, driver._fmu.terminate

    def interrupted():
        terminate()
        raise KeyboardInterrupt

    driver._fmu.terminate = interrupted
    with pytest.raises(KeyboardInterrupt):
        driver.close()
    assert not folder.exists(), "an interrupted close left the extracted files"

    driver = FMUDriver(plant, n_steps=10)
    folder = driver._unzip
    del driver
    gc.collect()
    assert not folder.exists(), "a driver never closed left its extracted files"
