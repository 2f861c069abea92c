"""The command line: ``workbench`` and ``python -m workbench`` run the same sub-commands."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from workbench.cli import main


def test_robots_lists_the_catalog(capsys):
    assert main(["robots", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert {row["name"] for row in rows} >= {"tx40", "tx40-elastic", "puma560"}
    assert next(row for row in rows if row["name"] == "tx40-elastic")["elastic"] is True


def test_robots_describes_one_robot_with_its_base_parameters(capsys):
    assert main(["robots", "tx40", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert len(summary["base_parameters"]) == 52
    assert "ZZ1R" in summary["base_parameters"]


def test_bad_robot_file_is_one_line_error_with_status_2(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text('name = "x"\n')
    assert main(["robots", str(path)]) == 2
    error = capsys.readouterr().err.strip()
    assert error.count("\n") == 0 and "bad.toml" in error and "'gravity'" in error


def test_python_dash_m_workbench_is_the_console_script():
    done = subprocess.run(
        [sys.executable, "-m", "workbench", "robots"], capture_output=True, text=True, check=True
    )
    assert "tx40-elastic" in done.stdout


def test_bench_dynamics_prints_figures_and_ratios(capsys):
    """A small run of the benchmark command (its figures are not asserted: speed is reported by
    the benchmark, never tested); the agreement with Pinocchio is (1e-9 N·m)."""
    assert main(["bench", "dynamics", "--samples", "200", "--repeats", "1", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert set(result["us_per_sample"]) == {"compiled", "casadi_map", "pin_loop"}
    assert all(v > 0 for v in result["ratio_pin_loop_over_compiled"].values())
    assert result["max_abs_difference"]["inverse_dynamics_vs_pin"] < 1e-9
    assert main(["bench", "dynamics", "--samples", "200", "--repeats", "1"]) == 0
    last = capsys.readouterr().out.splitlines()[-1]  # the machine's load (workbench.bench.machine)
    assert last.startswith(f"machine: {result['machine']['cores']} cores")


def test_bench_envelopes_and_observer_print_their_figures(capsys):
    """Small runs of the two benchmarks (figures reported, not asserted: speed is never tested)."""
    assert main(["bench", "envelopes", "--no-campaign", "--repeats", "1", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["envelopes_ms"] > 0 and result["samples"] == 10_000
    machine = result["machine"]  # the load beside the figures (workbench.bench.machine)
    assert machine["cores"] >= 1 and machine["wall_s"] > 0
    assert main(["bench", "observer", "--repeats", "1", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["observer_ms"] > 0 and result["direct_ms"] > 0 and result["phi_speedup"] > 0


def test_the_study_line_of_bench_envelopes_states_its_warm_up_and_every_ratio():
    """Reference: the given figures, printed as given (the line a user reads beside the JSON)."""
    from workbench.bench.envelopes import format_envelopes_benchmark

    result = {
        "robot": "tx40", "samples": 10_000, "envelopes_ms": 18.0, "envelopes_target_ms": 50.0,
        "residual_analysis_ms": 20.0, "campaign_configurations": 8, "campaign_observer_runs": 12,
        "campaign_warm_up_s": 4.3, "campaign_s": 3.2, "campaign_over_cosimulation": 2.91,
        "cosimulation_s": 1.1, "cosimulation_in_study_s": 1.2,
        "campaign_ratios": [2.91, 3.1, 2.5], "campaign_target_ratio": 3.0,
        "met": {"envelopes": True, "campaign": True},
    }  # fmt: skip
    line = format_envelopes_benchmark(result).splitlines()[1]
    assert "3.2 s, 2.91 times its co-simulations' 1.1 s alone" in line
    assert "the median of 2.91/3.10/2.50 after a first study of 4.3 s not timed" in line
    assert line.endswith("(target ≤ 3×: met)")


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["kalman", "--repeats", "0"], "--repeats: expected a whole number > 0, got '0'"),
        (["dynamics", "--samples", "2.5"], "--samples: expected a whole number > 0, got '2.5'"),
        (["cosim", "--duration", "nan"], "--duration: expected a number > 0, got 'nan'"),
        (["detector", "--log-seconds", "-1"], "--log-seconds: expected a number ≥ 0, got '-1'"),
    ],
)
def test_bench_options_out_of_range_are_refused_naming_them(arguments, message, capsys):
    """A benchmark option that is no finite number above zero (≥ 0 for --log-seconds) exits 2
    with argparse's one line naming the option and the value, before anything is measured."""
    with pytest.raises(SystemExit) as stopped:
        main(["bench", *arguments])
    assert stopped.value.code == 2
    assert message in capsys.readouterr().err
