"""The settle time as samples: the analyses start at the first sample at t ≥ settle_time."""

from __future__ import annotations

import numpy as np
import pytest

from workbench.detection.settings import settle_samples
from workbench.study.config import StudyConfig


@pytest.mark.parametrize(
    ("settle_time", "ts", "samples"),
    [(0.0, 1e-3, 0), (0.2, 1e-3, 200), (0.3, 1e-3, 300), (0.05, 2e-3, 25), (0.1, 1e-4, 1000)],
)
def test_settle_time_is_a_whole_number_of_samples(settle_time, ts, samples):
    """Reference: settle_time/ts exactly, for times that are whole multiples of ts (0.3/1e-3 is
    299.99999999999994 in floating point: truncation would leave 299)."""
    assert settle_samples(settle_time, ts) == samples


def test_the_study_window_starts_at_the_settle_time():
    """The study's analysis window on its time grid t_k = k·ts starts at t = settle_time and
    leaves out exactly settle_time/ts samples (0.3 s at 1 kHz: 300)."""
    settings = StudyConfig(settle_time=0.3, duration=1.0).analysis()
    timepts = np.arange(1000) * settings.ts
    window = timepts[settings.window]
    assert settings.settle_samples == 300 and window.size == 700
    np.testing.assert_allclose(window[0], 0.3, rtol=0, atol=1e-12)
