"""Mutation evidence: deliberate faults, each applied to a copy of the source tree, and the
tests that must catch it run against the copy in a child process.

A fault is one exact text replacement in one file (it must occur once, so that a change of the
code under it is noticed here rather than silently testing nothing). The child runs pytest on
the named tests with the copy first on the import path; the mutant is caught when every named
test fails. The same tests pass on the unchanged tree (they are part of the suite). The
children run two at a time (the machine's two cores), each on one BLAS thread.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
TREE = ("filters", "identification", "fmus", "reports", "workbench", "tests", "pyproject.toml")
RESIDUALS = "workbench/detection/residuals.py"
MOMENTUM = "workbench/detection/momentum.py"
ENVELOPES = "workbench/detection/envelopes.py"
T_RESIDUALS = "tests/test_residuals_envelopes.py"
T_OBSERVER = "tests/test_momentum_observer.py"
T_ELASTIC = "tests/test_elastic_residuals.py"
SIGMA_P_TESTS = (
    f"{T_RESIDUALS}::test_parametric_envelope_holds_at_the_gaussian_rate",
    "tests/test_study.py::test_coverage_reports_online_and_true_state_rates",
    "tests/test_momentum_comparison.py::"
    "test_observer_parametric_coverage_at_true_states_is_near_nominal",
)
"""The coverage checks at the true states: the direct residual's, the study's, the observer's."""


@dataclass(frozen=True)
class Mutant:
    """One deliberate fault: ``old`` replaced by ``new`` in ``path``; ``tests`` must catch it."""

    name: str
    path: str
    old: str
    new: str
    tests: tuple[str, ...]


MUTANTS = (
    Mutant(
        "δτ^d without its Coriolis term (21)", RESIDUALS,
        '        + np.einsum("kij,kj->ki", model.coriolis_matrix(q, qd, star, shared=shared),'
        " dqd)\n",
        "",
        (f"{T_RESIDUALS}::test_differentiation_error_is_equation_21",
         f"{T_RESIDUALS}::test_approximation_gap_is_its_measured_size"),
    ),
    Mutant(
        "δτ^d with M*, C* at the true positions instead of q*", RESIDUALS,
        "            model, states, chunk, star, dqd[chunk], dqdd[chunk], shared=shared\n",
        "            model, EstimatedStates(q, states.qd, states.qdd, states.scheme), chunk, star,"
        " dqd[chunk], dqdd[chunk], shared=shared\n",
        (f"{T_RESIDUALS}::test_differentiation_error_is_equation_21",),
    ),
    Mutant(
        "the observer's δr^d with its sign swapped", MOMENTUM,
        '"differentiation": est_star - true_star,',
        '"differentiation": true_star - est_star,',
        (f"{T_OBSERVER}::test_error_terms_split_the_residual",),
    ),
    Mutant(
        "L[τ_ext] of τ_ext one sample late (wrong reference for δr_T)", MOMENTUM,
        "lagged = observer.lag(np.asarray(record.tau_ext, dtype=float))",
        "lagged = observer.lag(np.roll(np.asarray(record.tau_ext, dtype=float), 1, axis=0))",
        (f"{T_OBSERVER}::test_error_terms_split_the_residual",),
    ),
    Mutant(
        "Σ of the estimate inflated 1.21× (σ 10 % too large)", "identification/least_squares.py",
        "        covariance=covariance,\n",
        "        covariance=1.21 * covariance,\n",
        ("tests/test_identification_estimation.py::"
         "test_errors_are_consistent_with_the_reported_covariance",),
    ),
    Mutant(
        "σ_p 10 % too small", ENVELOPES,
        "    return np.sqrt(np.maximum(variance, 0.0)).reshape(regressor.shape[:2])",
        "    return 0.9 * np.sqrt(np.maximum(variance, 0.0)).reshape(regressor.shape[:2])",
        SIGMA_P_TESTS,
    ),
    Mutant(
        "σ_p 10 % too large", ENVELOPES,
        "    return np.sqrt(np.maximum(variance, 0.0)).reshape(regressor.shape[:2])",
        "    return 1.1 * np.sqrt(np.maximum(variance, 0.0)).reshape(regressor.shape[:2])",
        SIGMA_P_TESTS,
    ),
    Mutant(
        "a tap of D1 (11) shifted by one sample", "filters/schemes.py",
        'return DiscreteFilter((a, b, 0.0, -b, -a), (1.0,), ts, name="D1")',
        'return DiscreteFilter((a, 0.0, b, -b, -a), (1.0,), ts, name="D1")',
        ("tests/test_filters_schemes.py::test_d1_coefficients_eq_11",
         "tests/test_filters_frequency.py"),
    ),
    Mutant(
        "settle samples off by one", "workbench/detection/settings.py",
        "    return round(settle_time / ts)\n",
        "    return round(settle_time / ts) + 1\n",
        ("tests/test_settle_samples.py",),
    ),
    Mutant(
        "a block's value references in reverse order (wrong value reference)", "fmus/variables.py",
        "        return [v.value_reference for v in variables]\n",
        "        return [v.value_reference for v in variables[::-1]]\n",
        ("tests/test_fmu_plant.py::test_rigid_open_loop_equals_forward_dynamics_with_rk4",),
    ),
    Mutant(
        "the elastic threshold without fl1's position term", ENVELOPES,
        "            total = total + self.position\n",
        "            total = total + 0.0 * self.position\n",
        (f"{T_ELASTIC}::test_threshold_covers_the_residual_with_exact_parameters[fl1]",),
    ),
    Mutant(
        "fl2's envelope without J_mot* δθ̈", "workbench/detection/elastic_envelopes.py",
        "            + np.abs(inertia) * bounds_t.total_dd\n",
        "",
        (f"{T_ELASTIC}::test_error_terms_stay_inside_their_envelopes[fl2]",),
    ),
    Mutant(
        "[study] paths taken from the working directory", "workbench/study/validation.py",
        "            study[key] = path_from_file(study[key], folder)\n",
        "            study[key] = study[key]\n",
        ("tests/test_config_paths.py::test_study_paths_are_taken_from_the_config_folder",),
    ),
)  # fmt: skip


