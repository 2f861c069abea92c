"""The verdict table's console text and the findings' groups (:mod:`workbench.study.headline`,
:mod:`workbench.study.findings`), on tables built by hand."""

from __future__ import annotations

import pandas as pd

from workbench.study.config import StudyConfig
from workbench.study.findings import (
    WHOLE_STUDY,
    finding_groups,
    findings_frame,
    findings_text,
)
from workbench.study.headline import headline

DETECTORS = ("direct-D1", "direct-D2", "observer-K10", "observer-K30", "observer-K100")


def _collision(amplitudes=(1.0, 1.0, 0.5)) -> pd.DataFrame:
    rows = []
    for i, detector in enumerate(DETECTORS):
        for axis, amplitude in enumerate(amplitudes, start=1):
            rows.append(
                {
                    "detector": detector, "axis": axis, "amplitude": amplitude,
                    "threshold_at_collision": 0.5 + 0.1 * i + axis,
                    "min_detectable": 2.0 - 0.3 * i + 0.01 * axis,
                    "detected": i % 2 == 0, "delay_s": 0.004 * (i + 1), "false_alarms": 0,
                }
            )  # fmt: skip
    return pd.DataFrame(rows)


def _comparison(collision: pd.DataFrame) -> pd.DataFrame:
    """The observer K100 has the smallest minimum but false alarms on the free run of axis 2."""
    table = collision.assign(sweep="none", false_alarms_free=0)
    noisy = (table["detector"] == "observer-K100") & (table["axis"] == 2)
    return table.assign(false_alarms_free=noisy.astype(int))


def test_the_best_detector_is_the_findings_one():
    """Reference: by construction the minimum falls with the detector's rank, so K100 is best
    where it has no false alarm on the free run, K30 on axis 2 where it has."""
    collision = _collision()
    verdicts = headline(StudyConfig(), collision, robot="tx40", comparison=_comparison(collision))
    assert list(verdicts.table[("best", "")]) == ["observer-K100", "observer-K30", "observer-K100"]


def test_a_narrow_console_gets_the_table_in_blocks_of_whole_detectors():
    collision = _collision()
    text = headline(StudyConfig(), collision, robot="tx40").text(width=70)
    blocks = text.split("\n\n")
    assert len(blocks) >= 2
    for block in blocks:  # every block has every axis
        rows = [line.split()[0] for line in block.splitlines() if line[:1].isdigit()]
        assert rows == ["1", "2", "3"], block
    heads = [line for line in text.splitlines() if line.startswith("axis")]
    assert len(heads) == len(blocks) and "best" in heads[-1]
    for detector in DETECTORS:  # each detector's group whole, in one block
        assert sum(detector in head for head in heads) == 1, (detector, heads)
    rows = [line for line in text.splitlines() if line[:1].isdigit()]
    assert all(len(line) <= 70 for line in rows[:-3]), rows  # all but the block with best
    assert "collision" in text.splitlines()[1]  # the axes' amplitudes differ: shown
    wide = headline(StudyConfig(), collision, robot="tx40").text(width=400)
    assert "\n\n" not in wide


def test_findings_are_grouped_per_axis_then_detector_then_the_whole_study():
    findings = (
        "U1: env_p/env_d per axis ranges 0.2–0.7",
        "axis 2: lowest minimum detectable amplitude 1.6 N·m with observer-K10",
        "axis 1: lowest minimum detectable amplitude 2.1 N·m with direct-D1",
        "observer-K10: the best static threshold is below the adaptive one on axis 1",
        "false alarms (free run / collision run, all axes): direct-D1 0/1",
    )
    groups = finding_groups(findings, axes=3, detectors=("direct-D1", "observer-K10"))
    assert [name for name, _ in groups] == ["axis 1", "axis 2", "observer-K10", WHOLE_STUDY]
    assert groups[0][1] == ("lowest minimum detectable amplitude 2.1 N·m with direct-D1",)
    assert groups[-1][1][0].startswith("U1:")  # not a detector's name: the whole study's
    frame = findings_frame(groups)
    assert sorted(frame["finding"]) == sorted(findings)  # the words as stated, none lost
    text = findings_text(groups)
    assert text.splitlines()[:3] == [
        "Findings",
        "  axis 1",
        "    - lowest minimum detectable amplitude 2.1 N·m with direct-D1",
    ]
