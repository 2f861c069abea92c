"""Verdicts of the head-to-head comparison, stated from its numbers.

A detector is compared on an axis only where it raised no false alarm there without a collision:
the smallest collision a detector "can see" is the one it sees without false alarms (the
paper's criterion). Where every detector has false alarms on an axis, all of them are ranked and
the verdict says so; the detectors left out are named.
"""

from __future__ import annotations

import pandas as pd


def best_per_axis(table: pd.DataFrame, column: str, alarms: str) -> pd.DataFrame:
    """Per axis the row with the lowest ``column`` among the detectors whose ``alarms`` column
    is zero on that axis (among all where none is), with a boolean column ``clean``."""
    rows = []
    for _, group in table.groupby("axis"):
        clean = group[group[alarms] == 0]
        pool = clean if len(clean) else group
        row = pool.loc[pool[column].idxmin()].copy()
        row["clean"] = bool(len(clean))
        rows.append(row)
    return pd.DataFrame(rows)


def ranking(best: pd.DataFrame) -> str:
    """``"observer-K10 on 4, direct-D1 on 2 of 6 axes"`` from :func:`best_per_axis`."""
    counts = best["detector"].value_counts()
    text = ", ".join(f"{name} on {count}" for name, count in counts.items())
    return f"{text} of {len(best)} axes"


def left_out(table: pd.DataFrame, alarms: str) -> str:
    """``" (left out for false alarms: direct-D1 on axes 2, 6)"``, or ``""``."""
    flagged = table[table[alarms] > 0]
    if flagged.empty:
        return ""
    parts = [
        f"{detector} on {'axis' if len(rows) == 1 else 'axes'} "
        + ", ".join(str(a) for a in sorted(rows["axis"].unique()))
        for detector, rows in flagged.groupby("detector", sort=False)
    ]
    return f" (left out for false alarms: {'; '.join(parts)})"


def _relation(ratio: float, reference: str) -> str:
    """How much lower than the reference detector, in words that survive a ratio near 1."""
    if ratio < 1.05:
        return f"on par with {reference}, within 5 %"
    return f"{ratio:.2g}× below {reference}"


def _axis_line(axis, group: pd.DataFrame, best) -> str:
    line = (
        f"axis {axis}: lowest minimum detectable amplitude {best['min_detectable']:.3g} N·m "
        f"with {best['detector']}"
    )
    if not best["clean"]:
        line += " (every detector has false alarms on this axis)"
    direct = group[group["detector"].str.startswith("direct") & (group["false_alarms_free"] == 0)]
    if len(direct):
        ref = direct.loc[direct["min_detectable"].idxmin()]
        if ref["detector"] != best["detector"]:
            ratio = ref["min_detectable"] / best["min_detectable"]
            line += f" ({_relation(ratio, ref['detector'])})"
    detected = group[group["detected"] & (group["false_alarms_free"] == 0)]
    if len(detected):
        fastest = detected.loc[detected["delay_s"].idxmin()]
        line += f"; fastest detection {1e3 * fastest['delay_s']:.0f} ms with {fastest['detector']}"
        if "amplitude" in fastest and fastest["amplitude"] <= fastest["min_detectable"]:
            line += " (not guaranteed: the collision is below that detector's minimum detectable)"
    return line


def comparison_verdicts(table: pd.DataFrame) -> tuple[str, ...]:
    """Per axis the detector with the lowest minimum detectable amplitude and the fastest
    detection; per-axis wins by minimum detectable amplitude and by the amplitude flagged within
    the deadline; false-alarm counts. From the numbers of a comparison table
    (:func:`workbench.study.comparison.comparison_rows`)."""
    best = best_per_axis(table, "min_detectable", "false_alarms_free")
    verdicts = [
        _axis_line(axis, group, best[best["axis"] == axis].iloc[0])
        for axis, group in table.groupby("axis")
    ]
    excluded = left_out(table, "false_alarms_free")
    verdicts.append(f"lowest minimum detectable amplitude per axis: {ranking(best)}{excluded}")
    quick = best_per_axis(table, "min_detectable_by_deadline", "false_alarms_free")
    deadline = 1e3 * float(table["deadline_s"].min())
    verdicts.append(
        f"lowest amplitude flagged within {deadline:g} ms (the observer's lag counted): "
        f"{ranking(quick)}{excluded}"
    )
    alarms = table.groupby("detector", sort=False)[["false_alarms_free", "false_alarms"]].sum()
    verdicts.append(
        "false alarms (free run / collision run, all axes): "
        + ", ".join(
            f"{d} {int(r.false_alarms_free)}/{int(r.false_alarms)}" for d, r in alarms.iterrows()
        )
    )
    return tuple(verdicts)


def setting_verdict(setting: str, table: pd.DataFrame) -> str:
    """One line for a swept setting (``"encoder resolution κ = 1.5e-06 rad"`` …)."""
    best = best_per_axis(table, "min_detectable", "false_alarms_free")
    excluded = left_out(table, "false_alarms_free")
    return f"{setting}: lowest minimum detectable amplitude — {ranking(best)}{excluded}"


def favourable_verdicts(summary: pd.DataFrame) -> tuple[str, ...]:
    """Where each detector is favourable, by trajectory and parameter accuracy, from the study's
    summary: per (trajectory, uncertainty), the detector with the lowest median threshold on each
    axis among those without samples beyond it on the collision-free run."""
    verdicts = []
    for (trajectory, uncertainty), group in summary.groupby(["trajectory", "uncertainty"]):
        best = best_per_axis(group, "threshold_median", "false_alarm_samples")
        excluded = left_out(group, "false_alarm_samples")
        verdicts.append(
            f"[{trajectory}, {uncertainty}]: lowest threshold per axis — {ranking(best)}{excluded}"
        )
    return tuple(verdicts)


def static_verdicts(collision: pd.DataFrame) -> tuple[str, ...]:
    """Per detector, the axes where the best static threshold (the largest |r| of the
    collision-free run) is below the adaptive one: there the envelopes are looser than the
    residual's actual spread on this trajectory (a static threshold holds only for the motion it
    was taken on)."""
    verdicts = []
    for detector, rows in collision.groupby("detector", sort=False):
        below = rows[rows["static_to_adaptive"] < 1.0]
        if len(below):
            axes = ", ".join(str(a) for a in sorted(below["axis"]))
            ratios = below["static_to_adaptive"]
            spread = f"{ratios.min():.2g}" + (f"–{ratios.max():.2g}" if len(ratios) > 1 else "")
            where = "axis" if len(below) == 1 else "axes"
            verdicts.append(
                f"{detector}: the best static threshold is below the adaptive one on {where} "
                f"{axes} (static/adaptive {spread}); it holds only for this trajectory"
            )
    return tuple(verdicts)
