"""``[detector]`` uncertainty and bounds: every U-configuration the study accepts, and
``bounds = "limits"`` on robots without acceleration (or velocity) limits.

References: the paper's draw of a U-configuration (Section IV: %σ_i ~ U(0, max_percent)),
checked on the drawn σ against the true base parameters (exact up to float rounding, 1e-9 %);
the study's own draw of the same named configuration and seed (bit-identical χ*); the robot's
``qd_max`` for the v_max of ``"limits"`` (exact).
"""

from __future__ import annotations

import numpy as np
import pytest

from filters.errors import ConfigError
from identification import DynamicModel, load_robot
from tests.helpers import MINIMAL_JOINT, write_robot
from workbench.deploy import DetectorConfig, detector_parts
from workbench.deploy.online import causal_bounds
from workbench.study.config import StudyConfig
from workbench.study.configuration import draw_parameters


def test_a_user_defined_uncertainty_of_the_study_is_drawn_as_the_study_draws_it(tx40_model):
    document = {
        "detector": {"uncertainty": "U3", "seed": 4},
        "study": {"seed": 4, "uncertainty": {"U3": {"max_percent": 10.0}}},
    }
    config = DetectorConfig.from_mapping(document, source="d.toml")
    drawn = detector_parts(config).uncertainty
    study = StudyConfig.from_mapping({"study": document["study"]})
    expected = draw_parameters(study.uncertainty_configuration("U3"), tx40_model, 4)
    np.testing.assert_array_equal(drawn.estimate, expected.estimate)
    nonzero = drawn.true_values != 0.0
    percent = 100.0 * drawn.std[nonzero] / np.abs(drawn.true_values[nonzero])
    assert drawn.label == "U3"
    assert percent.max() <= 10.0 + 1e-9 and percent.max() > 5.0, "beyond U1's 5 %, within 10 %"


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ({"uncertainty": "U9"}, r"d.toml: detector.uncertainty = 'U9' is not one of U1, U2, "
                                r"estimate \(more by \[study.uncertainty.NAME\]"),
        ({"uncertainty": "estimate"}, r"d.toml: detector.uncertainty = 'estimate' needs "
                                      r"detector.estimate"),
        ({"bounds": "limits"}, r"d.toml: detector.bounds = 'limits' needs detector.a_max, one "
                               r"value per axis \(v_max is the robot's qd_max; robots carry no "
                               r"acceleration limits\)"),
    ],
    ids=["unknown", "estimate without file", "limits without a_max"],
)  # fmt: skip
def test_bad_uncertainty_and_bounds_are_refused_naming_file_key_value(table, message):
    with pytest.raises(ConfigError, match=message):
        DetectorConfig.from_mapping({"detector": table}, source="d.toml")


def test_limits_take_the_robots_velocity_limits(tx40_model):
    a_max = [4.0, 4.0, 5.0, 6.0, 6.0, 7.0]
    config = DetectorConfig.from_mapping({"detector": {"bounds": "limits", "a_max": a_max}})
    v_max, accelerations = causal_bounds(config, tx40_model).joint
    np.testing.assert_array_equal(v_max, tx40_model.robot.qd_max)
    np.testing.assert_array_equal(accelerations, a_max)


def test_limits_on_a_robot_without_velocity_limits_name_the_joint(tmp_path):
    """The detector and the study alike (the same causal choice)."""
    robot = write_robot(tmp_path, MINIMAL_JOINT + "qd_max = 2.0\n")
    table = {"robot": str(robot), "bounds": "limits", "a_max": [1.0, 1.0]}
    config = DetectorConfig.from_mapping({"detector": table}, source="d.toml")
    model = DynamicModel(load_robot(str(robot)))
    message = (r"{}: {} = 'limits' takes v_max from the robot's qd_max, and .*arm.toml gives no "
               r"qd_max for joint\(s\) '1': add qd_max")  # fmt: skip
    with pytest.raises(ConfigError, match=message.format("d.toml", "detector.bounds")):
        causal_bounds(config, model)
    study = {"robot": str(robot), "bounds_from": "limits", "a_max": [1.0, 1.0]}
    with pytest.raises(ConfigError, match=message.format("s.toml", "study.bounds_from")):
        StudyConfig.from_mapping({"study": study}, source="s.toml").analysis()
