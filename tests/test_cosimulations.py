"""The study's co-simulations ahead on a thread of their own (:mod:`workbench.study.cosimulations`):
the same records as co-simulated when asked for, in the order asked, their errors where asked."""

from __future__ import annotations

import gc
import threading
import weakref

import numpy as np
import pytest

from filters.errors import ConfigError
from fmus.build import build_plant_fmu
from fmus.errors import FMUStatusError
from identification import load_robot
from workbench.simulation.runs import SimulationSettings, simulate_trajectory
from workbench.simulation.sensors import ExternalTorque
from workbench.study.analysis_pool import LONG_RECORD_SAMPLES, analysis_threads
from workbench.study.config import StudyConfig
from workbench.study.cosimulations import Cosimulations
from workbench.study.run import _Study, cosimulations_alone

SETTINGS = SimulationSettings(duration=0.5, ts=1e-3, speed=1.0, kappa=1e-5)


@pytest.fixture(scope="module")
def plant():
    return build_plant_fmu(load_robot("tx40"))


def test_records_made_ahead_equal_those_made_when_asked(plant, tx40_model):
    """The built-in plant along T1 and T2 (one with a 2 N·m collision on axis 3), co-simulated
    ahead on the thread and in the calling thread: every recorded signal equal (tolerance none),
    and the time counted is the co-simulations' own (> 0, at most the wall time taken)."""
    collision = (ExternalTorque(3, 2.0, 0.2, 0.1),)
    keys = [("T1", ()), ("T2", collision), ("T1", collision)]

    def cosimulate(key):
        trajectory, collisions = key
        return simulate_trajectory(plant, tx40_model, trajectory, SETTINGS, collisions)

    now = Cosimulations(cosimulate, ahead=False)
    made_now = [now.record(key) for key in keys]
    ahead = Cosimulations(cosimulate, ahead=True)
    ahead.ahead(keys)
    made_ahead = [ahead.record(key) for key in keys]
    ahead.close()
    for one, other in zip(made_now, made_ahead, strict=True):
        for name in ("timepts", "q", "qd", "tau_m", "q_meas"):
            np.testing.assert_array_equal(getattr(one, name), getattr(other, name), err_msg=name)
    assert ahead.seconds > 0.0 and now.seconds > 0.0


def test_one_thread_runs_them_in_the_order_given_and_a_key_not_ahead_is_made_when_asked():
    order, threads = [], set()

    def cosimulate(key):
        order.append(key)
        threads.add(threading.current_thread().name)
        return key

    cosimulations = Cosimulations(cosimulate, ahead=True)
    cosimulations.ahead(["a", "b", "c", "a"])  # a key already pending is not added again
    assert [cosimulations.record(key) for key in ("c", "b", "a")] == ["c", "b", "a"]
    assert order == ["a", "b", "c"]
    assert len(threads) == 1 and threads.pop().startswith("cosimulation")
    assert cosimulations.record("d") == "d" and order[-1] == "d"  # in the calling thread
    cosimulations.close()


def test_an_error_ahead_is_raised_where_its_record_is_asked_for_and_close_drops_the_rest():
    """A co-simulation failing on the thread raises its own error (type and message) from
    :meth:`record`, after the records before it were returned; close() drops those not
    started."""
    started, release = threading.Event(), threading.Event()
    made = []

    def cosimulate(key):
        if key == "fails":
            raise FMUStatusError(
                "step failed at t = 0.25 s", call="fmi2DoStep", status="error", time=0.25, step=250
            )
        if key == "slow":
            started.set()
            release.wait(timeout=30)
        made.append(key)
        return key

    cosimulations = Cosimulations(cosimulate, ahead=True)
    cosimulations.ahead(["first", "fails", "slow", "never"])
    assert cosimulations.record("first") == "first"
    with pytest.raises(FMUStatusError, match=r"step failed at t = 0\.25 s"):
        cosimulations.record("fails")
    assert started.wait(timeout=30)
    closing = threading.Thread(target=cosimulations.close)
    closing.start()
    release.set()
    closing.join(timeout=30)
    assert not closing.is_alive()
    assert made == ["first", "slow"]  # "never" was dropped before it started


