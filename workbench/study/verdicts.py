"""Verdicts of the head-to-head comparison, stated from its numbers.

A detector is compared on an axis only where it raised no false alarm there without a collision:
the smallest collision a detector "can see" is the one it sees without false alarms (the
paper's criterion). Where every detector has false alarms on an axis, all of them are ranked and
the verdict says so; the detectors left out are named.
"""

from __future__ import annotations

import pandas as pd


def best_per_axis(table: pd.DataFrame, column: str, alarms: str) -> pd.DataFrame:
    """Per axis, the row with the lowest ``column`` among the detectors without alarms there.

    Where every detector has alarms on an axis, all of them are ranked.

    Parameters
    ----------
    table : pandas.DataFrame
        Rows per detector and axis.
    column : str
        The figure to minimize (``"min_detectable"`` …).
    alarms : str
        The count that must be zero (``"false_alarms_free"`` …).

    Returns
    -------
    pandas.DataFrame
        One row per axis, with a boolean column ``clean`` (False where every detector had
        alarms).
    """
    quiet = table[alarms] == 0
    clean_axes = table.loc[quiet, "axis"].unique()
    pool = table[quiet | ~table["axis"].isin(clean_axes)]  # a clean axis ranks its clean rows
    best = table.loc[pool.groupby("axis")[column].idxmin().to_numpy()].copy()
    best["clean"] = best["axis"].isin(clean_axes)
    return best


def ranking(best: pd.DataFrame) -> str:
    """How many axes each detector wins.

    Parameters
    ----------
    best : pandas.DataFrame
        :func:`best_per_axis`'s rows.

    Returns
    -------
    str
        E.g. ``"observer-K10 on 4, direct-D1 on 2 of 6 axes"``.
    """
    counts = best["detector"].value_counts()
    text = ", ".join(f"{name} on {count}" for name, count in counts.items())
    return f"{text} of {len(best)} axes"


def left_out(table: pd.DataFrame, alarms: str) -> str:
    """The detectors left out of a ranking for their alarms, and on which axes.

    Parameters
    ----------
    table : pandas.DataFrame
        Rows per detector and axis.
    alarms : str
        The count that leaves a detector out where it is positive.

    Returns
    -------
    str
        E.g. ``" (left out for false alarms: direct-D1 on axes 2, 6)"``, or ``""``.
    """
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


def _axis_line(axis, group: pd.DataFrame, best, direct: tuple[str, ...]) -> str:
    line = (
        f"axis {axis}: lowest minimum detectable amplitude {best['min_detectable']:.3g} N·m "
        f"with {best['detector']}"
    )
    if not best["clean"]:
        line += " (every detector has false alarms on this axis)"
    direct = group[group["detector"].isin(direct) & (group["false_alarms_free"] == 0)]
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


def comparison_verdicts(table: pd.DataFrame, direct: tuple[str, ...]) -> tuple[str, ...]:
    """The head-to-head verdicts, stated from the numbers of a comparison table.

    Per axis the detector with the lowest minimum detectable amplitude and the fastest
    detection; per-axis wins by minimum detectable amplitude and by the amplitude flagged within
    the deadline; false-alarm counts.

    Parameters
    ----------
    table : pandas.DataFrame
        Rows of :func:`workbench.study.comparison.comparison_rows`.
    direct : tuple of str
        Labels of the detectors without a lag (the direct residuals): the best of them is the
        reference an axis's winner is compared with.

    Returns
    -------
    tuple of str
    """
    best = best_per_axis(table, "min_detectable", "false_alarms_free")
    verdicts = [
        _axis_line(axis, group, best[best["axis"] == axis].iloc[0], direct)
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
    """One verdict line for a swept setting: who wins on how many axes.

    Parameters
    ----------
    setting : str
        How the setting is named (``"encoder resolution κ = 1.5e-06 rad"`` …).
    table : pandas.DataFrame
        The comparison table at that setting.

    Returns
    -------
    str
    """
    best = best_per_axis(table, "min_detectable", "false_alarms_free")
    excluded = left_out(table, "false_alarms_free")
    return f"{setting}: lowest minimum detectable amplitude — {ranking(best)}{excluded}"


def favourable_verdicts(summary: pd.DataFrame) -> tuple[str, ...]:
    """Where each detector is favourable, by trajectory and parameter accuracy.

    Per (trajectory, uncertainty), the detector with the lowest median threshold on each axis
    among those without samples beyond it on the collision-free run.

    Parameters
    ----------
    summary : pandas.DataFrame
        The study's summary table.

    Returns
    -------
    tuple of str
    """
    verdicts = []
    for (trajectory, uncertainty), group in summary.groupby(["trajectory", "uncertainty"]):
        best = best_per_axis(group, "threshold_median", "false_alarm_samples")
        excluded = left_out(group, "false_alarm_samples")
        verdicts.append(
            f"[{trajectory}, {uncertainty}]: lowest threshold per axis — {ranking(best)}{excluded}"
        )
    return tuple(verdicts)


def static_verdicts(collision: pd.DataFrame) -> tuple[str, ...]:
    """Per detector, the axes where the best static threshold is below the adaptive one.

    The best static threshold is the largest |r| of the collision-free run; where it is lower,
    the envelopes are looser than the residual's actual spread on this trajectory (a static
    threshold holds only for the motion it was taken on).

    Parameters
    ----------
    collision : pandas.DataFrame
        The collision table (``static_to_adaptive`` per detector and axis).

    Returns
    -------
    tuple of str
    """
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
