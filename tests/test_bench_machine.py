"""The machine's load beside a benchmark's figures (:mod:`workbench.bench.machine`).

Reference: proc(5)'s ``cpu`` line of ``/proc/stat`` (user, nice, system, idle, iowait, irq,
softirq, steal, then guest and guest_nice, which user and nice already hold; clock ticks), on
texts written here, and shares worked out by hand from given readings; a span measured on this
machine is checked for its range only (the machine's other work is not this test's to know).
Tolerance: 1e-12 on the seconds and shares.
"""

from __future__ import annotations

import platform

import pytest

from workbench.bench import machine
from workbench.bench.machine import CpuTimes, MachineLoad, machine_load, parse_cpu_line

STAT = """cpu  1000 20 300 5000 80 0 10 590 40 7
cpu0 500 10 150 2500 40 0 5 295 20 3
intr 12345
"""


def test_the_cpu_line_is_read_in_seconds():
    times = parse_cpu_line(STAT, 100.0)
    assert times.total == pytest.approx(70.0, abs=1e-12)  # 7000 ticks up to steal (guest: in user)
    assert times.idle == pytest.approx(50.8, abs=1e-12)  # idle and iowait
    assert times.steal == pytest.approx(5.9, abs=1e-12)


@pytest.mark.parametrize("text", ["intr 1\n", "cpu  1 2 3 4 5 6 7\n"], ids=["no cpu", "no steal"])
def test_a_text_without_steal_accounting_gives_nothing(text):
    assert parse_cpu_line(text, 100.0) is None


def test_a_measured_span_gives_shares_of_the_cores_time():
    with machine_load() as load:
        sum(i * i for i in range(200_000))  # some work of this process
    assert load.wall_s > 0 and load.cores >= 1
    if load.steal_share is not None:  # Linux with steal accounting
        assert 0.0 <= load.steal_share <= 1.0
        assert 0.0 <= load.others_share <= 1.0


def test_the_shares_are_those_of_the_span(monkeypatch):
    """Start and end readings given: 20 s of the cores' time, 3 s stolen, 8 s idle, 8 s this
    process's own, so 1 s other processes'."""
    readings = iter([CpuTimes(100.0, 50.0, 5.0), CpuTimes(120.0, 58.0, 8.0)])
    own = iter([1.0, 9.0])
    monkeypatch.setattr(machine, "_cpu_times", lambda: next(readings))
    monkeypatch.setattr(machine, "_own_seconds", lambda: next(own))
    with machine_load() as load:
        pass
    assert load.core_seconds == 20.0
    assert load.steal_share == pytest.approx(0.15, abs=1e-12)
    assert load.others_share == pytest.approx(0.05, abs=1e-12)
    assert load.busy


def test_a_span_too_short_to_tick_is_not_judged_busy(monkeypatch):
    readings = iter([CpuTimes(100.0, 50.0, 5.0), CpuTimes(100.5, 50.0, 5.25)])  # half stolen
    monkeypatch.setattr(machine, "_cpu_times", lambda: next(readings))
    with machine_load() as load:
        pass
    assert load.steal_share == pytest.approx(0.5, abs=1e-12) and not load.busy


def test_without_proc_stat_the_shares_are_unknown(monkeypatch, tmp_path):
    monkeypatch.setattr(machine, "PROC_STAT", tmp_path / "absent")
    with machine_load() as load:
        pass
    assert load.steal_share is None and load.others_share is None and not load.busy
    assert "no steal accounting" in load.line()


def test_a_busy_machine_is_named_beside_the_figures():
    span = {"cores": 2, "processor": "Some CPU 9000", "wall_s": 1.0, "core_seconds": 2.0}
    quiet = MachineLoad(**span, steal_share=0.01, others_share=0.02)
    stolen = MachineLoad(**span, steal_share=0.25, others_share=0.0)
    shared = MachineLoad(**span, steal_share=0.0, others_share=0.4)
    assert not quiet.busy and "busy machine" not in quiet.line()
    assert stolen.busy and "took 25 % of their time (steal)" in stolen.line()
    assert shared.busy and "other processes 40 %" in shared.line()
    assert quiet.line().startswith("machine: 2 cores, Some CPU 9000; during the run")
    assert stolen.to_dict() == {
        "cores": 2, "processor": "Some CPU 9000", "wall_s": 1.0, "steal_share": 0.25,
        "others_share": 0.0, "busy": True,
    }  # fmt: skip


def test_the_processor_is_read_from_proc_cpuinfo(monkeypatch, tmp_path):
    """Reference: a ``/proc/cpuinfo`` written here; without one, :mod:`platform`'s name."""
    info = tmp_path / "cpuinfo"
    info.write_text("processor\t: 0\nmodel name\t: Some CPU 9000 @ 2.0GHz\n")
    monkeypatch.setattr(machine, "PROC_CPUINFO", info)
    assert machine.processor_name() == "Some CPU 9000 @ 2.0GHz"
    monkeypatch.setattr(machine, "PROC_CPUINFO", tmp_path / "absent")
    assert machine.processor_name() == (platform.processor() or platform.machine())