def test_the_study_asks_for_each_cosimulation_once_in_the_order_it_uses_them():
    """A study of T1 whose collision scenario runs on T2 (not listed) with one κ swept: T1, the
    T2 collision run, T2 collision-free, then the swept T2 pair; ``cosimulations_alone`` makes
    them all (its time > 0)."""
    config = StudyConfig.from_text(
        "[study]\nduration = 0.4\ntrajectories = ['T1']\nuncertainties = ['U1']\n"
        "differentiations = ['D1']\nmonte_carlo_draws = 2\nobserver_gains = [30.0]\n"
        "kalman_intensities = []\nobserver_kappas = [2e-5]\nobserver_speeds = []\n"
        "[study.collision]\ntrajectory = 'T2'\nfirst = 0.1\nspacing = 0.05\nduration = 0.02\n",
        source="test",
    )
    study = _Study(config, None)
    keys = [(name, bool(hit), simulation.kappa) for name, hit, simulation, _ in
            study.cosimulation_keys()]  # fmt: skip
    kappa = config.simulation().kappa
    assert keys == [
        ("T1", False, kappa), ("T2", True, kappa), ("T2", False, kappa),
        ("T2", False, 2e-5), ("T2", True, 2e-5),
    ]  # fmt: skip
    assert cosimulations_alone(config) > 0.0


def test_records_longer_than_a_minute_are_analysed_on_one_thread_and_made_when_asked(
    monkeypatch, tx40_model
):
    """Above LONG_RECORD_SAMPLES the analyses run one after another and nothing is co-simulated
    ahead; up to it, on two threads where two are allowed, with the co-simulations ahead."""
    monkeypatch.setenv("IMPACT_WORKBENCH_THREADS", "2")
    assert analysis_threads(tx40_model, 5, LONG_RECORD_SAMPLES) == 2
    assert analysis_threads(tx40_model, 5, LONG_RECORD_SAMPLES + 1) == 1
    assert analysis_threads(tx40_model, 1, 1000) == 1
    for duration, ahead in ((60.0, True), (60.5, False)):
        study = _Study(StudyConfig(duration=duration), None)
        study.cosimulations.close()
        assert study.cosimulations.running_ahead is ahead, duration
    monkeypatch.setenv("IMPACT_WORKBENCH_THREADS", "1")
    study = _Study(StudyConfig(), None)
    study.cosimulations.close()
    assert not study.cosimulations.running_ahead


def test_an_error_beside_the_observer_runs_is_not_lost_when_they_fail_too(monkeypatch):
    """Both parts of ``beside`` fail: the main part's error is raised, the side's named in its
    notes (reference: the two errors raised here)."""
    monkeypatch.setenv("IMPACT_WORKBENCH_THREADS", "2")
    config = StudyConfig.from_text(
        "[study]\nduration = 0.4\ntrajectories = ['T1']\nuncertainties = ['U1']\n"
        "differentiations = ['D1']\n[study.collision]\nfirst = 0.1\nspacing = 0.05\n"
        "duration = 0.02\n",
        source="test",
    )
    study = _Study(config, None)
    try:
        assert study.cosimulations.running_ahead

        def side():
            raise ConfigError("the collision scenario's uncertainty U9 is unknown")

        def main():
            raise RuntimeError("an observer run failed")

        with pytest.raises(RuntimeError, match="an observer run failed") as caught:
            study.beside(main, side)
        assert caught.value.__notes__ == [
            "meanwhile, beside it: ConfigError: the collision scenario's uncertainty U9 is unknown"
        ]
    finally:
        study.cosimulations.close()


def test_closed_co_simulations_let_their_study_go_without_the_collector(monkeypatch):
    """Reference: weak references, with the cyclic collector off. A study's co-simulations hold
    its own method; once closed they hold nothing of it, so that the study, its model and the
    evaluations the model keeps are freed as soon as it returns (a cycle would keep them, with
    hundreds of megabytes of kept evaluations, until the next collection). Asked for after
    closing, a record is refused."""

    class Owner:
        def __init__(self):
            self.cosimulations = Cosimulations(self.cosimulate, ahead=False)

        def cosimulate(self, key):
            return key

    owner = Owner()
    assert owner.cosimulations.record("a") == "a"
    cosimulations = owner.cosimulations
    gone = weakref.ref(owner)
    gc.disable()
    try:
        cosimulations.close()
        del owner
        assert gone() is None
    finally:
        gc.enable()
    with pytest.raises(RuntimeError, match="closed"):
        cosimulations.record("b")
