"""Monitoring a recorded log with the online detector: alarms and signals, chunk by chunk.

:func:`monitor_log` checks the whole log first (:func:`workbench.deploy.log.read_log_chunks`),
so that a bad log is refused before anything is written, then streams it through an
:class:`~workbench.deploy.online.OnlineDetector`, appending each chunk to ``signals.parquet``
(t, r{j}, threshold{j}, alarm{j}) and collecting the alarm episodes per axis into
``alarms.csv`` (axis, onset_s, end_s, peak_abs_r, threshold_at_onset, detector). Memory
follows the chunk, not the log.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from reports.files import write_text_atomic
from workbench.deploy.log import DEFAULT_CHUNK, read_log_chunks
from workbench.deploy.online import OnlineDetector

ALARM_COLUMNS = ("axis", "onset_s", "end_s", "peak_abs_r", "threshold_at_onset", "detector")


@dataclass
class _Episode:
    onset: float
    threshold: float
    peak: float
    last: float


class EpisodeTracker:
    """Alarm episodes per axis, an episode left open at a chunk's end carried to the next.

    Parameters
    ----------
    n : int
        Number of axes.
    detector : str
        The detector's label, a column of every row.
    """

    def __init__(self, n: int, detector: str):
        self.n, self.detector = n, detector
        self.rows: list[dict] = []
        self._open: dict[int, _Episode] = {}

    def add(self, timepts: np.ndarray, residual: np.ndarray, threshold: np.ndarray, alarm):
        """Take the next chunk's alarms.

        Parameters
        ----------
        timepts : numpy.ndarray
            (N,) times (s).
        residual, threshold : numpy.ndarray
            (N, n) r and its threshold (N·m).
        alarm : numpy.ndarray
            (N, n) the alarms.
        """
        count = timepts.size
        for j in range(self.n):
            column = alarm[:, j]
            was_open = j in self._open
            edges = np.diff(np.concatenate([[was_open], column]).astype(np.int8))
            starts = list(np.flatnonzero(edges == 1))
            ends = list(np.flatnonzero(edges == -1))
            if was_open:
                starts.insert(0, 0)
            if column[-1]:
                ends.append(count)
            for begin, end in zip(starts, ends, strict=True):
                self._segment(j, begin, end, timepts, residual[:, j], threshold[:, j])

    def _segment(self, j, begin, end, timepts, residual, threshold) -> None:
        peak = float(np.abs(residual[begin:end]).max()) if end > begin else 0.0
        episode = self._open.pop(j, None)
        if episode is None or begin > 0:
            episode = _Episode(timepts[begin], float(threshold[begin]), peak, timepts[begin])
        episode.peak = max(episode.peak, peak)
        if end > begin:
            episode.last = float(timepts[end - 1])
        if end == timepts.size:
            self._open[j] = episode
        else:
            self._close(j, episode)

    def _close(self, j: int, episode: _Episode) -> None:
        values = (j + 1, episode.onset, episode.last, episode.peak, episode.threshold)
        self.rows.append(dict(zip(ALARM_COLUMNS, (*values, self.detector), strict=True)))

    def frame(self) -> pd.DataFrame:
        """The episodes, those still open at the log's end closed at its last sample.

        Returns
        -------
        pandas.DataFrame
            Columns :data:`ALARM_COLUMNS`, by axis then onset.
        """
        for j in sorted(self._open):
            self._close(j, self._open.pop(j))
        frame = pd.DataFrame(self.rows, columns=list(ALARM_COLUMNS))
        return frame.sort_values(["axis", "onset_s"], kind="stable").reset_index(drop=True)


@dataclass(frozen=True)
class MonitorResult:
    """What monitoring a log found.

    Parameters
    ----------
    samples : int
        Samples of the log.
    duration : float
        Its length (s).
    alarms : pandas.DataFrame
        The alarm episodes (``alarms.csv``).
    peak_ratio : numpy.ndarray
        (n,) max |r|/threshold per axis.
    detector : str
        The detector's label.
    """

    samples: int
    duration: float
    alarms: pd.DataFrame
    peak_ratio: np.ndarray
    detector: str

    def summary(self) -> str:
        """The console summary: the log, the detector, the alarms per axis.

        Returns
        -------
        str
            A few lines.
        """
        lines = [
            f"{self.samples} samples ({self.duration:.3f} s) monitored by {self.detector}: "
            f"{len(self.alarms)} alarm episode(s)"
        ]
        for j, ratio in enumerate(self.peak_ratio, start=1):
            rows = self.alarms[self.alarms["axis"] == j]
            first = f", first at {rows['onset_s'].iloc[0]:.3f} s" if len(rows) else ""
            lines.append(f"  axis {j}: {len(rows)} alarm(s){first}; max |r|/threshold {ratio:.3g}")
        return "\n".join(lines)


def _signals_table(chunk, out, n: int) -> pa.Table:
    columns = {"t": chunk.timepts}
    for name, block in (("r", out.residual), ("threshold", out.threshold), ("alarm", out.alarm)):
        columns |= {f"{name}{j + 1}": block[:, j] for j in range(n)}
    return pa.table(columns)


def monitor_log(
    detector: OnlineDetector, path: str | Path, out_dir: str | Path, *, chunk: int = DEFAULT_CHUNK
) -> MonitorResult:
    """Check a log, then run the detector over it and write ``signals.parquet``, ``alarms.csv``.

    Parameters
    ----------
    detector : OnlineDetector or FMUDetector
        The detector (reset first): the Python one or a detector FMU.
    path : str or pathlib.Path
        The log (CSV or Parquet, :mod:`workbench.deploy.log`).
    out_dir : str or pathlib.Path
        Folder the two files are written to (a staging folder: see
        :func:`reports.folders.staged_output_folder`).
    chunk : int
        Rows per chunk.

    Returns
    -------
    MonitorResult

    Raises
    ------
    DataFileError
        A bad log, before anything is written.
    """
    n, ts = detector.n, detector.ts
    reading = {"n": n, "elastic": detector.elastic, "ts": ts, "chunk": chunk}
    for _ in read_log_chunks(path, **reading):
        pass
    detector.reset()
    tracker = EpisodeTracker(n, detector.label)
    ratio, samples, first, last = np.zeros(n), 0, None, 0.0
    out_dir = Path(out_dir)
    writer = None
    try:
        for part in read_log_chunks(path, **reading):
            out = detector.run(part.q_meas, part.tau_m, part.theta_meas)
            table = _signals_table(part, out, n)
            writer = writer or pq.ParquetWriter(out_dir / "signals.parquet", table.schema)
            writer.write_table(table)
            tracker.add(part.timepts, out.residual, out.threshold, out.alarm)
            with np.errstate(divide="ignore", invalid="ignore"):
                ratio = np.maximum(ratio, np.nanmax(np.abs(out.residual) / out.threshold, axis=0))
            first = part.timepts[0] if first is None else first
            samples, last = samples + part.timepts.size, part.timepts[-1]
    finally:
        if writer is not None:
            writer.close()
    alarms = tracker.frame()
    write_text_atomic(out_dir / "alarms.csv", alarms.to_csv(index=False, lineterminator="\n"))
    return MonitorResult(samples, float(last - first) + ts, alarms, ratio, detector.label)
