"""Per-sample arrays kept in anonymous scratch files (workbench.detection.scratch)."""

from __future__ import annotations

import logging

import numpy as np

from workbench.detection import chunks, scratch


def test_an_array_on_disk_has_the_converted_values_and_is_file_backed(monkeypatch):
    """Reference: ``array.astype(dtype)``; tolerance none. In chunks of 700 samples, so that
    the file is written in several pieces (the last one short); an in-place change is allowed
    (copy-on-write: a consumer may write into the arrays it is given)."""
    monkeypatch.setattr(chunks, "SAMPLE_CHUNK", 700)
    values = np.random.default_rng(3).standard_normal((2000, 6))
    kept = scratch.on_disk(values)
    assert isinstance(kept, np.memmap) and kept.dtype == np.float32 and kept.shape == (2000, 6)
    np.testing.assert_array_equal(kept, values.astype(np.float32))
    exact = scratch.on_disk(values, np.float64)
    np.testing.assert_array_equal(exact, values)
    exact[0, 0] = 0.0
    assert exact[0, 0] == 0.0 and values[0, 0] != 0.0


def test_without_a_scratch_folder_the_array_stays_in_memory_with_a_warning(
    tmp_path, monkeypatch, caplog
):
    """A temporary folder that does not exist: the values in memory (tolerance none), and one
    warning that says why, however many arrays."""
    monkeypatch.setattr(scratch.tempfile, "tempdir", str(tmp_path / "missing"))
    values = np.arange(12.0).reshape(6, 2)
    scratch._warn_once.cache_clear()
    with caplog.at_level(logging.WARNING, logger=scratch.__name__):
        kept = scratch.on_disk(values)
        again = scratch.on_disk(values)
    assert not isinstance(kept, np.memmap)
    np.testing.assert_array_equal(kept, values.astype(np.float32))
    np.testing.assert_array_equal(again, kept)
    assert caplog.text.count("no scratch file") == 1  # once, not once per array


def test_an_empty_array_is_returned_converted():
    kept = scratch.on_disk(np.zeros((0, 6)))
    assert kept.shape == (0, 6) and kept.dtype == np.float32
