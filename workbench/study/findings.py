"""The paper's qualitative findings (paper-notes), stated as they come out of a study's summary."""

from __future__ import annotations

import numpy as np
import pandas as pd


def qualitative_findings(summary: pd.DataFrame) -> tuple[str, ...]:
    """The paper's findings (paper-notes), stated as they come out of ``summary``.

    Parameters
    ----------
    summary : pandas.DataFrame
        The direct residual's summary rows.

    Returns
    -------
    tuple of str
        The parametric-to-differentiation ratio per U-configuration, T2 against T1, and fl1
        against fl2 where the study has them.
    """
    findings = []
    ratio = summary.assign(ratio=summary["env_p_max"] / summary["env_d_max"])
    for u, group in ratio.groupby("uncertainty"):
        values = group["ratio"].to_numpy()
        same_order = np.mean((values > 0.1) & (values < 10.0)) * 100
        findings.append(
            f"{u}: env_p/env_d per axis ranges {values.min():.2g}–{values.max():.2g} "
            f"(median {np.median(values):.2g}); same order (within 10×) on {same_order:.0f} %, "
            f"parametric dominant on {np.mean(values > 1) * 100:.0f} % of the "
            "axis-configurations"
        )
    if {"T1", "T2"} <= set(summary["trajectory"]):
        keyed = summary.set_index(["uncertainty", "differentiation", "axis", "trajectory"])
        total = keyed["env_p_max"] + keyed["env_d_max"]
        worse = (total.xs("T2", level="trajectory") > total.xs("T1", level="trajectory")).mean()
        findings.append(
            f"T2 gives a larger total envelope than T1 on {worse * 100:.0f} % of the "
            "axis-configurations"
        )
    if {"fl1", "fl2"} <= set(summary["formulation"]):
        by_form = summary.groupby("formulation")
        medians = by_form["threshold_median"].median()
        alarms = by_form["false_alarm_samples"].sum()
        findings.append(
            f"elastic: median threshold fl1 {medians['fl1']:.3g} N·m vs fl2 {medians['fl2']:.3g} "
            f"N·m; samples beyond the threshold without collision fl1 {alarms['fl1']} vs fl2 "
            f"{alarms['fl2']} (fl1 carries the stiffness times the encoders' quantization and the "
            "link's elastic oscillations; in fl2 the stiffness cancels)"
        )
    return tuple(findings)


WHOLE_STUDY = "the whole study"
"""The group of the findings that name neither an axis nor a detector."""


def finding_groups(
    findings: tuple[str, ...], *, axes: int, detectors: tuple[str, ...]
) -> tuple[tuple[str, tuple[str, ...]], ...]:
    """The findings grouped per axis, then per detector, then the whole study's.

    A finding belongs to the axis or the detector its text opens with (``"axis 2: …"``,
    ``"direct-D1: …"``); that opening is the group's name and is left out of the texts.

    Parameters
    ----------
    findings : tuple of str
        The study's findings, as stated.
    axes : int
        The robot's axes.
    detectors : tuple of str
        The detectors' labels.

    Returns
    -------
    tuple of (str, tuple of str)
        (group, its findings) in the order axis 1 … n, the detectors, :data:`WHOLE_STUDY`;
        empty groups left out.
    """
    names = [f"axis {j}" for j in range(1, axes + 1)] + list(detectors)
    groups: dict[str, list[str]] = {name: [] for name in [*names, WHOLE_STUDY]}
    for finding in findings:
        head, _, rest = finding.partition(": ")
        if head in groups and head != WHOLE_STUDY and rest:
            groups[head].append(rest)
        else:
            groups[WHOLE_STUDY].append(finding)
    return tuple((name, tuple(texts)) for name, texts in groups.items() if texts)


def findings_frame(groups: tuple[tuple[str, tuple[str, ...]], ...]) -> pd.DataFrame:
    """The grouped findings as a table: ``group``, ``finding`` (as stated, opening included).

    Parameters
    ----------
    groups : tuple of (str, tuple of str)
        :func:`finding_groups`'s groups.

    Returns
    -------
    pandas.DataFrame
    """
    rows = [
        {"group": name, "finding": text if name == WHOLE_STUDY else f"{name}: {text}"}
        for name, texts in groups
        for text in texts
    ]
    return pd.DataFrame(rows, columns=["group", "finding"])


def findings_text(groups: tuple[tuple[str, tuple[str, ...]], ...]) -> str:
    """The grouped findings as console text: each group's name, then its findings indented.

    Parameters
    ----------
    groups : tuple of (str, tuple of str)
        :func:`finding_groups`'s groups.

    Returns
    -------
    str
    """
    lines = ["Findings"]
    for name, texts in groups:
        lines.append(f"  {name}")
        lines += [f"    - {text}" for text in texts]
    return "\n".join(lines)
