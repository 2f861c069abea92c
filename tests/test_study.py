"""The paper's study on the co-simulated tx40: campaign, collision scenario, coverage, outputs."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from filters.errors import ConfigError
from workbench.cli import main
from workbench.detection import chunks
from workbench.detection.observer import MomentumObserver
from workbench.study.config import CollisionScenario, StudyConfig
from workbench.study.run import run_study

# one pytest-xdist worker runs this module: its module fixtures are costly to build twice
pytestmark = pytest.mark.xdist_group("test_study")

SMALL = """
[study]
trajectories = ["T1"]
uncertainties = ["U1", "U2"]
differentiations = ["D1"]
duration = 4.0
monte_carlo_draws = 40
observer_gains = [30.0]
[study.collision]
first = 0.5
spacing = 0.55
duration = 0.3
"""
SUMMARY_COLUMNS = [
    "trajectory",
    "uncertainty",
    "differentiation",
    "axis",
    "env_p_max",
    "env_d_max",
    "dtau_p_max",
    "dtau_d_max",
    "eps_max",
    "outside_p",
    "outside_d",
]
COLLISION_COLUMNS = [
    "axis",
    "threshold_at_collision",
    "detected",
    "delay_s",
    "false_alarms",
    "min_detectable",
    "static_min_detectable",
]


@pytest.fixture(scope="module")
def small_config(tmp_path_factory):
    path = tmp_path_factory.mktemp("study") / "study.toml"
    path.write_text(SMALL)
    return StudyConfig.from_file(path)


@pytest.fixture(scope="module")
def small_study(small_config):
    with pytest.MonkeyPatch.context() as patch:  # the same config on one thread: the last test
        patch.setenv("IMPACT_WORKBENCH_THREADS", "3")
        return run_study(small_config)


def test_summary_has_every_configuration_and_axis(small_study):
    summary = small_study.summary
    assert list(summary.columns[: len(SUMMARY_COLUMNS)]) == SUMMARY_COLUMNS
    assert len(summary) == 2 * 2 * 6  # 2 uncertainties × (direct-D1, observer-K30) × 6 axes
    assert set(summary["uncertainty"]) == {"U1", "U2"}
    assert set(summary["detector"]) == {"direct-D1", "observer-K30"}


def test_comparison_table_has_both_detectors(small_study):
    table = small_study.comparison
    assert set(table["detector"]) == {"direct-D1", "observer-K30"}
    assert {"threshold_median", "min_detectable", "delay_s", "predicted_delay_s"} <= set(table)
    assert any("lowest minimum detectable" in finding for finding in small_study.findings)
    settings = set(zip(table["kappa"], table["speed"], strict=True))
    kappa = small_study.config.kappa
    assert settings == {(kappa, 1.0), (1.5e-6, 1.0), (2.4e-5, 1.0), (kappa, 0.5), (kappa, 2.0)}
    assert any(f.startswith("trajectory speed ×2") for f in small_study.findings)
    observer = table[(table["detector"] == "observer-K30") & (table["sweep"] == "none")]
    lag = MomentumObserver(30.0, ts=1e-3)
    for row in observer.itertuples():  # steps of those amplitudes through the discrete lag
        h = row.threshold_window_median * (1 - 1e-12)
        for amplitude, seconds in ((row.min_detectable_by_deadline, row.deadline_s),
                                   (row.min_detectable, 0.3)):  # fmt: skip
            response = lag.lag(np.full((400, 1), amplitude))[:, 0]
            crossing = 1e-3 * np.argmax(response >= h)
            assert abs(crossing - seconds) <= 1e-3  # reaches h at that time, ± one sample
    direct = table[table["detector"] == "direct-D1"]
    assert (direct["min_detectable_by_deadline"] == direct["min_detectable"]).all()
    assert direct["predicted_delay_s"].isna().all()


def test_approximation_gap_stays_below_the_paper_figures(small_study):
    """ε of the co-simulated [T1, U, D1] stays below the paper's maxima
    10⁻²·[2.16, 1.66, 1.03, 0.87, 0.57, 0.34] N·m (Section IV)."""
    paper = 1e-2 * np.array([2.16, 1.66, 1.03, 0.87, 0.57, 0.34])
    direct = small_study.summary[small_study.summary["detector"] == "direct-D1"]
    for _, group in direct.groupby("uncertainty"):
        assert np.all(group.sort_values("axis")["eps_max"].to_numpy() <= paper)


def test_collisions_well_below_the_threshold_go_unseen_well_above_are_detected(small_study):
    """1 N·m for 0.3 s on each axis in turn. Where the threshold at the collision is ≤ 0.6 N·m
    the collision is detected; where it is ≥ 1.8 N·m it is not (at the onset the residual
    overshoots to about twice the step while the filtered acceleration lags, so "well above"
    means more than twice the amplitude). "Well above" is judged on the minimum detectable
    amplitude as well: since the plant sticks, an axis may be at rest when its collision starts,
    and the observer's adaptive threshold, high at that instant (measured 1.87 N·m on axis 5),
    falls once the axis moves, so the 1 N·m is then seen (min_detectable 0.29 N·m)."""
    table = small_study.collision
    assert list(table.columns[:2]) == ["axis", "amplitude"]
    assert set(table["detector"]) == {"direct-D1", "observer-K30"} and len(table) == 2 * 6
    assert set(COLLISION_COLUMNS) <= set(table.columns)
    low = table["threshold_at_collision"] <= 0.6
    high = (table["threshold_at_collision"] >= 1.8) & (table["min_detectable"] >= 1.8)
    assert low.any() and high.any()  # the scenario has both kinds on tx40
    assert table.loc[low, "detected"].all()
    assert not table.loc[high, "detected"].any()
    direct = small_study.scenario_collision
    assert (direct["static_min_detectable"] > direct["min_detectable"]).sum() >= 4


def test_coverage_reports_online_and_true_state_rates(small_study, tx40_model):
    """With σ_p at the true states the excursion rate must be the Gaussian 0.27 %. The study's
    own 40 draws are too few to resolve a 10 % error in σ_p, so the same computation
    (:func:`parametric_excursions`, on the study's runs and record) is repeated with 1000 draws:
    the mean over the two configurations within 0.18 %–0.48 % (measured 0.28 %–0.34 % over four
    draw seeds). A σ_p 10 % too large gives 0.10 %–0.15 %, one 10 % too small 0.67 %–0.85 %
    (measured with the same draws): both fail. The reported rates are that function's with the
    study's draws and seed. The online rate is reported as it comes out (it is higher: the
    estimates lag a jerky closed-loop motion)."""
    from workbench.detection.coverage import parametric_excursions
    from workbench.detection.uncertainty import derived_seed

    coverage = small_study.coverage
    assert np.allclose(coverage["nominal_rate"], 0.0026998, rtol=1e-4)
    direct = coverage[coverage["detector"] == "direct-D1"]
    settings = small_study.config.analysis()
    record = small_study.records["T1"]
    runs = [run for run in small_study.runs if run.label in {"T1_U1_D1", "T1_U2_D1"}]
    rates = []
    for run in runs:
        reported = direct[direct["uncertainty"] == run.label.split("_")[1]]
        seed = derived_seed(settings.seed, f"coverage-{run.label}")
        again = parametric_excursions(
            tx40_model, record, run, draws=settings.monte_carlo_draws, seed=seed,
            skip=settings.settle_samples,
        )  # fmt: skip
        np.testing.assert_allclose(
            reported.sort_values("axis")["outside_p_rate_true_states"], again["true"][0]
        )
        many = parametric_excursions(
            tx40_model, record, run, draws=1000, seed=7, skip=settings.settle_samples
        )
        rates.append(many["true"][0].mean())
    assert len(rates) == 2 and 0.0018 <= np.mean(rates) <= 0.0048, f"rate {np.mean(rates):.4%}"
    assert (coverage["outside_p_rate"] >= 0).all() and len(coverage) == 24
    assert coverage[["outside_d_rate", "outside_d_any"]].notna().all().all()


def test_a_study_keeps_its_runs_narrowed_and_its_collision_run_in_full(small_study, tx40_model):
    """Reference: the same runs made again on the study's records (run_detector, full float64).

    Tolerance: none. A collision-free run keeps float32 copies of its per-sample results,
    equal to the fresh run's rounded to float32 (what ``--signals`` writes), and shares the
    record's q* instead of copying it; the collision run keeps r and the envelopes of its
    threshold in float64, equal to the fresh run's to the last bit."""
    from workbench.detection.runs import run_detector

    config = small_study.config
    settings = config.analysis()
    kept = next(run for run in small_study.runs if run.label == "T1_U2_D1")
    record = small_study.records["T1"]
    fresh = run_detector(
        kept.detector, tx40_model, record, kept.parameters, settings,
        labels=("T1", "U2"),
    )  # fmt: skip
    for name in ("residual", "parametric_error", "differentiation_error", "gap"):
        value = getattr(kept.analysis, name)
        assert value.dtype == np.float32, name
        np.testing.assert_array_equal(value, getattr(fresh.analysis, name).astype(np.float32))
    np.testing.assert_array_equal(
        kept.envelopes.differentiation, fresh.envelopes.differentiation.astype(np.float32)
    )
    assert kept.analysis.timepts.dtype == np.float64
    assert np.shares_memory(kept.analysis.states.q, record.q_meas)
    # kept in scratch files, not in memory (workbench.detection.scratch)
    assert isinstance(kept.analysis.residual, np.memmap)
    assert isinstance(kept.envelopes.differentiation, np.memmap)
    collision = small_study.collision_run
    again = run_detector(
        collision.detector, tx40_model, small_study.records["T1_collision"],
        collision.parameters, settings, labels=("T1-collision", "U1"),
    )  # fmt: skip
    np.testing.assert_array_equal(collision.analysis.residual, again.analysis.residual)
    np.testing.assert_array_equal(collision.envelopes.threshold(), again.envelopes.threshold())
    assert collision.analysis.parametric_error.dtype == np.float32
    assert isinstance(collision.analysis.residual, np.memmap)
    assert collision.analysis.residual.dtype == np.float64