def _copy_tree(target: Path) -> Path:
    ignore = shutil.ignore_patterns("__pycache__", ".hypothesis", "*.egg-info", ".pytest_cache")
    for name in TREE:
        source = ROOT / name
        if source.is_dir():
            shutil.copytree(source, target / name, ignore=ignore)
        else:
            shutil.copy2(source, target / name)
    return target


def _apply(tree: Path, mutant: Mutant) -> None:
    path = tree / mutant.path
    text = path.read_text(encoding="utf-8")
    assert text.count(mutant.old) == 1, f"{mutant.path}: the text to mutate is not there once"
    path.write_text(text.replace(mutant.old, mutant.new), encoding="utf-8")


def _run_tests(tree: Path, tests: tuple[str, ...]) -> subprocess.CompletedProcess:
    env = {
        **os.environ, "PYTHONPATH": str(tree), "PYTHONDONTWRITEBYTECODE": "1",
        "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1",
    }  # fmt: skip
    command = [  # -n 0: one process (no pytest-xdist workers), the mutants run two at a time
        sys.executable, "-m", "pytest", "-q", "-rf", "-p", "no:cacheprovider", "-n", "0", "-m", "",
    ]  # fmt: skip
    return subprocess.run(
        [*command, *tests], cwd=tree, env=env, capture_output=True, text=True, timeout=600
    )


def _mutate_and_run(folder: Path, mutant: Mutant) -> subprocess.CompletedProcess:
    tree = _copy_tree(folder / "tree")
    _apply(tree, mutant)
    return _run_tests(tree, mutant.tests)


@pytest.fixture(scope="module")
def outcomes(tmp_path_factory):
    """Every mutant's child run, started up front two at a time: name → future."""
    pool = ThreadPoolExecutor(max_workers=2)
    futures = {
        m.name: pool.submit(_mutate_and_run, tmp_path_factory.mktemp("mutant"), m) for m in MUTANTS
    }
    yield futures
    pool.shutdown(wait=True, cancel_futures=True)


def test_the_child_imports_the_copy(tmp_path):
    """The child process imports the mutated copy, not the installed tree."""
    tree = _copy_tree(tmp_path / "tree")
    code = "import workbench, filters; print(workbench.__file__); print(filters.__file__)"
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=tree, env={**os.environ, "PYTHONPATH": str(tree)},
        capture_output=True, text=True, check=True,
    )  # fmt: skip
    for line in done.stdout.split():
        assert Path(line).is_relative_to(tree), line


@pytest.mark.parametrize("mutant", MUTANTS, ids=[m.name for m in MUTANTS])
def test_mutant_is_caught(outcomes, mutant):
    """Every test named for the fault fails on the mutated copy (and only for test failures:
    exit status 1, not a collection or usage error)."""
    done = outcomes[mutant.name].result()
    failed = set(re.findall(r"^FAILED (\S+)", done.stdout, flags=re.MULTILINE))
    summary = done.stdout.strip().splitlines()[-1] if done.stdout.strip() else done.stderr
    assert done.returncode == 1, f"{mutant.name}: not caught ({summary})\n{done.stdout[-3000:]}"
    for test in mutant.tests:
        assert any(f == test or f.startswith((f"{test}::", f"{test}[")) for f in failed), (
            f"{mutant.name}: {test} did not fail; failed: {sorted(failed)}"
        )
    print(f"{mutant.name}: caught by {', '.join(sorted(failed))}")
