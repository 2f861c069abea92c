"""The answer first: per axis, what each detector makes of the collision scenario.

The same table and the same words open the report and end the console output of ``workbench
run`` and ``workbench study``: one row per axis, a column group per detector (threshold at the
collision, minimum detectable amplitude, detected, delay, false alarms), the best detector per
axis, and the sentence that names the configuration the rows describe.
"""

from __future__ import annotations

from dataclasses import dataclass

import pandas as pd

from workbench.study.config import StudyConfig

LEGEND = (
    "thr: the threshold at the collision (N·m); min: the smallest collision flagged on every "
    "sample of its window, the minimum detectable amplitude (N·m); hit: detected, with the delay; "
    "FA: false alarms outside the collisions; best: of the detectors that flag the collision "
    "without a false alarm, the one with the smallest min (else the smallest min)."
)
"""The verdict table's headings, spelled out under it."""


@dataclass(frozen=True)
class Headline:
    """The verdict table of the collision scenario and the sentences that frame it.

    Parameters
    ----------
    context : str
        What the rows describe: robot, plant, trajectory, uncertainty, filter, collisions.
    note : str or None
        A warning when the scenario's uncertainty is not among the study's uncertainties.
    table : pandas.DataFrame
        One row per axis (index ``axis``); columns (detector, metric) and ``("best", "")``,
        as text (three significant digits; the collision table keeps full precision).
    """

    context: str
    note: str | None
    table: pd.DataFrame

    def text(self) -> str:
        """The headline as console text: the sentences, then the table.

        Returns
        -------
        str
        """
        with pd.option_context("display.width", 250, "display.max_columns", None):
            table = self.table.to_string()
        lines = [self.context]
        if self.note:
            lines.append(self.note)
        return "\n".join([*lines, table, LEGEND])


def headline(config: StudyConfig, collision: pd.DataFrame, *, robot: str) -> Headline:
    """The verdict table of a study's collision rows.

    Parameters
    ----------
    config : StudyConfig
        The study (its ``[study.collision]`` scenario, robot, plant and uncertainties).
    collision : pandas.DataFrame
        The study's collision table: one row per detector and axis.
    robot : str
        The robot's name.

    Returns
    -------
    Headline
    """
    axes = pd.Index(sorted(set(collision["axis"])), name="axis")
    columns = {}
    for detector in dict.fromkeys(collision["detector"]):
        rows = collision[collision["detector"] == detector].set_index("axis").reindex(axes)
        columns[(detector, "thr")] = [f"{v:.3g}" for v in rows["threshold_at_collision"]]
        columns[(detector, "min")] = [f"{v:.3g}" for v in rows["min_detectable"]]
        columns[(detector, "hit")] = [
            f"{1e3 * delay:.0f} ms" if hit else "no"
            for hit, delay in zip(rows["detected"], rows["delay_s"], strict=True)
        ]
        columns[(detector, "FA")] = [str(int(v)) for v in rows["false_alarms"]]
    columns[("best", "")] = [_best(collision[collision["axis"] == axis]) for axis in axes]
    table = pd.DataFrame(columns, index=axes)
    amplitudes = [float(collision[collision["axis"] == axis]["amplitude"].iloc[0]) for axis in axes]
    return Headline(context=_context(config, robot, amplitudes), note=_note(config), table=table)


def _best(rows: pd.DataFrame) -> str:
    """The detector of an axis that flags without false alarm at the smallest amplitude."""
    clean = rows[rows["detected"].astype(bool) & (rows["false_alarms"] == 0)]
    pool = clean if len(clean) else rows
    return str(pool.loc[pool["min_detectable"].idxmin(), "detector"])


def _amplitude(configured: float | None, amplitudes: list[float]) -> str:
    """The collision amplitude in words: one value, or the range of the per-axis defaults."""
    if configured is not None or len(set(amplitudes)) == 1:
        return f"{amplitudes[0]:g} N·m"
    return f"{min(amplitudes):g}–{max(amplitudes):g} N·m (2 % of tau_max where below 1 N·m)"


def _context(config: StudyConfig, robot: str, amplitudes: list[float]) -> str:
    """The sentence naming what the verdict rows describe."""
    scenario = config.collision
    plant = f"the plant FMU {config.fmu}" if config.fmu else "the built-in plant FMU"
    return (
        f"Collision scenario on {robot} ({config.model} model, {plant}): "
        f"{_amplitude(scenario.amplitude, amplitudes)} for {scenario.duration:g} s on each "
        f"axis in turn from "
        f"t = {scenario.first:g} s every {scenario.spacing:g} s, on trajectory "
        f"{scenario.trajectory} with uncertainty {scenario.uncertainty} and filter "
        f"{scenario.differentiation} [{scenario.trajectory}, {scenario.uncertainty}, "
        f"{scenario.differentiation}]; every detector runs on the same co-simulated data."
    )


def _note(config: StudyConfig) -> str | None:
    """A warning when the scenario's uncertainty is not one the user listed."""
    scenario = config.collision
    if scenario.uncertainty in config.uncertainties:
        return None
    listed = ", ".join(config.uncertainties)
    return (
        f"Note: the collision scenario uses the uncertainty {scenario.uncertainty}, not the "
        f"ones the study lists ({listed}); set [study.collision] uncertainty to change it."
    )
