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
