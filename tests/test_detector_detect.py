"""``workbench detect``: a recorded log monitored chunk by chunk, and bad logs refused whole.

References: the online detector run on the whole log in memory (:class:`OnlineDetector.run`)
for ``signals.parquet`` (exact: the same computation, chunked), the alarm episodes recounted
here from the alarm columns with a plain loop for ``alarms.csv``, and the collision scheduled in
the co-simulation (axis 2, 15 N·m from 1.5 s for 0.3 s) for the detection itself.
"""

from __future__ import annotations

import tempfile

import numpy as np
import pandas as pd
import pytest

from fmus import build_plant_fmu
from workbench.cli import main
from workbench.deploy import DetectorConfig, OnlineDetector
from workbench.simulation.runs import SimulationSettings, simulate_trajectory
from workbench.simulation.sensors import ExternalTorque

DURATION = 3.0
CONFIG = f"[detector]\nduration = {DURATION}\nkappa = 2e-5\n"


@pytest.fixture(scope="module")
def log(tx40_model, tmp_path_factory):
    """A 3 s co-simulated log of tx40 on T1 with one collision, as CSV and Parquet."""
    settings = SimulationSettings(duration=DURATION, ts=1e-3, speed=1.0, kappa=2e-5)
    collision = ExternalTorque(axis=2, amplitude=15.0, start=1.5, duration=0.3)
    fmu = build_plant_fmu(tx40_model.robot)
    record = simulate_trajectory(fmu, tx40_model, "T1", settings, [collision])
    frame = pd.DataFrame(
        {"t": record.timepts}
        | {f"q_meas{j + 1}": record.q_meas[:, j] for j in range(6)}
        | {f"tau_m{j + 1}": record.tau_m[:, j] for j in range(6)}
    )
    folder = tmp_path_factory.mktemp("log")
    frame.to_csv(folder / "log.csv", index=False)
    frame.to_parquet(folder / "log.parquet")
    (folder / "detector.toml").write_text(CONFIG)
    return folder, frame


def _episodes(alarm: np.ndarray, t: np.ndarray) -> list[tuple[int, float, float]]:
    found = []
    for j in range(alarm.shape[1]):
        onset = None
        for i, on in enumerate(alarm[:, j]):
            if on and onset is None:
                onset = i
            if onset is not None and (not on or i == len(t) - 1):
                found.append((j + 1, t[onset], t[i - 1] if not on else t[i]))
                onset = None
    return sorted(found)


def test_detect_writes_the_online_detectors_signals_and_alarms(log, tmp_path, capsys):
    folder, frame = log
    out = tmp_path / "out"
    status = main(["detect", str(folder / "log.csv"), "--detector", str(folder / "detector.toml"),
                   "--out", str(out), "--chunk", "777"])  # fmt: skip
    assert status == 0
    assert "monitored by direct-D1" in capsys.readouterr().out
    signals = pd.read_parquet(out / "signals.parquet")
    detector = OnlineDetector.from_config(DetectorConfig.from_mapping(
        {"detector": {"duration": DURATION, "kappa": 2e-5}}
    ))  # fmt: skip
    whole = detector.run(
        frame.filter(like="q_meas").to_numpy(), frame.filter(like="tau_m").to_numpy()
    )
    r = signals[[f"r{j}" for j in range(1, 7)]].to_numpy()
    np.testing.assert_array_equal(r, whole.residual, err_msg="chunked = whole log, exactly")
    np.testing.assert_array_equal(signals[[f"threshold{j}" for j in range(1, 7)]], whole.threshold)
    alarm = signals[[f"alarm{j}" for j in range(1, 7)]].to_numpy()
    np.testing.assert_array_equal(alarm, whole.alarm)
    alarms = pd.read_csv(out / "alarms.csv")
    listed = sorted(zip(alarms.axis, alarms.onset_s, alarms.end_s, strict=True))
    expected = _episodes(alarm, signals["t"].to_numpy())
    assert [a for a, *_ in listed] == [a for a, *_ in expected]
    np.testing.assert_allclose([x[1:] for x in listed], [x[1:] for x in expected], rtol=0,
                               atol=1e-12)  # fmt: skip
    collision = alarms[(alarms.axis == 2) & (alarms.onset_s >= 1.5) & (alarms.onset_s < 1.52)]
    assert len(collision) == 1 and collision.end_s.iloc[0] >= 1.79, "the collision is flagged"
    assert set(alarms.detector) == {"direct-D1"}


