"""Closing a plant FMU unloads its shared library once: fmpy's ``freeInstance`` unloads it
itself, so a further ``freeLibrary`` was a second ``dlclose`` of a freed handle (with other
threads allocating meanwhile, a segmentation fault of the study: its co-simulations run beside
its analyses). Checked by the library's reference count: one extra reference of our own
survives the close exactly when the driver unloads once."""

from __future__ import annotations

import _ctypes
import ctypes
from pathlib import Path

import pytest

from fmus.build import build_plant_fmu
from fmus.driver import FMUDriver
from identification import load_robot


def mapped(library: Path) -> bool:
    """Whether ``library`` is mapped into this process (``/proc/self/maps``)."""
    return str(library) in Path("/proc/self/maps").read_text()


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
