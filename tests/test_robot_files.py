"""Robot description files: the catalog, the two inertial forms, and every rejected case."""

from __future__ import annotations

import math

import numpy as np
import pytest

from filters.errors import ConfigError, WorkbenchError
from identification import RobotFileError, catalog_names, catalog_path, load_robot
from identification.geometry import inertial_from_com, transform_inertial
from tests.helpers import MINIMAL_JOINT, write_robot


def joint_with(replace: dict[str, str] | None = None, *, drop=(), extra: str = "") -> str:
    lines = []
    for line in MINIMAL_JOINT.strip().splitlines():
        key = line.split("=")[0].strip()
        if key in drop:
            continue
        if replace and key in replace:
            line = f"{key} = {replace[key]}"
        lines.append(line)
    return "\n" + "\n".join(lines) + "\n" + extra


def test_catalog_lists_the_required_robots():
    assert {"tx40", "tx40-elastic", "puma560"} <= set(catalog_names())
    assert load_robot().name == "tx40"  # the default robot


def test_load_robot_takes_a_path_as_well_as_a_name(tmp_path):
    path = write_robot(tmp_path, joint_with())
    assert load_robot(path).n == 2
    assert load_robot(str(path)).source == path
    assert load_robot("tx40").source == catalog_path("tx40")


def test_unknown_catalog_name_lists_the_catalog():
    with pytest.raises(RobotFileError, match="tx40-elastic"):
        load_robot("tx41")


def test_centre_of_mass_form_converts_by_the_parallel_axis_theorem(tmp_path):
    """mass, com, inertia_com give XX … M by J_O = I_c + m(|c|²1 − ccᵀ) (exact to rounding)."""
    body = joint_with(
        drop=("XX", "XY", "XZ", "YY", "YZ", "ZZ", "MX", "MY", "MZ", "M"),
        extra="mass = 2.0\ncom = [0.1, -0.2, 0.3]\n"
        "inertia_com = [0.03, 0.001, 0.0, 0.04, 0.002, 0.05]\n",
    )
    inertial = load_robot(write_robot(tmp_path, body)).joints[1].inertial
    c = np.array([0.1, -0.2, 0.3])
    by_hand = np.array(
        [
            0.03 + 2.0 * (c[1] ** 2 + c[2] ** 2),
            0.001 - 2.0 * c[0] * c[1],
            -2.0 * c[0] * c[2],
            0.04 + 2.0 * (c[0] ** 2 + c[2] ** 2),
            0.002 - 2.0 * c[1] * c[2],
            0.05 + 2.0 * (c[0] ** 2 + c[1] ** 2),
            *(2.0 * c),
            2.0,
        ]
    )
    np.testing.assert_allclose(inertial, by_hand, rtol=1e-14, atol=1e-16)


def test_inertial_transform_agrees_with_centre_of_mass_route():
    """Moving parameters to another frame directly equals moving mass, COM and I_c (1e-14)."""
    rng = np.random.default_rng(40)
    rotation = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    translation = rng.normal(size=3)
    com, mass = rng.normal(size=3), 1.7
    inertia_com = np.diag([0.2, 0.3, 0.4])
    direct = transform_inertial(inertial_from_com(mass, com, inertia_com), rotation, translation)
    via_com = inertial_from_com(
        mass, rotation @ com + translation, rotation @ inertia_com @ rotation.T
    )
    np.testing.assert_allclose(direct, via_com, rtol=1e-13, atol=1e-14)


