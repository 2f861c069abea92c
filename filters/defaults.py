"""The paper's sampling time and D2 cut-off: constants that need no numerical library.

Kept apart so that the command line can show them as defaults without importing numpy.
"""

from __future__ import annotations

import math

DEFAULT_TS = 1e-3
"""The paper's sampling time, 1 ms."""

DEFAULT_OMEGA_C = 2.0 * math.pi * 110.0
"""The paper's cut-off pulsation of D2, ω_c = 2π·110 rad/s (Table I)."""