def test_the_same_config_gives_the_same_numbers(small_config, small_study, monkeypatch):
    """Run again, on one thread where the fixture had three (and co-simulated each record when
    asked for, where the fixture's were co-simulated ahead on a thread of their own), and in
    chunks of 900 samples where the fixture's 4 s records were one chunk each (the observer's
    filters carried across chunk boundaries): every table equal (tolerance none), the
    comparison and its sweeps included."""
    monkeypatch.setenv("IMPACT_WORKBENCH_THREADS", "1")
    monkeypatch.setattr(chunks, "SAMPLE_CHUNK", 900)
    assert len(chunks.sample_chunks(len(small_study.records["T1"].timepts))) == 5
    again = run_study(small_config)
    pd.testing.assert_frame_equal(again.summary, small_study.summary)
    pd.testing.assert_frame_equal(again.collision, small_study.collision)
    pd.testing.assert_frame_equal(again.coverage, small_study.coverage)
    pd.testing.assert_frame_equal(again.head_to_head.table, small_study.head_to_head.table)
    assert set(again.head_to_head.table["sweep"]) == {"none", "kappa", "speed"}


def test_results_are_written_and_read_back(tmp_path, small_study):
    out = small_study.save(tmp_path / "out", signals="all")  # every run's, not only the default
    summary = pd.read_csv(out / "summary.csv")
    pd.testing.assert_frame_equal(summary, small_study.summary, check_dtype=False)
    assert (out / "collision.csv").exists() and (out / "coverage.csv").exists()
    signals = pd.read_parquet(out / "signals" / "residual_T1_U1_D1.parquet")
    assert {"t", "r1", "dtau_p1", "dtau_d1", "env_p1", "env_d1"} <= set(signals.columns)
    observer = pd.read_parquet(out / "signals" / "residual_T1_U1_D1_observer-K30.parquet")
    assert {"t", "r1", "p1", "r_ext1", "dtau_p1", "env_p1", "env_c1"} <= set(observer.columns)
    assert not list(out.rglob(".*"))  # atomic writes leave no temporary files


