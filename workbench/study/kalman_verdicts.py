"""Where the Kalman detector stands against the direct residual and the observer, from the numbers.

Per Kalman detector (``kalman-…``) and per setting of the comparison (the study's own, then each
swept κ and speed): on how many axes its minimum detectable amplitude is below the best direct
residual's and the best observer's, the median ratio (on the axes where it and that family's
best are without a false alarm on the collision-free run, as the other verdicts rank), its
median detection delay against theirs and its false alarms; then its consistency measured on
the coverage's Monte Carlo runs.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

SETTING_NAMES = {"none": "at the study's settings", "kappa": "at κ = {:.3g} rad",
                 "speed": "at speed ×{:g}"}  # fmt: skip
"""How a verdict names the comparison's setting (``sweep`` column)."""


def _family_best(rows: pd.DataFrame, prefix: str) -> pd.Series:
    """Per axis, the lowest ``min_detectable`` of a family's detectors without free-run alarms."""
    family = rows[rows["detector"].str.startswith(prefix) & (rows["false_alarms_free"] == 0)]
    return family.groupby("axis")["min_detectable"].min()


def _versus(mine: pd.Series, best: pd.Series, name: str) -> str:
    shared = mine.index.intersection(best.index)
    if not len(shared):
        return f"no axis where it and a {name} are both free of false alarms"
    ratio = (mine[shared] / best[shared]).to_numpy(dtype=float)
    below = int(np.count_nonzero(ratio < 1.0))
    return (
        f"below the best {name} on {below} of {len(shared)} axes "
        f"(median ratio {np.median(ratio):.2g})"
    )


def _delay(rows: pd.DataFrame) -> str:
    delays = rows.loc[rows["detected"].astype(bool), "delay_s"].to_numpy(dtype=float)
    return "none detected" if not delays.size else f"{1e3 * np.median(delays):.0f} ms"


def _setting(rows: pd.DataFrame) -> str:
    sweep = rows["sweep"].iloc[0]
    value = rows["kappa"].iloc[0] if sweep == "kappa" else rows["speed"].iloc[0]
    return SETTING_NAMES[sweep].format(value)


def comparison_lines(table: pd.DataFrame) -> tuple[str, ...]:
    """The Kalman detectors against the other two families, per setting (module docstring).

    Parameters
    ----------
    table : pandas.DataFrame
        The head-to-head table (``detector``, ``axis``, ``min_detectable``, ``detected``,
        ``delay_s``, ``false_alarms_free``, ``false_alarms``, ``sweep``, ``kappa``, ``speed``).

    Returns
    -------
    tuple of str
        One line per Kalman detector and setting, opening with its label.
    """
    lines = []
    for _, rows in table.groupby(["sweep", "kappa", "speed"], sort=False):
        direct, observer = _family_best(rows, "direct-"), _family_best(rows, "observer-")
        for label, mine in rows[rows["detector"].str.startswith("kalman-")].groupby(
            "detector", sort=False
        ):
            clean = mine[mine["false_alarms_free"] == 0]
            amplitudes = clean.set_index("axis")["min_detectable"]
            others = rows[~rows["detector"].str.startswith("kalman-")]
            lines.append(
                f"{label}: {_setting(rows)}, minimum detectable amplitude "
                f"{_versus(amplitudes, direct, 'direct residual')} and "
                f"{_versus(amplitudes, observer, 'observer')}; median delay {_delay(mine)} "
                f"(the others' {_delay(others)}); false alarms (free / collision run) "
                f"{int(mine['false_alarms_free'].sum())}/{int(mine['false_alarms'].sum())}"
            )
    return tuple(lines)


def consistency_lines(coverage: pd.DataFrame) -> tuple[str, ...]:
    """The Kalman detectors' measured consistency (the coverage's Monte Carlo columns).

    Parameters
    ----------
    coverage : pandas.DataFrame
        The coverage table (its ``kalman-…`` rows).

    Returns
    -------
    tuple of str
        One line per Kalman detector, opening with its label.
    """
    if "detector" not in coverage or "nees_torque_mean" not in coverage:
        return ()
    rows = coverage[coverage["detector"].str.startswith("kalman-")]
    lines = []
    for label, mine in rows.groupby("detector", sort=False):
        nominal = 100 * float(mine["nominal_rate"].iloc[0])
        drawn, ideal = (100 * mine[f"outside_k_sigma_rate{s}"].mean() for s in ("", "_ideal"))
        lines.append(
            f"{label}: τ_ext outside ±kσ_τ̂ on {drawn:.2g} % of the samples with the drawn χ* "
            f"({ideal:.2g} % with the true model; nominal {nominal:.2g} %), outside the whole "
            f"threshold on {100 * mine['outside_threshold_rate'].mean():.2g} %; NEES of τ̂ "
            f"{mine['nees_torque_mean'].median():.2g} (ideal "
            f"{mine['nees_torque_mean_ideal'].median():.2g}; 1 when consistent), of the state "
            f"{mine['nees_state_mean'].iloc[0]:.3g} for {mine['nees_state_expected'].iloc[0]:g}; "
            f"innovations white on {100 * mine['innovation_white_fraction'].mean():.0f} % of the "
            f"lags (95 % when white)"
        )
    return tuple(lines)
