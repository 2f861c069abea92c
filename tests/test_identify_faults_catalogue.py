"""The bad-input catalogue of ``workbench identify``: data files written broken on purpose,
configurations and output folders.

Every case asserts the exit status 2, one ``workbench identify: error:`` line on stderr without
a traceback, the file and the column (or key) named in it, and that nothing was written to the
output folder (it is either complete, or not there). Reference for the good file: the same
file unbroken identifies (exit 0, both estimate files written).
"""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from filters.errors import ConfigError
from identification import DynamicModel, load_robot
from identification.compatibility import check_estimate_for, estimate_differences
from identification.estimate import Estimate
from tests.helpers import read_only_folder
from workbench.cli import main

ROOT = Path(__file__).resolve().parents[1]
N = 3000
TS = 1e-3


def good_frame(*, elastic: bool = False) -> pd.DataFrame:
    """3 s at 1 ms of two sines per axis (amplitude ≤ 1.1 rad, inside every tx40 limit) and
    cosine torques: enough excitation for the 52 rigid tx40 base parameters (rank checked by the
    good-file test)."""
    t = np.arange(N) * TS
    columns = {"t": t}
    for j in range(1, 7):
        columns[f"q_meas{j}"] = 0.8 * np.sin((2 + 0.7 * j) * t + j) + 0.3 * np.sin(
            (6.1 + 1.3 * j) * t
        )
    if elastic:
        columns |= {f"theta_meas{j}": columns[f"q_meas{j}"] + 1e-3 for j in range(1, 7)}
    columns |= {f"tau_m{j}": np.cos(3 * t + j) for j in range(1, 7)}
    return pd.DataFrame(columns)


def csv_text(frame: pd.DataFrame) -> str:
    return frame.to_csv(index=False)


def write_text(path: Path, text: str, encoding: str = "utf-8") -> Path:
    path.write_bytes(text.encode(encoding))
    return path


def changed(**cells):
    """A frame function: the good frame with ``column=(row, value)`` cells replaced."""

    def make(frame: pd.DataFrame) -> pd.DataFrame:
        frame = (
            frame.astype(object) if any(isinstance(v, str) for _, v in cells.values()) else frame
        )
        for column, (row, value) in cells.items():
            frame.loc[row, column] = value
        return frame

    return make


def text_column(column, row, value):
    """The column written as text (Parquet keeps a column's type), one cell not a number."""

    def make(frame: pd.DataFrame) -> pd.DataFrame:
        frame[column] = frame[column].map(repr)
        frame.loc[row, column] = value
        return frame

    return make


def duplicated(name: str):
    def make(path: Path) -> Path:
        frame = good_frame()
        text = csv_text(frame).splitlines()
        header = [*text[0].split(","), name]
        rows = [line + ",0.0" for line in text[1:]]
        return write_text(path, "\n".join([",".join(header), *rows]) + "\n")

    return make


def from_frame(change, *, name: str = "data.csv", elastic: bool = False):
    def make(path: Path) -> Path:
        frame = change(good_frame(elastic=elastic))
        target = path.with_name(name)
        if target.suffix == ".parquet":
            frame.to_parquet(target, index=False)
        else:
            frame.to_csv(target, index=False)
        return target

    return make


def from_text(text_of, *, encoding: str = "utf-8", name: str = "data.csv"):
    def make(path: Path) -> Path:
        return write_text(path.with_name(name), text_of(csv_text(good_frame())), encoding)

    return make


def degrees(column):
    def change(frame):
        frame[column] = np.degrees(frame[column])
        return frame

    return change


def time_scaled(factor):
    def change(frame):
        frame["t"] = frame["t"] * factor
        return frame

    return change


def first_rows(count):
    return lambda frame: frame.iloc[:count]


def dropped(column):
    return lambda frame: frame.drop(columns=[column])


def swapped_rows(frame):
    frame.loc[[10, 11], "t"] = frame.loc[[11, 10], "t"].to_numpy()
    return frame


def jittered(frame):
    frame.loc[100, "t"] += 0.3 * TS
    return frame


def ragged(text):
    lines = text.splitlines()
    lines[5] += ",1.0,2.0"
    return "\n".join(lines) + "\n"


def empty_first_time(text):
    lines = text.splitlines()
    lines[1] = "," + lines[1].split(",", 1)[1]
    return "\n".join(lines) + "\n"


def with_note(text):
    lines = text.splitlines()
    lines[0] += ",note"
    lines[1:] = [line + ",caf\u00e9" for line in lines[1:]]
    return "\n".join(lines) + "\n"