def test_findings_are_stated(small_study):
    assert any(finding.startswith("U1:") for finding in small_study.findings)


def test_study_command_writes_the_tables(tmp_path, small_config, capsys):
    config = tmp_path / "study.toml"
    config.write_text(SMALL.replace("monte_carlo_draws = 40", "monte_carlo_draws = 5"))
    assert main(["study", str(config), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "Collision scenario on tx40" in out and "best" in out  # the verdict table
    assert (tmp_path / "out" / "summary.csv").exists()
    assert (tmp_path / "out" / "manifest.json").exists()


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[study]\nvelocity = 1\n", r"unknown key study\.velocity; accepted keys are robot"),
        ('[study]\nduration = "long"\n', r"study\.duration = 'long' must be a number"),
        ('[study]\ntrajectories = ["T3"]\n', r"'T3' is not one of 'T1', 'T2'"),
        ('[study]\nuncertainties = ["U9"]\n', r"'U9' is not one of"),
        ('[study]\ndifferentiations = ["D7"]\n', "neither a built-in scheme"),
        ("[study.collision]\nwhen = 2\n", r"unknown key study\.collision\.when"),
        ("[study]\nspeed = 0.0\n", r"study\.speed = 0\.0 must be positive"),
        ("[study]\ndetection_deadline = 0.0\n", r"study\.detection_deadline = 0\.0 must be"),
        ("[study]\nobserver_speeds = [-1.0]\n", r"study\.observer_speeds: -1\.0 must be"),
        ("[study]\nspeed = -0.5\n", r"study\.speed = -0\.5 must be positive"),
        ("[study]\nobserver_gains = [inf]\n", r"study\.observer_gains: inf must be a positive"),
        ("[study]\nobserver_gains = [10.0, 10.0]\n", r"\[10\.0, 10\.0\] repeats a value"),
        ('[study]\ntrajectories = ["T1", "T1"]\n', r"study\.trajectories: \['T1', 'T1'\] repeats"),
        ('[study]\nuncertainties = ["U1", "U1"]\n', r"study\.uncertainties: .* repeats a value"),
        ("[study]\ndetection_deadline = 1e-9\n", r"shorter than one sample \(ts = 0\.001 s\)"),
        ('[study]\nobserver_form = "euler"\nobserver_gains = [1500.0]\n', r"pole at -0\.5"),
        ('[study]\nobserver_form = "rk4"\n', r"study\.observer_form = 'rk4': 'rk4' is not one of"),
    ],
)
def test_bad_configs_name_the_key(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=message):
        StudyConfig.from_file(path)


