"""``workbench report identification ESTIMATE.json``: the identification part alone."""

from __future__ import annotations

import numpy as np
import pandas as pd

from identification import DynamicModel, load_robot
from identification.least_squares import estimate
from identification.observation import observation_problem
from tests.helpers import random_states
from workbench.cli import main


def test_identification_report_tables_equal_the_estimate(tmp_path, compiled_cache):
    """The parameter table written with the report equals the estimate's own (1e-15 relative:
    CSV at full precision)."""
    model = DynamicModel(load_robot("tx40"))
    q, qd, qdd = random_states(model.robot, 300, seed=80)
    tau = model.inverse_dynamics(q, qd, qdd) + np.random.default_rng(81).normal(size=q.shape) * 0.1
    result = estimate(observation_problem(model, (q, qd, qdd), tau))
    path = result.save(tmp_path / "estimate.json")
    assert main(["report", "identification", str(path), "--out", str(tmp_path / "rep")]) == 0
    html = (tmp_path / "rep" / "report.html").read_text()
    assert "Identification" in html and "ZZ1R" in html and "data:image/png;base64," in html
    table = pd.read_csv(tmp_path / "rep" / "tables" / "estimate.csv", index_col="parameter")
    expected = result.to_frame()
    np.testing.assert_allclose(table["value"], expected["value"], rtol=1e-15)
    np.testing.assert_allclose(table["percent_std"], expected["percent_std"], rtol=1e-15)
    assert (tmp_path / "rep" / "figures" / "percent_std.png").exists()
