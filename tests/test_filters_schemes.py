"""Schemes D1 (11), D2 (12), user filters, configs, and the refusal of bad inputs."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

import filters
from filters import (
    DiscreteFilter,
    backward_difference,
    filter_by_name,
    filter_from_config,
    filtered_derivative,
    filtered_derivative_coefficients,
    fourth_order_backward_difference,
    load_filter_config,
    user_filter,
)
from filters.errors import ConfigError, WorkbenchError

TS = 1e-3
OMEGA_C = 2 * math.pi * 110


def assert_printed_close(value: float, printed: str) -> None:
    """Check ``value`` rounds to ``printed``: within half a unit of its last printed digit."""
    mantissa, _, exponent = printed.lower().partition("e")
    decimals = len(mantissa.partition(".")[2])
    half_unit = 0.5 * 10.0 ** (int(exponent or 0) - decimals)
    assert abs(value - float(printed)) <= half_unit, (value, printed)


def test_filters_package_is_this_repository() -> None:
    # PyPI has an unrelated package named "filters" (design.md): make sure we test ours.
    root = Path(__file__).resolve().parents[1]
    assert Path(filters.__file__).resolve().parent == root / "filters"


def test_d1_coefficients_eq_11() -> None:
    # Reference: (11), G1 = (2 + z^-1 - z^-3 - 2 z^-4)/(10 Ts); tolerance: exact up to 1 ulp.
    d1 = fourth_order_backward_difference(TS)
    assert_allclose(d1.b, np.array([2, 1, 0, -1, -2]) / (10 * TS), rtol=1e-15)
    assert d1.denominator == (1.0,)
    assert d1.is_fir and d1.name == "D1" and d1.ts == TS


def test_d2_coefficients_match_paper_notes() -> None:
    # Reference: paper-notes.md, d ~ 2.8937, alpha ~ 513.65, beta ~ 0.48635 at Ts = 1 ms,
    # wc = 2 pi 110; tolerance: half a unit of the last printed digit.
    coefficients = filtered_derivative_coefficients(TS, omega_c=OMEGA_C)
    assert_printed_close(coefficients.d, "2.8937")
    assert_printed_close(coefficients.alpha, "513.65")
    assert_printed_close(coefficients.beta, "0.48635")
    d2 = filtered_derivative(TS, omega_c=OMEGA_C)
    assert_allclose(d2.b, [coefficients.alpha, -coefficients.alpha], rtol=1e-15)
    assert_allclose(d2.a, [1.0, -coefficients.beta], rtol=1e-15)
    assert_allclose(d2.poles, [coefficients.beta], rtol=1e-12)


def test_backward_difference() -> None:
    # Reference: G = (1 - z^-1)/Ts; tolerance: exact.
    assert backward_difference(TS).numerator == (1 / TS, -1 / TS)


def test_canonical_form_drops_common_delay_and_normalizes() -> None:
    # z^-1 (2 - 2 z^-1) / (z^-1 (2 - z^-1)) is (1 - z^-1)/(1 - 0.5 z^-1); exact in binary.
    filt = user_filter([0.0, 2.0, -2.0, 0.0], [0.0, 2.0, -1.0], ts=TS, name="mine")
    assert filt.numerator == (1.0, -1.0)
    assert filt.denominator == (1.0, -0.5)


def test_numerator_longer_than_denominator_is_causal() -> None:
    filt = user_filter([1.0, 0.5, 0.25, 0.125], [1.0, -0.5], ts=TS)
    assert len(filt.numerator) == 4


def test_power_is_the_cascade() -> None:
    # G^2 coefficients are the self-convolutions; tolerance: exact for these binary values.
    filt = user_filter([1.0, -1.0], [1.0, -0.5], ts=TS, name="g")
    squared = filt.power(2)
    assert squared.numerator == (1.0, -2.0, 1.0)
    assert squared.denominator == (1.0, -1.0, 0.25)
    assert squared.name == "g^2"


@pytest.mark.parametrize("name", ["D1", "D2", "backward"])
def test_filter_by_name(name: str) -> None:
    assert filter_by_name(name, ts=TS).name == name  # type: ignore[arg-type]


def test_filter_from_config_forms() -> None:
    assert filter_from_config("D1", ts=TS) == fourth_order_backward_difference(TS)
    custom = filter_from_config({"num": [1.0, -1.0], "den": [1.0, -0.25], "ts": 0.002}, name="c")
    assert custom.ts == 0.002 and custom.name == "c"
    fir = filter_from_config({"num": [3.0, -3.0]})
    assert fir.denominator == (1.0,)
    d2 = filter_from_config({"scheme": "D2", "wc": 1000.0}, ts=TS, name="D2_1000")
    expected = filtered_derivative(TS, omega_c=1000.0)
    assert d2.numerator == expected.numerator and d2.denominator == expected.denominator


def test_load_filter_config(tmp_path: Path) -> None:
    path = tmp_path / "filters.toml"
    path.write_text(
        "[filters.lowpass]\nnum = [100.0, -100.0]\nden = [1.0, -0.9]\n\n"
        '[filters.fast]\nscheme = "D2"\nwc = 1500.0\nts = 0.0005\n',
        encoding="utf-8",
    )
    loaded = load_filter_config(path, ts=TS)
    assert list(loaded) == ["lowpass", "fast"]
    assert loaded["lowpass"].denominator == (1.0, -0.9)
    assert loaded["fast"].ts == 0.0005


# Bad inputs: each raises the typed error, and the message names the value.


@pytest.mark.parametrize(
    ("ts", "shown"), [(0.0, "ts = 0.0"), (-1e-3, "ts = -0.001"), (math.nan, "ts = nan")]
)
def test_bad_sampling_time(ts: float, shown: str) -> None:
    for build in (fourth_order_backward_difference, backward_difference, filtered_derivative):
        with pytest.raises(ConfigError, match=shown):
            build(ts)


@pytest.mark.parametrize("omega_c", [0.0, -5.0, math.nan, math.pi / TS, 5000.0])
def test_bad_cutoff(omega_c: float) -> None:
    with pytest.raises(ConfigError, match=f"omega_c = {omega_c!r}") as caught:
        filtered_derivative(TS, omega_c=omega_c)
    assert isinstance(caught.value, WorkbenchError) and isinstance(caught.value, ValueError)


def test_unstable_filter_refused() -> None:
    with pytest.raises(ConfigError, match=r"unstable: pole 1\.1 has modulus 1\.1"):
        user_filter([1.0], [1.0, -1.1], ts=TS, name="bad")
    with pytest.raises(ConfigError, match="unstable"):  # an integrator: a pole on the circle
        user_filter([1.0], [1.0, -1.0], ts=TS)
    with pytest.raises(ConfigError, match="unstable"):  # a double pole at z = -1
        user_filter([1.0], [1.0, 2.0, 1.0], ts=TS)


def test_non_causal_filter_refused() -> None:
    # G = 1/z^-1 = z, a one-step look-ahead.
    with pytest.raises(ConfigError, match=r"not causal.*denominator\[0\] = 0\.0"):
        user_filter([1.0], [0.0, 1.0], ts=TS, name="ahead")


@pytest.mark.parametrize(
    ("num", "den", "shown"),
    [
        ([1.0, math.nan], [1.0], r"numerator\[1\] = nan"),
        ([1.0], [1.0, math.inf], r"denominator\[1\] = inf"),
        ([0.0, 0.0], [1.0], "all coefficients are zero"),
        ([], [1.0], "non-empty"),
        (["a"], [1.0], "'a'"),
    ],
)
def test_bad_coefficients(num: list, den: list, shown: str) -> None:
    with pytest.raises(ConfigError, match=shown):
        DiscreteFilter(tuple(num), tuple(den), TS)


def test_bad_config_entries(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="'numerator'"):
        filter_from_config({"numerator": [1.0]}, source="f.toml")
    with pytest.raises(ConfigError, match="'D3'"):
        filter_from_config("D3")
    with pytest.raises(ConfigError, match="either 'num'"):
        filter_from_config({"den": [1.0, 0.5]})
    with pytest.raises(ConfigError, match=r"f\.toml: .*ts = -1"):
        filter_from_config({"num": [1.0, -1.0], "ts": -1}, source="f.toml")
    with pytest.raises(ConfigError, match="cannot read"):
        load_filter_config(tmp_path / "missing.toml")
    broken = tmp_path / "broken.toml"
    broken.write_text("[filters.x\n", encoding="utf-8")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_filter_config(broken)
    empty = tmp_path / "empty.toml"
    empty.write_text("title = 'no filters'\n", encoding="utf-8")
    with pytest.raises(ConfigError, match=r"no \[filters.NAME\] table"):
        load_filter_config(empty)
    unstable = tmp_path / "unstable.toml"
    unstable.write_text("[filters.grow]\nnum = [1.0]\nden = [1.0, -2.0]\n", encoding="utf-8")
    with pytest.raises(ConfigError, match=r"unstable\.toml: \[filters\.grow\].*pole 2"):
        load_filter_config(unstable)
