"""Every key of ``[study]`` changes the study's outcome: a small study run with the key at its
default and at another value gives different tables (slow: one co-simulated study per key).

Reference: the same small study with every key at its value below; a key whose change moves
nothing in the summary, collision, coverage and comparison tables or the verdicts is inert and
fails here. Keys tested elsewhere on their own: ``fmu``, ``map`` (tests/test_fmu_swap_in.py),
``estimate`` (tests/test_main_job.py), ``filters_file`` (tests/test_readme_commands.py).
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from workbench.study.config import StudyConfig
from workbench.study.run import run_study

# one pytest-xdist worker runs this module: its module fixtures are costly to build twice
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("test_study_keys")]

BASE = {
    "robot": '"tx40"', "model": '"rigid"', "trajectories": '["T1"]', "uncertainties": '["U1"]',
    "differentiations": '["D1"]', "duration": "1.6", "monte_carlo_draws": "5",
    "observer_gains": "[30.0]", "observer_kappas": "[]", "observer_speeds": "[]",
    "collision.first": "0.3", "collision.spacing": "0.2", "collision.duration": "0.1",
}  # fmt: skip
"""The small study every key is changed from (keys not named: their defaults)."""

AWKWARD = Path(__file__).parent / "robots" / "awkward_arm.urdf"
T12, U12, D12 = '["T1", "T2"]', '["U1", "U2"]', '["D1", "D2"]'
ELASTIC = {"robot": '"tx40-elastic"', "model": '"elastic"'}
CHANGES = {
    "robot": ({}, {"robot": '"puma560"'}),
    "model": ({}, ELASTIC),
    "formulations": (ELASTIC, {"formulations": '["fl2"]'}),
    "trajectories": ({}, {"trajectories": '["T2"]'}),
    "uncertainties": ({}, {"uncertainties": '["U2"]'}),
    "differentiations": ({}, {"differentiations": '["D2"]'}),
    "duration": ({}, {"duration": "1.8"}),
    "speed": ({}, {"speed": "1.5"}),
    "ts": ({}, {"ts": "0.002"}),
    "kappa": ({}, {"kappa": "2.4e-5"}),
    "k": ({}, {"k": "2.0"}),
    "seed": ({}, {"seed": "1"}),
    "settle_time": ({}, {"settle_time": "0.3"}),
    "bounds_from": ({}, {"bounds_from": '"motion"'}),
    "monte_carlo_draws": ({}, {"monte_carlo_draws": "7"}),
    "observer_gains": ({}, {"observer_gains": "[10.0]"}),
    "observer_kappas": ({}, {"observer_kappas": "[2.4e-5]"}),
    "observer_speeds": ({}, {"observer_speeds": "[2.0]"}),
    "detection_deadline": ({}, {"detection_deadline": "0.01"}),
    "observer_form": ({}, {"observer_form": '"euler"'}),
    "kalman_intensities": ({}, {"kalman_intensities": "[100.0]"}),
    "kalman_model": ({"kalman_intensities": "[1e4]"}, {"kalman_model": '"integrated"'}),
    "kalman_gain": ({"kalman_intensities": "[100.0]"}, {"kalman_gain": '"steady-state"'}),
    "collision.trajectory": ({"trajectories": T12}, {"collision.trajectory": '"T2"'}),
    "collision.uncertainty": ({"uncertainties": U12}, {"collision.uncertainty": '"U2"'}),
    "collision.differentiation": (
        {"differentiations": D12}, {"collision.differentiation": '"D2"'}
    ),
    "collision.amplitude": ({}, {"collision.amplitude": "0.5"}),
    "collision.duration": ({}, {"collision.duration": "0.15"}),
    "collision.first": ({}, {"collision.first": "0.25"}),
    "collision.spacing": ({}, {"collision.spacing": "0.21"}),
    "tip": ({"robot": f'"{AWKWARD.as_posix()}"', "tip": '"link2"'}, {"tip": '"link3"'}),
}  # fmt: skip
"""Key → (the context both runs share, the change of the key), as TOML values: a collision on
T2 needs T2 among the trajectories, ``formulations`` the elastic model, ``tip`` a URDF robot."""


def _config(**values: str) -> str:
    keys = BASE | values
    study = [f"{k} = {v}" for k, v in keys.items() if not k.startswith("collision.")]
    collision = [f"{k[10:]} = {v}" for k, v in keys.items() if k.startswith("collision.")]
    return "\n".join(["[study]", *study, "[study.collision]", *collision, ""])


def _outcome(text: str) -> dict[str, pd.DataFrame | str]:
    study = run_study(StudyConfig.from_text(text, source="<study keys>"))
    comparison = study.comparison
    return {
        "summary": study.summary,
        "collision": study.collision,
        "coverage": study.coverage,
        "comparison": comparison if comparison is not None else pd.DataFrame(),
        "verdicts": study.headline().text(),
    }


@pytest.fixture(scope="module")
def base_outcome(compiled_cache):
    """The base study (every key at its value in :data:`BASE`), shared by the keys without
    context."""
    return _outcome(_config())


def _differs(a, b) -> bool:
    if isinstance(a, str):
        return a != b
    try:
        pd.testing.assert_frame_equal(a, b)
    except AssertionError:
        return True
    return False


@pytest.mark.parametrize("key", list(CHANGES))
def test_key_changes_the_outcome(base_outcome, key):
    """The study with ``key`` changed differs from the same study without the change in at
    least one table."""
    context, change = CHANGES[key]
    base = _outcome(_config(**context)) if context else base_outcome
    changed = _outcome(_config(**(context | change)))
    moved = [name for name in base if _differs(base[name], changed[name])]
    assert moved, f"study.{key} changed nothing in {', '.join(base)}"
