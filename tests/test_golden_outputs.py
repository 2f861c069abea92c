"""Every table that ``workbench study``, ``campaign`` and ``identify`` write stays bit-identical.

Reference: the tables in ``tests/golden/expected/``, written by the same commands on the same
configurations (``tests/golden/*.toml``) before the workbench was reorganized, and regenerated
only by a change meant to change the numbers (``tests/golden/regenerate.py``).

Tolerance: none (byte-for-byte; floats are written with 17 significant digits, so equal text is
equal bits) in the environment the tables were recorded in (``fingerprint.json``: library
versions, compiler, BLAS kernel). In another environment the last bits may move: floats are then
compared to 1e-6 relative (an algorithmic change moves them by far more) and counts to ±1.

The identification is the exception: its excitation optimization (IPOPT) follows another path
from the first differing bit (measured: an AMD EPYC machine with OpenBLAS's Haswell kernel
against the recorded SkylakeX one gave a trajectory whose σ differ up to 2.2× and estimates up to
2σ apart), so in another environment it is another experiment. There the test checks what does
not depend on the path: the same base parameters with the same true values (to 1e-9 relative),
and an estimate consistent with its own covariance, Σ (δχ_i/σ_i)² inside the two-sided 99.9 %
band of χ²(n_b).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from workbench.cli import main

GOLDEN = Path(__file__).resolve().parent / "golden"
sys.path.insert(0, str(GOLDEN))
import regenerate  # noqa: E402

pytestmark = pytest.mark.slow
SAME_ENVIRONMENT = json.loads((GOLDEN / "fingerprint.json").read_text()) == regenerate.fingerprint()


@pytest.fixture(scope="module")
def produced(tmp_path_factory):
    out = tmp_path_factory.mktemp("golden")
    with pytest.MonkeyPatch.context() as patch:
        patch.chdir(GOLDEN)
        for name, arguments in regenerate.COMMANDS.items():
            assert main([*arguments, "--out", str(out / name)]) == 0
    return out


def _assert_frames_close(actual: pd.DataFrame, expected: pd.DataFrame) -> None:
    assert list(actual.columns) == list(expected.columns)
    assert len(actual) == len(expected)
    for column in expected.columns:
        a, e = actual[column].to_numpy(), expected[column].to_numpy()
        if expected[column].dtype.kind == "f":
            np.testing.assert_allclose(a, e, rtol=1e-6, atol=1e-12, err_msg=column)
        elif expected[column].dtype.kind in "iu":
            np.testing.assert_allclose(a, e, rtol=0, atol=1, err_msg=column)
        else:
            assert list(a) == list(e), column


def _assert_estimates_consistent(actual_path: Path, expected_path: Path) -> None:
    """Same parameters and truths; δχ/σ of the new estimate inside χ²(n_b)'s 99.9 % band."""
    from scipy import stats

    if actual_path.suffix == ".json":
        actual, expected = (json.loads(p.read_text()) for p in (actual_path, expected_path))
        assert actual["names"] == expected["names"]
        np.testing.assert_allclose(
            actual["true_values"], expected["true_values"], rtol=1e-9, atol=1e-12
        )
        return
    actual, expected = pd.read_csv(actual_path), pd.read_csv(expected_path)
    assert list(actual["parameter"]) == list(expected["parameter"])
    np.testing.assert_allclose(actual["true_value"], expected["true_value"], rtol=1e-9, atol=1e-12)
    statistic = float(((actual["error"] / actual["std"]) ** 2).sum())
    low, high = stats.chi2.ppf([0.0005, 0.9995], len(actual))
    assert low < statistic < high, (statistic, low, high)


@pytest.mark.parametrize("name", list(regenerate.COMMANDS))
def test_tables_are_those_recorded(produced, name):
    expected_files = regenerate.tables(GOLDEN / "expected" / name)
    assert expected_files, f"no golden tables for {name}"
    assert regenerate.tables(produced / name) == expected_files
    for relative in expected_files:
        actual_path, expected_path = (
            produced / name / relative,
            GOLDEN / "expected" / name / relative,
        )
        if SAME_ENVIRONMENT:
            assert actual_path.read_bytes() == expected_path.read_bytes(), f"{name}/{relative}"
        elif name == "identify":
            _assert_estimates_consistent(actual_path, expected_path)
        elif relative.suffix == ".csv":
            _assert_frames_close(pd.read_csv(actual_path), pd.read_csv(expected_path))
        else:
            actual, expected = (json.loads(p.read_text()) for p in (actual_path, expected_path))
            assert actual.keys() == expected.keys()
            for key in ("values", "covariance", "true_values"):
                np.testing.assert_allclose(actual[key], expected[key], rtol=1e-6, err_msg=key)
