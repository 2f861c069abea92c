"""The machine's load beside a benchmark's figures (:mod:`workbench.bench.machine`).

Reference: proc(5)'s ``cpu`` line of ``/proc/stat`` (user, nice, system, idle, iowait, irq,
softirq, steal, … in clock ticks), on texts written here; the shares of a measured span are
checked for their range only (the machine's other work is not this test's to know).
Tolerance: 1e-12 on the parsed seconds.
"""

from __future__ import annotations

import pytest

from workbench.bench import machine
from workbench.bench.machine import MachineLoad, machine_load, parse_cpu_line

STAT = """cpu  1000 20 300 5000 80 0 10 590 0 0
cpu0 500 10 150 2500 40 0 5 295 0 0
intr 12345
"""


def test_the_cpu_line_is_read_in_seconds():
    times = parse_cpu_line(STAT, 100.0)
    assert times.total == pytest.approx(70.0, abs=1e-12)  # 7000 ticks up to steal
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


def test_without_proc_stat_the_shares_are_unknown(monkeypatch, tmp_path):
    monkeypatch.setattr(machine, "PROC_STAT", tmp_path / "absent")
    with machine_load() as load:
        pass
    assert load.steal_share is None and load.others_share is None and not load.busy
    assert "no steal accounting" in load.line()


def test_a_busy_machine_is_named_beside_the_figures():
    quiet = MachineLoad(cores=2, wall_s=1.0, steal_share=0.01, others_share=0.02)
    stolen = MachineLoad(cores=2, wall_s=1.0, steal_share=0.25, others_share=0.0)
    shared = MachineLoad(cores=2, wall_s=1.0, steal_share=0.0, others_share=0.4)
    assert not quiet.busy and "busy machine" not in quiet.line()
    assert stolen.busy and "took 25 % of their time (steal)" in stolen.line()
    assert shared.busy and "other processes 40 %" in shared.line()
    assert stolen.to_dict() == {
        "cores": 2, "wall_s": 1.0, "steal_share": 0.25, "others_share": 0.0, "busy": True,
    }  # fmt: skip