def test_collisions_must_fit_in_the_run():
    config = StudyConfig(
        trajectories=("T1",),
        uncertainties=("U1",),
        differentiations=("D1",),
        duration=2.0,
        collision=CollisionScenario(),
    )
    with pytest.raises(ConfigError, match="last collision ends at 9"):
        run_study(config)


@pytest.mark.slow  # an end-to-end study (or cluster) of its own: 11–14 s
def test_elastic_study_runs_both_formulations():
    """tx40-elastic, fl1 (22) and fl2 (23): the position term K*(δq − δθ) of fl1 stays within its
    bound K*(κ_q + κ_θ)/2 (worst case of two quantizations, no sample may leave it), fl2 has none,
    and ε stays below 1e-2·[2.16, 1.66, 1.03, 0.87, 0.57, 0.34] N·m as in the rigid study."""
    config = StudyConfig(
        robot="tx40-elastic",
        model="elastic",
        trajectories=("T1",),
        uncertainties=("U1",),
        differentiations=("D1",),
        duration=4.0,
        monte_carlo_draws=10,
        collision=CollisionScenario(first=0.5, spacing=0.55, duration=0.3),
    )
    result = run_study(config)
    direct = result.summary[result.summary["detector"].str.startswith("direct")]
    summary = direct.set_index(["formulation", "axis"])
    assert set(result.summary["formulation"]) == {"fl1", "fl2", "total-momentum"}
    assert {"direct-fl1-D1", "direct-fl2-D1"} <= set(result.summary["detector"])
    assert result.comparison is not None
    assert {"direct-fl1-D1", "direct-fl2-D1"} <= set(result.comparison["detector"])
    fl1 = summary.loc["fl1"]
    assert (fl1["position_max"] <= fl1["env_q_max"] * (1 + 1e-9)).all()
    assert (fl1["env_q_max"] > 0).all() and (summary.loc["fl2", "position_max"] == 0).all()
    paper = 1e-2 * np.array([2.16, 1.66, 1.03, 0.87, 0.57, 0.34])
    for formulation in ("fl1", "fl2"):
        assert np.all(summary.loc[formulation, "eps_max"].to_numpy() <= paper)
    assert any(finding.startswith("elastic:") for finding in result.findings)


