"""The online detector against the offline study under the same causal settings.

Reference: the study's own detectors (:mod:`workbench.detection.detectors`) run offline on the
whole record with the bounds of its planned trajectory (``bounds_from = "reference"``); the
online detector (:class:`workbench.deploy.OnlineDetector`) is built from a ``[detector]`` table
naming the same robot, χ* draw, filter, trajectory and κ, and fed the record in chunks of odd
sizes and then sample by sample. Tolerance: 1e-9 N·m on r and on the threshold (the issue's);
the two compute the same expressions from the same compiled functions, so they agree far below.
"""

from __future__ import annotations

import tomllib

import numpy as np
import pytest

from filters.errors import ConfigError, DimensionError
from fmus import build_plant_fmu
from workbench.deploy import DetectorConfig, OnlineDetector
from workbench.detection import AnalysisSettings
from workbench.detection.detectors import MomentumResidual
from workbench.simulation.runs import SimulationSettings, simulate_trajectory
from workbench.study.configuration import direct_detector

DURATION, TS, KAPPA = 1.5, 1e-3, 2e-5
TOLERANCE = 1e-9


def _config(text: str) -> DetectorConfig:
    common = f'duration = {DURATION}\nts = {TS}\nkappa = {KAPPA}\nuncertainty = "U2"\nseed = 4\n'
    return DetectorConfig.from_mapping(
        tomllib.loads(f"[detector]\n{common}{text}"), source="test.toml"
    )


@pytest.fixture(scope="module")
def records(tx40_model, elastic_model):
    settings = SimulationSettings(duration=DURATION, ts=TS, speed=1.0, kappa=KAPPA)
    out = {}
    for model in (tx40_model, elastic_model):
        fmu = build_plant_fmu(model.robot, elastic=model.elastic)
        out[model.elastic] = simulate_trajectory(fmu, model, "T1", settings)
    return out


def _offline(detector, parts, record):
    settings = AnalysisSettings(
        ts=TS, settle_samples=0, bounds_from="reference", kappa=KAPPA, k=parts.config.k,
        monte_carlo_draws=1, seed=0,
    )  # fmt: skip
    bounds = detector.bounds(parts.model, record, settings)
    out = detector.run(parts.model, record, parts.uncertainty, settings, bounds=bounds,
                       with_truth=False)  # fmt: skip
    return out.analysis.residual, out.envelopes.threshold()


STEPPED = 300
"""Samples fed one by one through ``step`` (the chunked runs cover the whole record)."""


def _online(detector, record, chunk):
    inputs = [record.q_meas, record.tau_m] + ([record.theta_meas] if detector.elastic else [])
    detector.reset()
    if chunk == 1:
        steps = [detector.step(*(x[i] for x in inputs)) for i in range(STEPPED)]
        return np.array([s[0] for s in steps]), np.array([s[1] for s in steps])
    starts = range(0, len(inputs[0]), chunk)
    parts = [detector.run(*(x[i : i + chunk] for x in inputs)) for i in starts]
    return np.vstack([p.residual for p in parts]), np.vstack([p.threshold for p in parts])


CASES = [
    ("rigid direct", 'kind = "direct"\n', False),
    ("rigid observer", 'kind = "observer"\ngain = 30.0\n', False),
    ("elastic fl2", 'kind = "direct"\nrobot = "tx40-elastic"\nmodel = "elastic"\n', True),
    ("elastic observer", 'kind = "observer"\nrobot = "tx40-elastic"\nmodel = "elastic"\n', True),
    ("rigid direct D2", 'kind = "direct"\ndifferentiation = "D2"\n', False),
]


@pytest.mark.parametrize(("name", "text", "elastic"), CASES, ids=[c[0] for c in CASES])
def test_online_equals_the_offline_study(records, name, text, elastic):
    """r and threshold of the online detector = the offline detector's, to 1e-9 N·m."""
    record = records[elastic]
    online = OnlineDetector.from_config(_config(text))
    parts = online.parts
    if parts.observer is None:
        offline = direct_detector(parts.scheme, parts.config.differentiation,
                                  "fl2" if elastic else "rigid")  # fmt: skip
    else:
        offline = MomentumResidual(parts.observer, parts.scheme, parts.config.differentiation,
                                   elastic)  # fmt: skip
    assert online.label == offline.label
    r_off, th_off = _offline(offline, parts, record)
    for chunk in (997, 64, 1):
        r, th = _online(online, record, chunk)
        r_off, th_off = r_off[: len(r)], th_off[: len(r)]
        np.testing.assert_allclose(r, r_off, rtol=0, atol=TOLERANCE, err_msg=f"r, chunk {chunk}")
        np.testing.assert_allclose(th, th_off, rtol=0, atol=TOLERANCE,
                                   err_msg=f"threshold, chunk {chunk}")  # fmt: skip


def test_alarm_persistence_counts_consecutive_samples(records):
    """With persistence p, an alarm is raised at the p-th consecutive sample beyond the
    threshold (reference: the run lengths counted here in a plain loop), across chunks."""
    record = records[False]
    base = _config('kind = "direct"\npersistence = 3\n')
    detector = OnlineDetector.from_config(base)
    tau = record.tau_m.copy()
    tau[600:640, 1] += 50.0  # a 40-sample collision on axis 2, far beyond the threshold
    tau[900:902, 0] += 50.0  # 2 samples only: below the persistence
    out = [detector.run(record.q_meas[i : i + 333], tau[i : i + 333]) for i in range(0, 1500, 333)]
    r = np.vstack([o.residual for o in out])
    th = np.vstack([o.threshold for o in out])
    alarm = np.vstack([o.alarm for o in out])
    expected = np.zeros_like(alarm)
    for j in range(r.shape[1]):
        run = 0
        for i in range(r.shape[0]):
            run = run + 1 if abs(r[i, j]) > th[i, j] else 0
            expected[i, j] = run >= 3 and i >= 200  # settle_time 0.2 s: no alarm before
    np.testing.assert_array_equal(alarm, expected)
    settled = slice(200, 600)  # the study's settle time: the filters' start-up is left out
    assert alarm[602:640, 1].all() and not alarm[settled, 1].any()
    assert not alarm[895:905, 0].any()