def test_csv_and_parquet_logs_give_the_same_signals(log, tmp_path):
    folder, _ = log
    for suffix in ("csv", "parquet"):
        args = [
            "detect",
            str(folder / f"log.{suffix}"),
            "--detector",
            str(folder / "detector.toml"),
        ]
        assert main([*args, "--out", str(tmp_path / suffix), "--chunk", "1000"]) == 0
    csv_signals = pd.read_parquet(tmp_path / "csv" / "signals.parquet")
    parquet_signals = pd.read_parquet(tmp_path / "parquet" / "signals.parquet")
    pd.testing.assert_frame_equal(csv_signals, parquet_signals)


BAD_LOGS = [
    (
        "missing",
        lambda f: f.drop(columns=["tau_m3", "q_meas5"]),
        "missing columns q_meas5 (or q5), tau_m3",
    ),
    (
        "nan",
        lambda f: f.assign(tau_m2=f.tau_m2.where(f.index != 2100)),
        "1 rows hold NaN or Inf (row 2100 column tau_m2)",
    ),
    (
        "backwards",
        lambda f: f.assign(t=f.t.where(f.index != 2500, 0.1)),
        "column t must increase strictly: at row 2500 (line 2502)",
    ),
    ("other ts", lambda f: f.assign(t=f.t * 2), "the detector samples at ts = 0.001 s"),
]


@pytest.mark.parametrize(("name", "damage", "message"), BAD_LOGS, ids=[b[0] for b in BAD_LOGS])
def test_a_bad_log_is_refused_before_anything_is_written(log, tmp_path, capsys, name, damage,
                                                          message):  # fmt: skip
    folder, frame = log
    path = tmp_path / "bad.csv"
    damage(frame).to_csv(path, index=False)
    out = tmp_path / "out"
    args = ["detect", str(path), "--detector", str(folder / "detector.toml"), "--out", str(out)]
    assert main([*args, "--chunk", "1000"]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists() and not (tmp_path / "out.failed").exists()


@pytest.mark.parametrize("fmi", [[], ["--fmi-version", "3.0", "--array-variables"]],
                         ids=["FMI 2.0", "FMI 3.0 arrays"])  # fmt: skip
def test_detect_with_the_detector_fmu_gives_the_same_alarms(log, tmp_path, fmi, monkeypatch):
    """``--detector detector.fmu`` (the FMU built from the same table, FMI 2.0 or 3.0) lists the
    same episodes as the Python detector (reference: the run above; tolerance 1e-9 N·m on the
    peaks), and removes the FMU's extracted files when it ends."""
    folder, _ = log
    fmu = tmp_path / "detector.fmu"
    assert main(["detector", "build", str(folder / "detector.toml"), "-o", str(fmu), *fmi]) == 0
    extracted = tmp_path / "extracted"  # a temporary folder of this test's own
    extracted.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(extracted))
    for name, detector in (("python", folder / "detector.toml"), ("fmu", fmu)):
        args = ["detect", str(folder / "log.csv"), "--detector", str(detector)]
        assert main([*args, "--out", str(tmp_path / name)]) == 0
    assert list(extracted.iterdir()) == [], "the detector FMU's extracted files were left"
    python = pd.read_csv(tmp_path / "python" / "alarms.csv")
    from_fmu = pd.read_csv(tmp_path / "fmu" / "alarms.csv")
    assert list(from_fmu.axis) == list(python.axis) and len(python) > 0
    np.testing.assert_array_equal(from_fmu.onset_s, python.onset_s)
    np.testing.assert_array_equal(from_fmu.end_s, python.end_s)
    np.testing.assert_allclose(from_fmu.peak_abs_r, python.peak_abs_r, rtol=0, atol=1e-9)