def test_the_observer_of_a_config_has_its_form_and_sampling_time():
    config = StudyConfig(ts=2e-3, observer_form="trapezoidal")
    assert config.observer(30) == MomentumObserver(30.0, ts=2e-3, form="trapezoidal")


def test_a_trajectory_faster_than_the_joints_allow_is_flagged(tx40_model, caplog):
    """T1 at 8× the paper's speed asks axis 1 for 0.2·2π·0.7·8 ≈ 7.0 rad/s, above tx40's
    5.0 rad/s: a warning names the axis (the run still completes)."""
    from fmus.build import build_plant_fmu
    from workbench.simulation import simulate_trajectory

    config = StudyConfig(speed=8.0, duration=0.2)
    with caplog.at_level("WARNING", logger="workbench.study.configuration"):
        simulate_trajectory(
            build_plant_fmu(tx40_model.robot), tx40_model, "T1", config.simulation()
        )
    assert "passes the velocity limit of tx40 on axes 1 (7.04 > 5.01 rad/s)" in caplog.text


def test_collision_amplitudes_default_to_the_axes_torque_range():
    """Without ``amplitude``: 1 N·m, or 2 % of the axis's tau_max when smaller (reference: the
    Panda's published torque limits, 87 N·m on axes 1-4 and 12 N·m on 5-7, in its robot file);
    with ``amplitude``: that value on every axis; the TX40 (no torque limits) keeps 1 N·m."""
    from identification import load_robot
    from workbench.study.config import CollisionScenario, StudyConfig
    from workbench.study.run import scenario_collisions

    panda = load_robot("panda")
    config = StudyConfig(duration=12.0)
    amplitudes = [c.amplitude for c in scenario_collisions(config, panda)]
    assert amplitudes == [1.0, 1.0, 1.0, 1.0, 0.24, 0.24, 0.24]
    given = StudyConfig(duration=12.0, collision=CollisionScenario(amplitude=0.5))
    assert [c.amplitude for c in scenario_collisions(given, panda)] == [0.5] * 7
    tx40 = [c.amplitude for c in scenario_collisions(StudyConfig(), load_robot("tx40"))]
    assert tx40 == [1.0] * 6


def test_progress_counts_the_steps_the_study_makes():
    """Every step is announced against one total, and the last step reaches it: swept values
    equal to the study's own κ and speed are not run, so not counted (reference: the steps
    counted as they arrive)."""
    config = StudyConfig(
        trajectories=("T1",), uncertainties=("U1",), differentiations=("D1",),
        duration=0.4, monte_carlo_draws=2, observer_gains=(30.0,),
        observer_kappas=(StudyConfig().kappa, 2.4e-5), observer_speeds=(1.0, 2.0),
        collision=CollisionScenario(first=0.1, spacing=0.05, duration=0.02),
    )  # fmt: skip
    steps = []
    run_study(config, progress=lambda stage, done, total: steps.append((stage, done, total)))
    assert [done for _, done, _ in steps] == list(range(1, len(steps) + 1))
    assert {total for *_, total in steps} == {len(steps)}
    assert sum("comparison:" in stage for stage, *_ in steps) == 4  # κ 2.4e-5, speed ×2: 2 each
