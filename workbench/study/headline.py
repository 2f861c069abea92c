"""The answer first: per axis, what each detector makes of the collision scenario.

The same table and the same words open the report and end the console output of ``workbench
run`` and ``workbench study``: one row per axis, a column group per detector (threshold at the
collision, minimum detectable amplitude, detected, delay, false alarms), the best detector per
axis, and the sentence that names the configuration the rows describe.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass

import pandas as pd

from workbench.study.config import StudyConfig
from workbench.study.verdicts import best_per_axis

LEGEND = (
    "collision: its amplitude (N·m), where the axes' differ; thr: the threshold at the "
    "collision's first sample (N·m); min: the minimum detectable amplitude (N·m), the "
    "threshold's median over the collision's window (divided by the lag's reach within it for "
    "the observer and the Kalman filter); hit: detected, with the delay; "
    "FA: false alarms outside the collisions; best: of the detectors without a false alarm on "
    "the collision-free run, the one with the smallest min (of all of them where each has one): "
    "the smallest collision it is sure to see, as the findings rank them."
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
        One row per axis (index ``axis``); columns ``("collision", "N·m")`` where the axes'
        amplitudes differ, (detector, metric) and ``("best", "")``, as text (three significant
        digits; the collision table keeps full precision).
    """

    context: str
    note: str | None
    table: pd.DataFrame

    def text(self, *, width: int | None = None) -> str:
        """The headline as console text: the sentences, then the table, then its legend.

        A table wider than ``width`` is split into blocks of whole detector groups, each block
        repeating the axis column (the best detector ends the last block).

        Parameters
        ----------
        width : int, optional
            Characters per line; the terminal's width by default (100 when not a terminal).

        Returns
        -------
        str
        """
        width = width or shutil.get_terminal_size((100, 24)).columns
        lines = [self.context]
        if self.note:
            lines.append(self.note)
        blocks = [_block_text(self.table, block) for block in _blocks(self.table, width)]
        return "\n".join([*lines, "\n\n".join(blocks), LEGEND])


GAP = "  "
"""Between two columns of the console table."""


def _column_widths(table: pd.DataFrame) -> dict[tuple[str, str], int]:
    return {
        column: max(len(column[1]), *(len(cell) for cell in table[column]))
        for column in table.columns
    }


def _group_width(table: pd.DataFrame, group: str, widths) -> int:
    inner = [widths[c] for c in table.columns if c[0] == group]
    return max(len(group), sum(inner) + len(GAP) * (len(inner) - 1))


def _blocks(table: pd.DataFrame, width: int) -> list[list[str]]:
    """Whole column groups per block, each at most ``width`` wide (one group at least; the best
    detector's column stays with the last group)."""
    widths = _column_widths(table)
    groups = list(dict.fromkeys(c[0] for c in table.columns))
    start = max(len(str(table.index.name)), *(len(str(a)) for a in table.index))
    blocks: list[list[str]] = [[]]
    used = start
    for group in groups:
        need = len(GAP) + _group_width(table, group, widths)
        if blocks[-1] and used + need > width and group != "best":  # best ends the last block
            blocks.append([])
            used = start
        blocks[-1].append(group)
        used += need
    return blocks


def _block_text(table: pd.DataFrame, groups: list[str]) -> str:
    """One block of the console table: group names, metric names, one line per axis."""
    widths = _column_widths(table)
    first = max(len(str(table.index.name)), *(len(str(a)) for a in table.index))
    top = [str(table.index.name).ljust(first)]
    sub = [" " * first]
    rows = [[str(axis).ljust(first)] for axis in table.index]
    for group in groups:
        columns = [c for c in table.columns if c[0] == group]
        span = _group_width(table, group, widths)
        top.append(group.center(span) if group != "best" else group.ljust(span))
        cells = GAP.join(c[1].rjust(widths[c]) for c in columns)
        sub.append(cells.rjust(span))
        for row, (_, values) in zip(rows, table[columns].iterrows(), strict=True):
            text = GAP.join(str(v).rjust(widths[c]) for c, v in zip(columns, values, strict=True))
            row.append(text.rjust(span) if group != "best" else text.strip().ljust(span))
    lines = [GAP.join(top), GAP.join(sub), *(GAP.join(row) for row in rows)]
    return "\n".join(line.rstrip() for line in lines)


def headline(
    config: StudyConfig,
    collision: pd.DataFrame,
    *,
    robot: str,
    comparison: pd.DataFrame | None = None,
) -> Headline:
    """The verdict table of a study's collision rows.

    Parameters
    ----------
    config : StudyConfig
        The study (its ``[study.collision]`` scenario, robot, plant and uncertainties).
    collision : pandas.DataFrame
        The study's collision table: one row per detector and axis.
    robot : str
        The robot's name.
    comparison : pandas.DataFrame, optional
        The head-to-head table: where given, the best detector of an axis is the findings'
        (the smallest minimum detectable amplitude without false alarms on the collision-free
        run, :func:`workbench.study.verdicts.best_per_axis`).

    Returns
    -------
    Headline
    """
    axes = pd.Index(sorted(set(collision["axis"])), name="axis")
    amplitudes = [float(collision[collision["axis"] == axis]["amplitude"].iloc[0]) for axis in axes]
    columns = {}
    if len(set(amplitudes)) > 1:  # per-axis defaults: say which collision each row is
        columns[("collision", "N·m")] = [f"{a:.3g}" for a in amplitudes]
    for detector in dict.fromkeys(collision["detector"]):
        rows = collision[collision["detector"] == detector].set_index("axis").reindex(axes)
        columns[(detector, "thr")] = [f"{v:.3g}" for v in rows["threshold_at_collision"]]
        columns[(detector, "min")] = [f"{v:.3g}" for v in rows["min_detectable"]]
        columns[(detector, "hit")] = [
            f"{1e3 * delay:.0f} ms" if hit else "no"
            for hit, delay in zip(rows["detected"], rows["delay_s"], strict=True)
        ]
        columns[(detector, "FA")] = [str(int(v)) for v in rows["false_alarms"]]
    columns[("best", "")] = _best_per_axis(collision, comparison, axes)
    table = pd.DataFrame(columns, index=axes)
    return Headline(context=_context(config, robot, amplitudes), note=_note(config), table=table)


def _best_per_axis(collision: pd.DataFrame, comparison: pd.DataFrame | None, axes) -> list[str]:
    """Per axis, the detector with the smallest minimum detectable amplitude among those
    without false alarms (all of them where every one has some): on the collision-free run
    when the comparison is given (the findings' ranking), else on the collision run."""
    if comparison is None:
        table, alarms = collision, "false_alarms"
    else:
        own = comparison["sweep"] == "none" if "sweep" in comparison else slice(None)
        table, alarms = comparison[own], "false_alarms_free"
    best = best_per_axis(table, "min_detectable", alarms).set_index("axis")["detector"]
    return [str(best[axis]) for axis in axes]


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
