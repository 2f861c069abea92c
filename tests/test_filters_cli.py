"""The ``workbench filters`` command: Table I as text and JSON, user filters, bad input."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import pytest

from filters.errors import ConfigError
from workbench.commands import filters as command


def parse(argv: list[str]) -> argparse.Namespace:
    """Parse ``argv`` with a parser holding only this command, as workbench.cli registers it."""
    parser = argparse.ArgumentParser(prog="workbench")
    subparsers = parser.add_subparsers(dest="command")
    command.register(subparsers)
    return parser.parse_args(argv)


def run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    args = parse(argv)
    assert args.handler(args) == 0
    return capsys.readouterr().out


def assert_printed_close(value: float, printed: str) -> None:
    """Check ``value`` rounds to ``printed``: within half a unit of its last printed digit."""
    mantissa, _, exponent = printed.lower().partition("e")
    decimals = len(mantissa.partition(".")[2])
    half_unit = 0.5 * 10.0 ** (int(exponent or 0) - decimals)
    assert abs(value - float(printed)) <= half_unit, (value, printed)


def test_defaults() -> None:
    args = parse(["filters"])
    assert args.ts == 0.001
    assert args.wc == pytest.approx(2 * math.pi * 110, rel=1e-15)
    assert args.config is None and args.json is False and args.handler is command.run


def test_json_reproduces_table_one(capsys: pytest.CaptureFixture[str]) -> None:
    # Reference: Table I at Ts = 1 ms, wc = 2 pi 110. Tolerance: half a unit of the printed
    # digit (see test_filters_noise.test_table_one); closed form vs energy to relative 1e-9.
    document = json.loads(run(["filters", "--json"], capsys))
    assert list(document) == ["D1", "D2"]
    expected = {"D1": ("1.00e5", "1.98e10"), "D2": ("3.55e5", "1.48e11")}
    for name, (velocity, acceleration) in expected.items():
        entry = document[name]
        assert_printed_close(entry["velocity_gain"], velocity)
        assert_printed_close(entry["acceleration_gain"], acceleration)
        assert entry["velocity_closed_form"] == pytest.approx(entry["velocity_gain"], rel=1e-9)
        assert entry["acceleration_closed_form"] == pytest.approx(
            entry["acceleration_gain"], rel=1e-9
        )
    assert document["D1"]["closed_form_equation"] == "(24)"
    assert document["D2"]["closed_form_equation"] == "(25)"


def test_text_table(capsys: pytest.CaptureFixture[str]) -> None:
    out = run(["filters"], capsys)
    lines = out.splitlines()
    assert lines[1].split()[:3] == ["filter", "var_d/var_xi", "var_dd/var_xi"]
    d1 = next(line for line in lines if line.startswith("D1 "))
    d2 = next(line for line in lines if line.startswith("D2 "))
    assert d1.split()[1:3] == ["1.0000e+05", "1.9800e+10"]
    assert d2.split()[1:3] == ["3.5501e+05", "1.4781e+11"]


def test_config_filters_and_options(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    config = tmp_path / "mine.toml"
    config.write_text(
        "[filters.lowpass]\nnum = [100.0, -100.0]\nden = [1.0, -0.9]\n\n"
        "[filters.iir2]\nnum = [30.0, -20.0, -10.0]\nden = [1.0, -0.9, 0.2]\nts = 0.002\n",
        encoding="utf-8",
    )
    document = json.loads(run(["filters", "--json", "--config", str(config)], capsys))
    assert list(document) == ["D1", "D2", "lowpass", "iir2"]
    # lowpass = alpha(1 - z^-1)/(1 - beta z^-1) with alpha = 100, beta = 0.9: (25) gives
    # 2 * 100^2 / 1.9; tolerance: relative 1e-12.
    assert document["lowpass"]["velocity_gain"] == pytest.approx(2e4 / 1.9, rel=1e-12)
    assert document["iir2"]["closed_form_equation"] is None
    assert document["iir2"]["ts"] == 0.002
    text = run(["filters", "--config", str(config), "--ts", "0.002", "--wc", "500"], capsys)
    assert "ts = 0.002 s" in text and "wc = 500 rad/s" in text
    assert any(
        line.startswith("iir2 ") and line.rstrip().endswith("-") for line in text.split("\n")
    )


@pytest.mark.parametrize(
    ("argv", "shown"),
    [
        (["--ts", "0"], "ts = 0.0"),
        (["--ts", "-0.001"], "ts = -0.001"),
        (["--ts", "nan"], "ts = nan"),
        (["--wc", "0"], "omega_c = 0.0"),
        (["--wc", "4000"], "omega_c = 4000.0"),
        (["--wc", "nan"], "omega_c = nan"),
    ],
)
def test_bad_options(argv: list[str], shown: str) -> None:
    args = parse(["filters", *argv])
    with pytest.raises(ConfigError, match=shown):
        args.handler(args)


def test_bad_config_files(tmp_path: Path) -> None:
    ahead = tmp_path / "ahead.toml"
    ahead.write_text("[filters.ahead]\nnum = [1.0]\nden = [0.0, 1.0]\n", encoding="utf-8")
    clash = tmp_path / "clash.toml"
    clash.write_text("[filters.D1]\nnum = [1.0, -1.0]\n", encoding="utf-8")
    cases = [
        (ahead, r"ahead\.toml: \[filters\.ahead\].*not causal"),
        (clash, r"clash\.toml: \[filters\.D1\] is a built-in"),
        (tmp_path / "none.toml", r"none\.toml: cannot read"),
    ]
    for path, shown in cases:
        args = parse(["filters", "--config", str(path)])
        with pytest.raises(ConfigError, match=shown):
            args.handler(args)


def test_through_the_workbench_command_line(capsys: pytest.CaptureFixture[str]) -> None:
    # The real entry point: workbench.cli registers the command; JSON on stdout, status 0.
    from workbench.cli import main

    assert main(["filters", "--json"]) == 0
    document = json.loads(capsys.readouterr().out)
    assert_printed_close(document["D2"]["acceleration_gain"], "1.48e11")
    # A bad value: one line on stderr naming the value, status 2.
    assert main(["filters", "--wc", "-1"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.count("\n") == 1 and "omega_c = -1.0" in captured.err