def corrupt_parquet(path: Path) -> Path:
    target = path.with_name("data.parquet")
    good_frame().to_parquet(target, index=False)
    data = bytearray(target.read_bytes())
    data[len(data) // 2 : len(data) // 2 + 64] = b"\x00" * 64
    data[-8:] = b"garbage!"
    target.write_bytes(bytes(data))
    return target


def folder_named_csv(path: Path) -> Path:
    target = path.with_name("folder.csv")
    target.mkdir()
    return target


RIGID = []
ELASTIC = ["--robot", "tx40-elastic", "--elastic"]
CASES = {
    # name: (how to write the data file, extra arguments, words the message must hold)
    "duplicated q header": (duplicated("q_meas2"), RIGID, ["'q_meas2' appears twice"]),
    "duplicated t header": (duplicated("t"), RIGID, ["'t' appears twice", "columns 1 and 14"]),
    "degrees for radians": (
        from_frame(degrees("q_meas2")),
        RIGID,
        ["column q_meas2", "rows beyond the joint limits", "degrees given for radians"],
    ),
    "one position spike": (
        from_frame(changed(q_meas4=(17, 1000.0))),
        RIGID,
        ["column q_meas4: 1 of 3000 rows beyond", "row 17 (line 19)"],
    ),
    "t in milliseconds": (
        from_frame(time_scaled(1000.0)),
        RIGID,
        ["column t advances by 1 per sample", "is t in milliseconds"],
    ),
    "t in microseconds": (
        from_frame(time_scaled(1e6)),
        RIGID,
        ["column t advances by 1000", "is t in microseconds"],
    ),
    "five rows": (from_frame(first_rows(5)), RIGID, ["5 rows: too few", "at least"]),
    "one row": (from_frame(first_rows(1)), RIGID, ["column t: 1 row"]),
    "header only": (from_frame(first_rows(0)), RIGID, ["no data rows"]),
    "empty file": (from_text(lambda text: ""), RIGID, ["the file is empty"]),
    "text in a torque": (
        from_frame(changed(tau_m3=(12, "abc"))),
        RIGID,
        ["column tau_m3: 1 cells are not numbers", "'abc' at row 12 (line 14)"],
    ),
    "text in t": (
        from_frame(changed(t=(3, "0.003s"))),
        RIGID,
        ["column t: 1 cells are not numbers", "'0.003s'"],
    ),
    "latin-1 file": (
        from_text(with_note, encoding="latin-1"),
        RIGID,
        ["not UTF-8 text: byte 0xe9", "(line 2)"],
    ),
    "utf-16 file": (from_text(lambda text: text, encoding="utf-16"), RIGID, ["not UTF-8"]),
    "missing torque": (from_frame(dropped("tau_m6")), RIGID, ["missing columns tau_m6"]),
    "missing t": (from_frame(dropped("t")), RIGID, ["missing columns t"]),
    "t going back": (
        from_frame(swapped_rows),
        RIGID,
        ["column t must increase strictly", "row 11 (line 13) it goes back to"],
    ),
    "t repeated": (
        from_frame(changed(t=(8, 7 * TS))),
        RIGID,
        ["column t must increase strictly", "row 8 (line 10) it repeats 0.007 after 0.007"],
    ),
    "t not uniform": (from_frame(jittered), RIGID, ["column t is not uniformly sampled"]),
    "NaN cell": (
        from_frame(changed(q_meas3=(40, np.nan))),
        RIGID,
        ["1 rows hold NaN or Inf (row 40 column q_meas3)", "the first at row 40 (line 42)"],
    ),
    "Inf cell": (from_frame(changed(tau_m1=(7, np.inf))), RIGID, ["row 7 column tau_m1"]),
    "empty cell": (
        from_text(empty_first_time),
        RIGID,
        ["(row 0 column t)", "an empty cell reads as NaN"],
    ),
    "ragged row": (from_text(ragged), RIGID, ["not a table of comma-separated values"]),
    "txt suffix": (from_frame(lambda f: f, name="data.txt"), RIGID, ["must be .csv or .parquet"]),
    "missing file": (lambda path: path.with_name("absent.csv"), RIGID, ["absent.csv: cannot read"]),
    "a folder": (folder_named_csv, RIGID, ["folder.csv: cannot read"]),
    "parquet text column": (
        from_frame(text_column("tau_m2", 5, "n/a"), name="data.parquet"),
        RIGID,
        ["data.parquet: column tau_m2", "'n/a' at row 5"],
    ),
    "parquet corrupt": (corrupt_parquet, RIGID, ["data.parquet: not a readable data file"]),
    "elastic without theta": (
        from_frame(dropped("theta_meas4"), elastic=True),
        ELASTIC,
        ["missing columns theta_meas4 (or theta4)"],
    ),
    "elastic theta in degrees": (
        from_frame(degrees("theta_meas1"), elastic=True),
        ELASTIC,
        ["column theta_meas1", "degrees given for radians"],
    ),
    "cut-off above Nyquist": (
        from_frame(time_scaled(30.0)),
        RIGID,
        ["position_cutoff = 20.0 Hz must lie in (0, 16.6667) Hz"],
    ),
}


def assert_one_line_error(captured, *words: str) -> str:
    assert "Traceback" not in captured.err
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("workbench identify: error: ")
    for word in words:
        assert word in lines[0], lines[0]
    return lines[0]


@pytest.mark.parametrize("case", list(CASES), ids=list(CASES))
def test_a_broken_data_file_is_refused_in_one_line_naming_file_and_column(case, tmp_path, capsys):
    write, extra, words = CASES[case]
    path = write(tmp_path / "data.csv")
    out = tmp_path / "out"
    status = main(["identify", "--data", str(path), "--out", str(out), "--quiet", *extra])
    message = assert_one_line_error(capsys.readouterr(), *words)
    assert status == 2
    assert str(path) in message
    assert not out.exists()  # nothing half-written


def test_the_unbroken_file_identifies(tmp_path, capsys):
    """The positive control of the catalogue: the good frame passes every check."""
    path = from_frame(lambda frame: frame)(tmp_path / "data.csv")
    out = tmp_path / "out"
    assert main(["identify", "--data", str(path), "--out", str(out), "--quiet"]) == 0
    assert {p.name for p in out.iterdir()} == {"estimate.json", "estimate.csv", "manifest.json"}
    assert len(Estimate.load(out / "estimate.json").names) == 52


def test_a_broken_validation_file_is_named(tmp_path, capsys):
    from_frame(lambda frame: frame)(tmp_path / "data.csv")
    from_frame(changed(tau_m5=(99, "x")), name="check.csv")(tmp_path / "data.csv")
    config = tmp_path / "identify.toml"
    config.write_text("[identify]\ndata = 'data.csv'\nvalidation_data = 'check.csv'\n")
    status = main(["identify", str(config), "--out", str(tmp_path / "out"), "--quiet"])
    assert status == 2
    assert_one_line_error(capsys.readouterr(), "check.csv: column tau_m5", "row 99")


@pytest.mark.parametrize(
    ("arguments", "words"),
    [
        (["--seed", "-1"], ["--seed -1: must be an integer ≥ 0"]),
        (["--robot", "no-such-robot"], ["no-such-robot"]),
    ],
    ids=["negative seed", "unknown robot"],
)
def test_bad_options_are_refused_in_one_line(arguments, words, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["identify", "--out", str(out), "--quiet", *arguments]) == 2
    assert_one_line_error(capsys.readouterr(), *words)
    assert not out.exists()


def test_out_an_existing_file_is_refused_before_any_work(tmp_path, capsys):
    out = tmp_path / "taken"
    out.write_text("not a folder")
    assert main(["identify", "--out", str(out), "--quiet"]) == 2
    assert_one_line_error(capsys.readouterr(), f"--out {out}: is a file, not a folder")
    assert out.read_text() == "not a folder"


def test_out_below_a_file_is_refused(tmp_path, capsys):
    (tmp_path / "file").write_text("")
    out = tmp_path / "file" / "out"
    assert main(["identify", "--out", str(out), "--quiet"]) == 2
    assert_one_line_error(capsys.readouterr(), "is a file, not a folder")


def run_workbench(arguments: list[str], cwd: Path) -> subprocess.CompletedProcess:
    """``python -m workbench ...`` in a fresh process, this worktree's packages first."""
    environment = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run(
        [sys.executable, "-m", "workbench", *arguments],
        cwd=cwd,
        env=environment,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )


@pytest.fixture
def read_only(tmp_path):
    with read_only_folder(tmp_path / "read-only") as folder:
        yield folder


def test_out_a_read_only_folder_is_refused_in_a_real_process(read_only, tmp_path):
    """The real command line, in its own process: exit status 2 and the message, no traceback."""
    out = read_only
    result = run_workbench(["identify", "--out", str(out), "--quiet"], cwd=tmp_path)
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    assert result.stderr.startswith(f"workbench identify: error: --out {out}: cannot write there")
    assert list(out.iterdir()) == []


def test_an_estimate_of_another_robot_names_both_robots_and_the_parameters(tx40_model, tmp_path):
    """An estimate of the Puma 560 used with the tx40 model: both robots and the parameters
    only in one of them are named; the tx40's own (simulated-size) estimate passes."""
    puma = DynamicModel(load_robot("puma560"))
    estimate = Estimate(
        names=tuple(puma.base_names),
        values=np.ones(puma.n_b),
        covariance=np.eye(puma.n_b),
        residual_std=np.ones(6),
        condition_number=1.0,
        method="ols",
        model="rigid",
        robot="puma560",
        n_rows=100,
    )
    with pytest.raises(ConfigError) as raised:
        check_estimate_for(estimate, tx40_model, source="puma.json")
    message = str(raised.value)
    assert "puma.json: an estimate of robot 'puma560' (rigid)" in message
    assert "cannot be used for robot 'tx40' (rigid)" in message
    assert "base parameters:" in message
    n_b = tx40_model.n_b
    own = replace(
        estimate,
        names=tuple(tx40_model.base_names),
        robot=tx40_model.robot.name,
        values=np.ones(n_b),
        covariance=np.eye(n_b),
    )
    assert estimate_differences(own, tx40_model) == []