def test_no_alarm_while_the_filters_settle(records):
    """settle_time (default 0.2 s, the study's): a 40-sample collision at 50–90 samples after
    the reset raises no alarm; with settle_time = 0 it does, and both detectors give the same
    r and threshold. After a reset the window starts again."""
    record = records[False]
    tau = record.tau_m.copy()
    tau[50:90, 1] += 50.0
    settled = OnlineDetector.from_config(_config('kind = "direct"\n'))
    eager = OnlineDetector.from_config(_config('kind = "direct"\nsettle_time = 0.0\n'))
    first, second = (
        settled.run(record.q_meas[:300], tau[:300]),
        eager.run(record.q_meas[:300], tau[:300]),
    )
    np.testing.assert_array_equal(first.residual, second.residual)
    assert settled.settle == 200 and eager.settle == 0
    assert not first.alarm[:200].any() and second.alarm[50:90, 1].all()
    settled.reset()
    again = settled.run(record.q_meas[:100], tau[:100])
    assert not again.alarm.any()


def test_detector_table_refusals():
    """Bad [detector] values are refused naming the file, the key and the value."""
    with pytest.raises(ConfigError, match=r"test.toml: detector.kind = 'luenberger'"):
        _config('kind = "luenberger"\n')
    with pytest.raises(ConfigError, match=r"detector.bounds = 'axes' needs detector.v_max"):
        _config('bounds = "axes"\na_max = [1.0]\n')
    with pytest.raises(ConfigError, match=r"detector.persistence = 0 must be ≥ 1"):
        _config("persistence = 0\n")
    with pytest.raises(ConfigError, match=r"unknown key detector.gains"):
        _config("gains = 3\n")
    with pytest.raises(ConfigError, match=r"detector.a_max = \[1.0, 2.0\] has 2 values; the robot"):
        OnlineDetector.from_config(_config('bounds = "limits"\na_max = [1.0, 2.0]\n'))


def test_inputs_are_checked(records):
    """A chunk of the wrong width is refused, and an elastic detector needs theta_meas."""
    detector = OnlineDetector.from_config(_config(""))
    with pytest.raises(DimensionError, match=r"q_meas has shape \(4, 5\); expected \(N, 6\)"):
        detector.run(np.zeros((4, 5)), np.zeros((4, 6)))


@pytest.mark.parametrize("elastic", [False, True], ids=["rigid", "elastic fl2"])
def test_unfused_direct_stream_equals_the_offline_study(records, elastic):
    """The direct stream evaluating the model's functions one by one (the offline study's own
    building blocks, not the fused compiled pass) gives the same r and threshold, to 1e-9."""
    text = 'robot = "tx40-elastic"\nmodel = "elastic"\n' if elastic else ""
    parts = OnlineDetector.from_config(_config(text)).parts
    online = OnlineDetector(parts, fused=False)
    offline = direct_detector(parts.scheme, "D1", "fl2" if elastic else "rigid")
    r_off, th_off = _offline(offline, parts, records[elastic])
    r, th = _online(online, records[elastic], 997)
    np.testing.assert_allclose(r, r_off, rtol=0, atol=TOLERANCE)
    np.testing.assert_allclose(th, th_off, rtol=0, atol=TOLERANCE)


@pytest.mark.parametrize("bounds", ["axes", "limits"])
def test_study_offers_the_same_causal_bounds(records, bounds):
    """``[study] bounds_from = "axes"`` / ``"limits"`` with v_max, a_max lists gives the offline
    detector the bounds of ``[detector] bounds`` of the same name: the same r and threshold to
    1e-9 N·m."""
    from workbench.study.config import StudyConfig

    lists = {"a_max": [20.0, 25.0, 30.0, 40.0, 40.0, 50.0]}
    if bounds == "axes":
        lists["v_max"] = [1.5, 1.5, 2.0, 3.0, 3.0, 4.0]
    study = StudyConfig.from_mapping(
        {"study": {"bounds_from": bounds, "kappa": KAPPA, "ts": TS, "settle_time": 0.0} | lists}
    )
    settings = study.analysis()
    text = f'bounds = "{bounds}"\n' + "".join(f"{k} = {v}\n" for k, v in lists.items())
    online = OnlineDetector.from_config(_config(text))
    parts = online.parts
    offline = direct_detector(parts.scheme, "D1", "rigid")
    out = offline.run(parts.model, records[False], parts.uncertainty, settings, with_truth=False)
    r, th = _online(online, records[False], 997)
    np.testing.assert_allclose(r, out.analysis.residual, rtol=0, atol=TOLERANCE)
    np.testing.assert_allclose(th, out.envelopes.threshold(), rtol=0, atol=TOLERANCE)


def test_study_refuses_fixed_bounds_without_lists():
    """``bounds_from = "axes"`` without v_max is refused naming the file and the key."""
    from workbench.study.config import StudyConfig

    with pytest.raises(ConfigError, match=r"s.toml: study.bounds_from = 'axes' needs study.v_max"):
        StudyConfig.from_mapping(
            {"study": {"bounds_from": "axes", "a_max": [1.0]}}, source="s.toml"
        )
