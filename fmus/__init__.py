"""The arm-plant FMU and the co-simulation master (FMI 2.0 and 3.0 through fmpy).

- :func:`build_plant_fmu` builds (or takes from the cache) the FMI 2.0 (or, with
  ``fmi_version="3.0"``, FMI 3.0) co-simulation FMU of a robot's rigid (1) or elastic (2)–(3)
  plant;
- :class:`FMUDriver` steps any FMI 2.0 or 3.0 co-simulation FMU on t_k = t0 + k·ts, fast,
  checking every status;
- :func:`check_fmu` and :func:`read_variable_map` swap in external plant FMUs;
  :func:`probe_fmu` loads, instantiates and steps one in a child process, so that a broken
  binary is reported, not suffered;
- :func:`simulate_open_loop` runs an FMU open loop with fmpy's own master (a peer to time the
  driver against).

Nothing is built or loaded at import time.
"""

from fmus.build import build_plant_fmu
from fmus.check import FMUCheck, check_fmu
from fmus.driver import FMUDriver
from fmus.errors import FMUError, FMUFault, FMUFileError, FMUNonFiniteError, FMUStatusError
from fmus.open_loop import simulate_open_loop
from fmus.probe import probe_fmu
from fmus.variables import VariableMap, read_variable_map

__all__ = [
    "FMUCheck",
    "FMUDriver",
    "FMUError",
    "FMUFault",
    "FMUFileError",
    "FMUNonFiniteError",
    "FMUStatusError",
    "VariableMap",
    "build_plant_fmu",
    "check_fmu",
    "probe_fmu",
    "read_variable_map",
    "simulate_open_loop",
]
