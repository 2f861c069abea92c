"""``workbench identify`` and its ``[identify]`` configuration table."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from filters.errors import ConfigError
from workbench.cli import main
from workbench.identify.config import load_identify_config

SMALL_CONFIG = """
[identify]
harmonics = 3
duration = 10
max_iterations = 20
torque_noise = 0.5
method = "ols"

[identify.conditioning]
decimation = 10
settle_time = 0.1
"""


def test_identify_writes_the_estimate_files_and_prints_the_table(tmp_path, capsys):
    config = tmp_path / "identify.toml"
    config.write_text(SMALL_CONFIG)
    out = tmp_path / "out"
    assert main(["identify", str(config), "--out", str(out), "--seed", "2"]) == 0
    captured = capsys.readouterr()
    assert "ZZ1R" in captured.out and "percent_std" in captured.out
    assert "true_value" in captured.out and "OLS" in captured.out
    assert "co-simulation (" in captured.err  # progress: one line per stage, off a terminal
    estimate = json.loads((out / "estimate.json").read_text())
    assert estimate["method"] == "ols" and estimate["metadata"]["seed"] == 2
    table = pd.read_csv(out / "estimate.csv")
    assert list(table.columns) == [
        "parameter",
        "value",
        "std",
        "percent_std",
        "true_value",
        "error",
    ]
    assert list(table["parameter"]) == estimate["names"]
    assert not list(out.glob(".*"))  # atomic writes left no temporary file


def test_unknown_key_is_refused_with_its_path(tmp_path):
    config = tmp_path / "bad.toml"
    config.write_text("[identify]\nharmonics = 3\n[identify.conditioning]\ncutoff = 20\n")
    message = r"bad\.toml: unknown key identify\.conditioning\.cutoff; accepted keys are position"
    with pytest.raises(ConfigError, match=message):
        load_identify_config(config)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("harmonics = 2.5", r"identify\.harmonics = 2\.5 must be an integer"),
        ("method = 'lsq'", r"identify\.method = 'lsq': 'lsq' is not one of 'ols', 'wls'"),
        ("duration = -1", r"identify\.duration = -1 must be > 0"),
        ("elastic = 1", r"identify\.elastic = 1 must be a boolean"),
        ("robots = 'tx40'", r"unknown key identify\.robots; accepted keys are robot, tip, elastic"),
    ],
)
def test_wrong_values_are_refused_with_the_accepted_ones(tmp_path, text, message):
    config = tmp_path / "bad.toml"
    config.write_text(f"[identify]\n{text}\n")
    with pytest.raises(ConfigError, match=message):
        load_identify_config(config)


def test_config_reads_every_key(tmp_path):
    config = tmp_path / "full.toml"
    config.write_text(
        "[identify]\nrobot = 'tx40-elastic'\nelastic = true\nkappa = 1e-5\nseed = 4\n"
        "data = 'record.csv'\ncross_validation = false\n"
        "[identify.conditioning]\nposition_cutoff = false\n"
        "derivative = 'D1'\n"
    )
    options = load_identify_config(config)
    assert options.elastic and options.seed == 4 and options.kappa == 1e-5
    assert options.cross_validation is False
    assert options.data == tmp_path / "record.csv"  # relative to the configuration file
    assert options.conditioning.position_cutoff is None
    assert options.conditioning.derivative == "D1"


def test_cli_reports_a_missing_data_file_in_one_line(tmp_path, capsys):
    missing = tmp_path / "absent.csv"
    assert main(["identify", "--data", str(missing), "--out", str(tmp_path), "--quiet"]) == 2
    assert "absent.csv" in capsys.readouterr().err


def test_elastic_needs_an_elastic_robot(capsys, tmp_path):
    assert main(["identify", "--elastic", "--quiet", "--out", str(tmp_path)]) == 2
    assert "tx40-elastic" in capsys.readouterr().err


def test_non_finite_values_in_a_data_file_are_refused_naming_file_row_and_column(tmp_path):
    """One NaN at file row 40 in q_meas3: refused before any filter spreads it."""
    import numpy as np
    import pandas as pd
    import pytest

    from identification.observation import IdentificationError
    from workbench.identify.data import read_recording

    t = np.arange(200) * 1e-3
    columns = {"t": t} | {f"q_meas{j}": np.sin(t) for j in range(1, 7)}
    columns |= {f"tau_m{j}": np.cos(t) for j in range(1, 7)}
    frame = pd.DataFrame(columns)
    frame.loc[40, "q_meas3"] = np.nan
    path = tmp_path / "data.csv"
    frame.to_csv(path, index=False)
    with pytest.raises(
        IdentificationError, match=r"data\.csv: 1 rows hold NaN or Inf \(row 40 column q_meas3"
    ):
        read_recording(path, n=6)


def test_validation_data_with_another_sampling_time_are_refused(tmp_path):
    """Identification data at 1 ms, validation data at 2 ms: refused naming both times."""
    import numpy as np
    import pandas as pd
    import pytest

    from identification.observation import IdentificationError
    from workbench.identify.pipeline import IdentifyOptions, identify

    def write(path, ts):
        t = np.arange(3000) * ts
        columns = {"t": t} | {f"q_meas{j}": 0.3 * np.sin(2 * t + j) for j in range(1, 7)}
        columns |= {f"tau_m{j}": np.cos(3 * t + j) for j in range(1, 7)}
        pd.DataFrame(columns).to_csv(path, index=False)
        return path

    options = IdentifyOptions(
        data=write(tmp_path / "data.csv", 1e-3), validation_data=write(tmp_path / "check.csv", 2e-3)
    )
    with pytest.raises(IdentificationError, match=r"sampled at 0\.002 s, not at ts = 0\.001 s"):
        identify(options)
