"""Base parameters: counts, names and regrouping, checked against an independent rank count.

Reference for the counts: the numerical rank of Pinocchio's link regressor (``pin``) stacked over
random states, augmented with the drive columns (q̈_j, q̇_j, sign q̇_j), and the counts in
``reference/robots.md`` (36 link base parameters of 60 for both the TX40 and the Puma 560).
"""

from __future__ import annotations

import numpy as np
import pytest

from identification import DynamicModel, catalog_path, load_robot
from identification.base_parameters import rank_of
from tests.helpers import random_states
from workbench.bench.pinocchio_peer import PinocchioPeer


def _pinocchio_observations(name: str, *, drive: bool) -> np.ndarray:
    robot = load_robot(name)
    peer = PinocchioPeer(catalog_path(name))
    q, qd, qdd = random_states(robot, 150, seed=20)
    blocks = []
    for a, b, c in zip(q, qd, qdd, strict=True):
        columns = [peer.torque_regressor(a, b, c)]
        if drive:
            columns += [np.diag(c), np.diag(b), np.diag(np.sign(b))]
        blocks.append(np.hstack(columns))
    observations = np.vstack(blocks)
    # Columns at rounding level (cos(π/2) ≈ 6e-17 in the placements) are zero columns.
    norms = np.linalg.norm(observations, axis=0)
    keep = norms > 1e-8 * norms.max()
    return observations[:, keep] / norms[keep]


@pytest.mark.parametrize("name", ["tx40", "puma560"])
def test_link_base_parameter_count_is_36(name):
    """36 of 60 (robots.md), by the rank of Pinocchio's regressor (relative tolerance 1e-8)."""
    assert rank_of(_pinocchio_observations(name, drive=False))[0] == 36


@pytest.mark.parametrize("name", ["tx40", "puma560"])
def test_base_parameter_count_matches_pinocchio_rank(name, tx40_model, puma_model):
    model = {"tx40": tx40_model, "puma560": puma_model}[name]
    rank, gap = rank_of(_pinocchio_observations(name, drive=True))
    assert model.n_b == rank == 52
    assert model.base.rank_gap > 1e6 and gap > 1e6  # the rank is not a tolerance artefact


def test_tx40_regrouping_follows_khalil(tx40_model):
    """Khalil & Dombre's rules ([15], §12.3): Ia1 and YY2 go into ZZ1, XX2R = XX2 − YY2 − d3² ΣM,
    MX2R = MX2 + d3 ΣM (d3 = 0.225 m); YY_j, MZ_j, M_j of the later links are regrouped."""
    base = tx40_model.base
    frame = base.to_frame().set_index("name")["combination"]
    assert "+1·Ia1" in frame["ZZ1R"] and "+1·YY2" in frame["ZZ1R"]
    row = base.regrouping[base.names.index("XX2R")]
    column = base.standard_names.index
    np.testing.assert_allclose(row[column("YY2")], -1.0, atol=1e-12)
    np.testing.assert_allclose(row[column("M3")], -(0.225**2), atol=1e-10)
    np.testing.assert_allclose(
        base.regrouping[base.names.index("MX2R")][column("M4")], 0.225, atol=1e-10
    )
    for dropped in ("YY2", "MZ3", "M3", "YY6", "MZ6", "M6", "Ia1", "Ia2"):
        assert dropped not in base.names and dropped + "R" not in base.names
    assert base.names[:3] == ("ZZ1R", "Fv1", "Fs1")


def test_base_values_reproduce_the_dynamics_of_any_standard_vector(tx40_model):
    """χ_b = K X for a random X: φ χ_b = Y X (1e-10, the regrouping coefficients are least-squares
    solutions rounded below 1e-10). Regrouping is exact for any X."""
    rng = np.random.default_rng(21)
    standard = rng.normal(size=len(tx40_model.standard_values))
    q, qd, qdd = random_states(tx40_model.robot, 20, seed=22)
    np.testing.assert_allclose(
        tx40_model.regressor(q, qd, qdd) @ tx40_model.base.from_standard(standard),
        tx40_model.standard_regressor(q, qd, qdd) @ standard,
        rtol=1e-10,
        atol=1e-10,
    )


def test_base_parameters_do_not_depend_on_the_seed():
    """Another set of random states finds the same base columns (the rank gap is ≥ 1e6)."""
    robot = load_robot("tx40")
    first = DynamicModel(robot, evaluation="mapped", seed=0).base
    second = DynamicModel(robot, evaluation="mapped", seed=99).base
    assert first.names == second.names
    np.testing.assert_allclose(first.regrouping, second.regrouping, atol=1e-9)