REJECTED = [
    ("unknown key", joint_with(extra="colour = 1.0\n"), "colour"),
    ("missing key", joint_with(drop=("Fv",)), "Fv"),
    ("missing DH key", joint_with(drop=("alpha",)), "alpha"),
    (
        "wrong length",
        joint_with(
            drop=("XX", "XY", "XZ", "YY", "YZ", "ZZ", "MX", "MY", "MZ", "M"),
            extra="mass = 1.0\ncom = [0.0, 0.0]\ninertia_com = [1, 0, 0, 1, 0, 1]\n",
        ),
        "com",
    ),
    ("non-finite", joint_with({"Fv": "nan"}), "Fv"),
    ("infinite", joint_with({"ZZ": "inf"}), "ZZ"),
    ("not a number", joint_with({"Ia": '"heavy"'}), "Ia"),
    ("negative mass", joint_with({"M": "-1.0"}), "M"),
    ("not positive semi-definite", joint_with({"XX": "-0.5"}), "XX"),
    (
        "triangle inequality",
        joint_with({"XX": "0.001", "YY": "0.001", "ZZ": "0.01", "MX": "0.0"}),
        "XX",
    ),
    ("negative friction", joint_with({"Fs": "-0.1"}), "Fs"),
    ("empty range", joint_with({"q_min": "1.0", "q_max": "-1.0"}), "q_max"),
    (
        "elastic unknown key",
        joint_with(
            drop=("Fv", "Fs"),
            extra="[joint.elastic]\nK = 1e4\nFvm = 0.1\nFsm = 0.1\n"
            "Fva = 0.1\nFsa = 0.1\nKK = 3.0\n",
        ),
        "elastic.KK",
    ),
    (
        "elastic missing key",
        joint_with(
            drop=("Fv", "Fs"), extra="[joint.elastic]\nK = 1e4\nFvm = 0.1\nFsm = 0.1\nFva = 0.1\n"
        ),
        "elastic.Fsa",
    ),
    (
        "elastic stiffness",
        joint_with(
            drop=("Fv", "Fs"),
            extra="[joint.elastic]\nK = -1e4\nFvm = 0.1\nFsm = 0.1\nFva = 0.1\nFsa = 0.1\n",
        ),
        "elastic.K",
    ),
]


@pytest.mark.parametrize(("case", "body", "field"), REJECTED, ids=[r[0] for r in REJECTED])
def test_bad_joint_is_rejected_naming_file_joint_and_field(tmp_path, case, body, field):
    path = write_robot(tmp_path, body)
    with pytest.raises(RobotFileError) as raised:
        load_robot(path)
    message = str(raised.value)
    assert str(path) in message and "joint 2" in message and f"'{field}'" in message, message
    assert raised.value.field == field and raised.value.joint == "2"
    assert isinstance(raised.value, ConfigError | WorkbenchError | ValueError)


ROBOT_REJECTED = [
    ("missing gravity", 'name = "arm"\n', "gravity"),
    ("gravity length", 'name = "arm"\ngravity = [0.0, -9.81]\n', "gravity"),
    ("unknown robot key", 'name = "arm"\ngravity = [0, 0, -9.81]\nspeed = 1\n', "speed"),
    (
        "convention",
        'name = "arm"\ngravity = [0, 0, -9.81]\nconvention = "sideways"\n',
        "convention",
    ),
    (
        "base key",
        'name = "arm"\ngravity = [0, 0, -9.81]\n[base]\nshift = [0, 0, 1]\n',
        "base.shift",
    ),
]


@pytest.mark.parametrize(
    ("case", "header", "field"), ROBOT_REJECTED, ids=[r[0] for r in ROBOT_REJECTED]
)
def test_bad_robot_table_is_rejected_naming_the_field(tmp_path, case, header, field):
    path = write_robot(tmp_path, joint_with(), header=header)
    if "[base]" in header:  # the [base] table must come after the joints' array in this layout
        path.write_text(
            header.split("[base]")[0] + MINIMAL_JOINT * 2 + "[base]" + header.split("[base]")[1]
        )
    with pytest.raises(RobotFileError, match=rf"{path}.*'{field}'"):
        load_robot(path)


def test_invalid_toml_names_the_file(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("name = \n")
    with pytest.raises(RobotFileError, match=r"broken\.toml: is not valid TOML"):
        load_robot(path)


def test_standard_dh_file_without_elastic_data_refuses_elastic_model():
    from identification import DynamicModel

    with pytest.raises(ConfigError, match="no elastic data"):
        DynamicModel(load_robot("puma560"), elastic=True)


def test_catalog_limits_are_in_radians():
    robot = load_robot("tx40")
    np.testing.assert_allclose(robot.q_limits[1], np.radians([-125.0, 125.0]), rtol=1e-15)
    np.testing.assert_allclose(robot.qd_max[5], math.radians(700.0), rtol=1e-15)


def test_joint_entries_that_are_not_tables_are_refused(tmp_path):
    path = tmp_path / "arm.toml"
    path.write_text('name = "arm"\ngravity = [0.0, 0.0, -9.81]\njoint = [1, 2]\n')
    with pytest.raises(RobotFileError, match=r"arm\.toml, field 'joint': entry 1 is 1"):
        load_robot(path)
