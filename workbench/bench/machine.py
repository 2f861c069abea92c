"""What else the machine did while a benchmark ran: the host's steal and the other processes.

On a virtual machine the host may run other guests on the same physical cores: the time it takes
from this guest's cores is its *steal* (the 8th field of ``cpu`` in ``/proc/stat``). A benchmark
that keeps both cores busy loses to it more than one that keeps one core busy, so a ratio of a
parallel run to a serial one moves with it; other processes of this machine do the same. Each
benchmark's figures are printed with these shares measured over its own run, so that a reader
can tell a slow machine from a busy one.
"""

from __future__ import annotations

import os
import platform
import resource
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

PROC_STAT = Path("/proc/stat")
PROC_CPUINFO = Path("/proc/cpuinfo")

BUSY_SHARE = 0.05
"""Above this share of the cores' time stolen by the host or used by other processes, the
figures are marked as measured on a busy machine."""

SHORTEST_SPAN = 1.0
"""Seconds of the cores' time below which a span is not judged busy: ``/proc/stat`` counts in
ticks of 10 ms, so on a shorter span one tick is already several percent."""


@dataclass(frozen=True)
class CpuTimes:
    """The machine's cores' cumulated time, from the ``cpu`` line of ``/proc/stat``.

    Parameters
    ----------
    total : float
        Every state's time summed, over all cores (s); guest time is inside user time.
    idle : float
        Idle and waiting-for-I/O time (s).
    steal : float
        Time the host gave to other guests while this one wanted to run (s).
    """

    total: float
    idle: float
    steal: float


def parse_cpu_line(text: str, ticks_per_second: float) -> CpuTimes | None:
    """The aggregate ``cpu`` line of a ``/proc/stat`` text, in seconds.

    Parameters
    ----------
    text : str
        The file's contents.
    ticks_per_second : float
        ``os.sysconf("SC_CLK_TCK")``.

    Returns
    -------
    CpuTimes or None
        None when the text has no such line or the line has fewer than the 8 fields up to
        steal (a kernel without steal accounting).
    """
    for line in text.splitlines():
        fields = line.split()
        if fields and fields[0] == "cpu":
            values = [float(value) / ticks_per_second for value in fields[1:9]]
            if len(values) < 8:
                return None
            user, nice, system, idle, iowait, irq, softirq, steal = values
            total = user + nice + system + idle + iowait + irq + softirq + steal
            return CpuTimes(total=total, idle=idle + iowait, steal=steal)
    return None


def _cpu_times() -> CpuTimes | None:
    try:
        text = PROC_STAT.read_text()
    except OSError:
        return None
    return parse_cpu_line(text, os.sysconf("SC_CLK_TCK"))


def _own_seconds() -> float:
    """CPU time of this process and of its children waited for (s): a child still running, or
    not yet waited for, when the span ends counts among the other processes."""
    usages = (resource.getrusage(who) for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN))
    return sum(usage.ru_utime + usage.ru_stime for usage in usages)


def processor_name() -> str:
    """The processor's model, as ``/proc/cpuinfo`` names it (else what :mod:`platform` says).

    Returns
    -------
    str
    """
    name = platform.processor() or platform.machine()
    try:
        lines = PROC_CPUINFO.read_text(encoding="utf-8").splitlines()
        name = next(line.split(":", 1)[1].strip() for line in lines if "model name" in line)
    except (OSError, StopIteration):
        pass
    return name


@dataclass
class MachineLoad:
    """The shares of the machine's cores' time during a measured span (filled at its end).

    Parameters
    ----------
    cores : int
        Cores of the machine, which the ``cpu`` line of ``/proc/stat`` sums.
    processor : str
        The processor's model (:func:`processor_name`).
    wall_s : float
        The span's wall time (s).
    steal_share : float or None
        Share of the cores' time the host took (None where ``/proc/stat`` has no steal).
    others_share : float or None
        Share of the cores' time other processes of this machine used.
    core_seconds : float
        The cores' time the span lasted (s): its wall time times the cores, as ticked.
    """

    cores: int = field(default_factory=lambda: os.cpu_count() or 1)
    processor: str = field(default_factory=processor_name)
    wall_s: float = 0.0
    steal_share: float | None = None
    others_share: float | None = None
    core_seconds: float = 0.0

    @property
    def busy(self) -> bool:
        """Whether the host or other processes took more than :data:`BUSY_SHARE` of the span.

        Spans shorter than :data:`SHORTEST_SPAN` of the cores' time are not judged.
        """
        shares = (self.steal_share or 0.0, self.others_share or 0.0)
        return self.core_seconds >= SHORTEST_SPAN and any(s > BUSY_SHARE for s in shares)

    def to_dict(self) -> dict:
        """The JSON form: ``cores``, ``processor``, ``wall_s``, the two shares and ``busy``.

        Returns
        -------
        dict
        """
        return {
            "cores": self.cores,
            "processor": self.processor,
            "wall_s": self.wall_s,
            "steal_share": self.steal_share,
            "others_share": self.others_share,
            "busy": self.busy,
        }

    def line(self) -> str:
        """One line for the figures' text.

        Returns
        -------
        str
        """
        if self.steal_share is None:
            return f"machine: {self.cores} cores, {self.processor} (no steal accounting)"
        text = (
            f"machine: {self.cores} cores, {self.processor}; during the run the host took "
            f"{100 * self.steal_share:.0f} % of their time (steal), other processes "
            f"{100 * self.others_share:.0f} %"
        )
        if self.busy:
            text += (
                " — measured on a busy machine: parallel work loses more to it than serial "
                "work, so its ratios are worse than on an idle one"
            )
        return text


@contextmanager
def machine_load() -> Iterator[MachineLoad]:
    """Measure the machine's load over the ``with`` block.

    Yields
    ------
    MachineLoad
        Filled when the block ends (also when it raises).
    """
    load = MachineLoad()
    start, own, began = _cpu_times(), _own_seconds(), time.perf_counter()
    try:
        yield load
    finally:
        end = _cpu_times()
        load.wall_s = time.perf_counter() - began
        if start is not None and end is not None:
            total = end.total - start.total
            load.core_seconds = total
            if total > 0:
                busy = total - (end.idle - start.idle) - (end.steal - start.steal)
                others = busy - (_own_seconds() - own)
                load.steal_share = (end.steal - start.steal) / total
                load.others_share = min(max(others / total, 0.0), 1.0)
