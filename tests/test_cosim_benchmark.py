"""``workbench bench cosim`` runs and reports its figures (speed is not asserted here: the
targets are checked by the benchmark itself, on a quiet machine)."""

from __future__ import annotations

import json

from workbench.bench.cosim import benchmark_cosim, format_cosim_benchmark
from workbench.cli import main


def test_cosim_benchmark_reports_every_figure(capsys):
    result = benchmark_cosim(duration=0.2, repeats=1)
    assert result["steps"] == 200
    for key in ("closed_loop_steps_per_s", "fmu_do_step_us", "fmpy_simulate_fmu_steps_per_s"):
        assert result[key] > 0
    assert set(result["targets"]) == {
        "at_least_50000_steps_per_s",
        "within_2.5x_of_do_step",
        "faster_than_simulate_fmu",
    }
    assert "closed loop" in format_cosim_benchmark(result)
    assert main(["bench", "cosim", "--json", "--duration", "0.1", "--repeats", "1"]) == 0
    assert json.loads(capsys.readouterr().out)["steps"] == 100
