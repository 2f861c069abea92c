"""URDF import: the chain, its dynamics against Pinocchio's own URDF parser, and bad files.

Reference: Pinocchio (``pin``) reads the same URDF with its own parser
(``pin.buildModelFromUrdf``, which merges fixed joints into their parent body) and locks the joints
off the chain with ``pin.buildReducedModel`` at q = 0; M (CRBA), g and the rigid τ (RNEA plus the
URDF's damping and friction) are compared at seeded random states. Tolerance: 1e-9 relative to
the largest entry (agreement is measured near 1e-14). The base-parameter count is checked against
the numerical rank of Pinocchio's stacked torque regressor with the drive columns, found by SVD
with a relative tolerance of 1e-8 (design.md's rank rule).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from identification import DynamicModel, RobotFileError, load_robot
from identification.robot_data import resolve_urdf
from identification.urdf import UrdfError, read_urdf
from identification.urdf_chain import read_urdf_robot, rotation_from_z_to
from tests.helpers import assert_relative_close, random_states
from workbench.cli import main

pin = pytest.importorskip("pinocchio")

AWKWARD = Path(__file__).parent / "robots" / "awkward_arm.urdf"
RTOL = 1e-9
RANK_RTOL = 1e-8


def _robot_data(relative: str) -> Path:
    try:
        path = resolve_urdf(f"example-robot-data:{relative}")
    except Exception as error:  # the test extra installs it; say so when it is missing
        pytest.skip(f"example-robot-data is not installed ({error})")
    return path


CASES = {
    "awkward-tool": (lambda: AWKWARD, "tool"),
    "awkward-n3": (lambda: AWKWARD, "link3"),
    "awkward-n2": (lambda: AWKWARD, "link2"),
    "panda": (lambda: _robot_data("panda_description/urdf/panda.urdf"), "panda_hand"),
    "ur5": (lambda: _robot_data("ur_description/urdf/ur5_robot.urdf"), None),
}


class PinocchioChain:
    """Pinocchio's reduced model of a URDF, with the joints of our chain kept."""

    def __init__(self, path: Path, robot):
        full = pin.buildModelFromUrdf(str(path))
        kept = [joint.name for joint in robot.joints]
        locked = [full.getJointId(name) for name in full.names[1:] if name not in kept]
        self.model = pin.buildReducedModel(full, locked, pin.neutral(full)) if locked else full
        self.data = self.model.createData()
        assert list(self.model.names[1:]) == kept
        self.viscous = np.array([joint.Fv for joint in robot.joints])
        self.coulomb = np.array([joint.Fs for joint in robot.joints])

    def configuration(self, q):
        """Pinocchio's q: continuous joints are (cos q, sin q)."""
        values = []
        for j, joint in enumerate(self.model.joints[1:]):
            values += [np.cos(q[j]), np.sin(q[j])] if joint.nq == 2 else [q[j]]
        return np.array(values)

    def mass_matrix(self, q):
        mass = pin.crba(self.model, self.data, self.configuration(q))
        return np.triu(mass) + np.triu(mass, 1).T

    def gravity(self, q):
        return pin.computeGeneralizedGravity(self.model, self.data, self.configuration(q))

    def torque(self, q, qd, qdd):
        tau = pin.rnea(self.model, self.data, self.configuration(q), qd, qdd)
        return tau + self.viscous * qd + self.coulomb * np.sign(qd)

    def regressor(self, q, qd, qdd):
        return pin.computeJointTorqueRegressor(
            self.model, self.data, self.configuration(q), qd, qdd
        )


@pytest.fixture(scope="module", params=sorted(CASES))
def case(request, compiled_cache):
    locate, tip = CASES[request.param]
    path = locate()
    robot = read_urdf_robot(path, tip=tip)
    return robot, DynamicModel(robot, evaluation="mapped"), PinocchioChain(path, robot)


def test_mass_matrix_matches_pinocchio(case):
    robot, model, peer = case
    q, _, _ = random_states(robot, 20, seed=11)
    expected = np.array([peer.mass_matrix(row) for row in q])
    assert_relative_close(model.mass_matrix(q), expected, rtol=RTOL, scale_axis=(1, 2))


def test_gravity_matches_pinocchio(case):
    robot, model, peer = case
    q, _, _ = random_states(robot, 20, seed=12)
    expected = np.array([peer.gravity(row) for row in q])
    assert_relative_close(model.gravity(q), expected, rtol=RTOL, scale_axis=1)


def test_rigid_torque_matches_pinocchio(case):
    robot, model, peer = case
    q, qd, qdd = random_states(robot, 20, seed=13)
    expected = np.array([peer.torque(*state) for state in zip(q, qd, qdd, strict=True)])
    assert_relative_close(model.inverse_dynamics(q, qd, qdd), expected, rtol=RTOL, scale_axis=1)


def test_base_parameter_count_is_the_numerical_rank(case):
    """n_b equals the rank of [Pinocchio's link regressor, Ia q̈, Fv q̇, Fs sign q̇] columns."""
    robot, model, peer = case
    q, qd, qdd = random_states(robot, 60, seed=14)
    rows = [
        np.hstack(
            [
                peer.regressor(*state),
                np.diag(state[2]),
                np.diag(state[1]),
                np.diag(np.sign(state[1])),
            ]
        )
        for state in zip(q, qd, qdd, strict=True)
    ]
    singular = np.linalg.svd(np.vstack(rows), compute_uv=False)
    assert int(np.sum(singular > RANK_RTOL * singular[0])) == model.n_b


def test_chain_keeps_urdf_names_limits_and_friction():
    robot = read_urdf_robot(AWKWARD, tip="tool")
    assert [joint.name for joint in robot.joints] == [
        "shoulder_yaw",
        "shoulder_pitch",
        "elbow",
        "wrist",
    ]
    assert robot.name == "awkward_arm" and robot.tip == "tool"
    first, _, elbow, wrist = robot.joints
    assert (first.Fv, first.Fs, first.Ia) == (0.8, 1.2, 0.0)
    assert first.q_limits == (-2.5, 2.0) and first.qd_max == 2.5 and first.tau_max == 80.0
    assert elbow.q_limits == (-np.pi, np.pi)  # continuous: the stated default range
    assert (wrist.Fv, wrist.Fs) == (0.0, 0.0)  # no <dynamics>


def test_tip_beyond_fixed_joints_gives_the_same_chain():
    by_link = read_urdf_robot(AWKWARD, tip="link4")
    by_tool = read_urdf_robot(AWKWARD, tip="tool")
    np.testing.assert_array_equal(
        np.array([j.inertial for j in by_link.joints]),
        np.array([j.inertial for j in by_tool.joints]),
    )


@pytest.mark.parametrize("seed", range(5))
def test_rotation_from_z_to_puts_z_on_the_axis(seed):
    """Reference: R e_z = a, Rᵀ R = 1, det R = 1 to 1e-14 (exact algebra in double precision)."""
    axis = np.random.default_rng(seed).normal(size=3)
    axis /= np.linalg.norm(axis)
    for a in (axis, -axis, np.array([0.0, 0.0, -1.0]), np.array([0.0, 0.0, 1.0])):
        rotation = rotation_from_z_to(a)
        np.testing.assert_allclose(rotation @ [0.0, 0.0, 1.0], a, atol=1e-14)
        np.testing.assert_allclose(rotation.T @ rotation, np.eye(3), atol=1e-14)
        np.testing.assert_allclose(np.linalg.det(rotation), 1.0, atol=1e-14)


# ---- bad files: each raises UrdfError naming the place -------------------------------------

LINK = """<link name="{name}"><inertial><origin xyz="0 0 0.1" rpy="0 0 0"/>
<mass value="{mass}"/><inertia ixx="{ixx}" ixy="0" ixz="0" iyy="{iyy}" iyz="0" izz="{izz}"/>
</inertial></link>"""
JOINT = """<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>
<origin xyz="0 0 0.2" rpy="0 0 0"/><axis xyz="0 1 0"/>{extra}
<limit lower="-1" upper="1" effort="10" velocity="2"/></joint>"""


def _link(name, mass=1.0, ixx=0.01, iyy=0.01, izz=0.01):
    return LINK.format(name=name, mass=mass, ixx=ixx, iyy=iyy, izz=izz)


def _joint(name, parent, child, kind="revolute", extra=""):
    return JOINT.format(name=name, kind=kind, parent=parent, child=child, extra=extra)


def _write(tmp_path, *elements, name="bad"):
    path = tmp_path / f"{name}.urdf"
    path.write_text(f'<?xml version="1.0"?>\n<robot name="{name}">{"".join(elements)}</robot>')
    return path


def _two_links(tmp_path, **link_b):
    return _write(tmp_path, _link("a"), _link("b", **link_b), _joint("j1", "a", "b"))


def test_malformed_xml_is_refused(tmp_path):
    path = tmp_path / "broken.urdf"
    path.write_text('<robot name="x"><link name="a"></robot>')
    with pytest.raises(UrdfError, match=r"broken\.urdf: is not well-formed XML"):
        read_urdf(path)


def test_missing_file_is_refused(tmp_path):
    with pytest.raises(UrdfError, match="cannot be read"):
        read_urdf(tmp_path / "absent.urdf")


def test_zero_mass_with_inertia_is_refused(tmp_path):
    with pytest.raises(UrdfError, match=r"link 'b', field 'inertial/mass': mass is zero"):
        read_urdf(_two_links(tmp_path, mass=0.0))


def test_negative_principal_moment_is_refused(tmp_path):
    with pytest.raises(UrdfError, match=r"link 'b', field 'inertial/inertia'.*negative"):
        read_urdf(_two_links(tmp_path, ixx=-0.01))


def test_triangle_inequality_violation_is_refused(tmp_path):
    with pytest.raises(UrdfError, match=r"link 'b', field 'inertial/inertia'.*triangle"):
        read_urdf(_two_links(tmp_path, ixx=0.01, iyy=0.01, izz=0.05))


def test_moving_body_without_inertial_is_refused(tmp_path):
    path = _write(tmp_path, _link("a"), '<link name="b"/>', _joint("j1", "a", "b"))
    with pytest.raises(UrdfError, match=r"joint 'j1', field 'inertial'.*links b"):
        read_urdf_robot(path)


def test_unknown_tip_is_refused():
    with pytest.raises(UrdfError, match=r"field 'tip': tip link 'hand' is not a link"):
        read_urdf_robot(AWKWARD, tip="hand")


def test_branching_tree_without_tip_lists_the_candidates():
    with pytest.raises(UrdfError, match=r"branch at link 'link2'.*aux_tip, finger_a, finger_b"):
        read_urdf_robot(AWKWARD)


def test_prismatic_joint_on_the_chain_is_refused():
    with pytest.raises(UrdfError, match=r"joint 'finger_a_slide', field 'type': prismatic"):
        read_urdf_robot(AWKWARD, tip="finger_a")


def test_mimic_joint_on_the_chain_is_refused():
    with pytest.raises(UrdfError, match=r"joint 'aux_mimic', field 'mimic'"):
        read_urdf_robot(AWKWARD, tip="aux_tip")


def test_loop_is_refused(tmp_path):
    path = _write(
        tmp_path,
        _link("a"),
        _link("b"),
        _link("c"),
        _joint("j1", "a", "b"),
        _joint("j2", "b", "c"),
        _joint("j3", "c", "b"),
    )
    with pytest.raises(UrdfError, match=r"link 'b'.*two parent joints"):
        read_urdf(path)


def test_cycle_without_root_is_refused(tmp_path):
    path = _write(tmp_path, _link("a"), _link("b"), _joint("j1", "a", "b"), _joint("j2", "b", "a"))
    with pytest.raises(UrdfError, match="loop"):
        read_urdf(path)


def test_unknown_child_link_is_refused(tmp_path):
    path = _write(tmp_path, _link("a"), _joint("j1", "a", "ghost"))
    with pytest.raises(UrdfError, match=r"joint 'j1', field 'child'.*'ghost'"):
        read_urdf(path)


def test_zero_axis_is_refused(tmp_path):
    joint = _joint("j1", "a", "b").replace('<axis xyz="0 1 0"/>', '<axis xyz="0 0 0"/>')
    path = _write(tmp_path, _link("a"), _link("b"), joint)
    with pytest.raises(UrdfError, match=r"joint 'j1', field 'axis'"):
        read_urdf(path)


def test_revolute_joint_without_limits_is_refused(tmp_path):
    joint = _joint("j1", "a", "b").replace('lower="-1" upper="1" ', "")
    path = _write(tmp_path, _link("a"), _link("b"), joint)
    with pytest.raises(UrdfError, match=r"joint 'j1', field 'limit/lower'"):
        read_urdf_robot(path)


# ---- robot files that name a URDF, load_robot ----------------------------------------------


def _robot_file(tmp_path, text: str) -> Path:
    (tmp_path / "arm.urdf").write_text(AWKWARD.read_text())
    path = tmp_path / "arm.toml"
    path.write_text(text)
    return path


def test_urdf_only_robot_file_is_a_complete_robot(tmp_path):
    path = _robot_file(tmp_path, 'urdf = "arm.urdf"\ntip = "tool"\n')
    robot = load_robot(path)
    direct = read_urdf_robot(AWKWARD, tip="tool")
    assert robot.name == "awkward_arm" and robot.source == path and robot.n == 4
    np.testing.assert_array_equal(robot.standard_parameters(), direct.standard_parameters())


def test_robot_file_overrides_joint_values(tmp_path):
    path = _robot_file(
        tmp_path,
        'urdf = "arm.urdf"\ntip = "link3"\nname = "mine"\n'
        "[controller]\nkp = [1.0, 2.0, 3.0]\n"
        '[[joint]]\nname = "elbow"\nIa = 0.05\nFv = 0.1\nq_min = -1.0\nq_max = 2.0\n'
        'tau_max = 20.0\n[[joint]]\nname = "shoulder_yaw"\nFs = 0.0\nqd_max = 1.5\n',
    )
    robot = load_robot(path)
    yaw, pitch, elbow = robot.joints
    assert robot.name == "mine"
    assert (elbow.Ia, elbow.Fv, elbow.Fs) == (0.05, 0.1, 0.7)  # Fs kept from <dynamics>
    assert elbow.q_limits == (-1.0, 2.0) and elbow.tau_max == 20.0
    assert (yaw.Fv, yaw.Fs, yaw.qd_max) == (0.8, 0.0, 1.5)
    assert pitch.Ia == 0.0
    np.testing.assert_array_equal(robot.pid_gains["kp"], [1.0, 2.0, 3.0])


def test_robot_file_with_elastic_joints_builds_the_elastic_model(tmp_path):
    elastic = "[joint.elastic]\nK = 5000.0\nFvm = 0.2\nFsm = 0.3\nFva = 0.1\nFsa = 0.1\n"
    joints = "".join(
        f'[[joint]]\nname = "{name}"\nIa = 0.02\n{elastic}'
        for name in ("shoulder_yaw", "shoulder_pitch")
    )
    robot = load_robot(_robot_file(tmp_path, f'urdf = "arm.urdf"\ntip = "link2"\n{joints}'))
    assert robot.is_elastic and robot.joints[0].Fv == pytest.approx(0.3)
    model = DynamicModel(robot, elastic=True, evaluation="mapped")
    assert model.n == 2


def test_load_robot_reads_a_urdf_with_a_tip():
    robot = load_robot(str(AWKWARD), tip="link3")
    assert robot.n == 3 and robot.tip == "link3"


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ('urdf = "absent.urdf"\n', r"field 'urdf': URDF file .*absent\.urdf.* does not exist"),
        ('urdf = "arm.urdf"\ntip = "tool"\ncolour = 1\n', r"field 'colour': unknown key"),
        ('urdf = "arm.urdf"\ntip = "tool"\n[[joint]]\nIa = 1.0\n', r"entry 1 needs the URDF"),
        (
            'urdf = "arm.urdf"\ntip = "link2"\n[[joint]]\nname = "elbow"\n',
            r"joint 'elbow'.*not a joint of the chain to 'link2'",
        ),
        (
            'urdf = "arm.urdf"\ntip = "tool"\n[[joint]]\nname = "wrist"\nFv = -1.0\n',
            r"joint wrist, field 'Fv': value -1.0 must be non-negative",
        ),
        (
            'urdf = "arm.urdf"\ntip = "tool"\n[[joint]]\nname = "wrist"\n'
            "q_min = 1.0\nq_max = 0.0\n",
            r"joint 'wrist', field 'limit': range \[1.0, 0.0\] is empty",
        ),
        (
            'urdf = "arm.urdf"\ntip = "tool"\n[[joint]]\nname = "wrist"\nFv = 1.0\n'
            "[joint.elastic]\nK = 1.0\nFvm = 0.0\nFsm = 0.0\nFva = 0.0\nFsa = 0.0\n",
            r"joint wrist, field 'Fv': give the friction of an elastic joint",
        ),
        ('urdf = "arm.urdf"\n', r"arm\.urdf, field 'tip': the movable joints branch"),
        ('urdf = "arm.urdf"\ntip = "tool"\n[controller]\nkp = [1.0]\n', r"controller\.kp"),
    ],
)
def test_bad_robot_file_names_the_field(tmp_path, text, match):
    with pytest.raises(RobotFileError, match=match):
        load_robot(_robot_file(tmp_path, text))


def test_tip_of_a_dh_robot_is_refused():
    with pytest.raises(RobotFileError, match="a tip link needs a robot file with urdf"):
        load_robot("tx40", tip="tool")


# ---- workbench robots import / describe -----------------------------------------------------


def test_robots_import_writes_a_file_that_loads_to_the_same_robot(tmp_path, capsys):
    output = tmp_path / "sub" / "arm.toml"
    assert main(["robots", "import", str(AWKWARD), "--tip", "link3", "-o", str(output)]) == 0
    text = output.read_text()
    assert 'tip = "link3"' in text and "# Ia = 0.0" in text and "# [joint.elastic]" in text
    robot = load_robot(output)
    direct = read_urdf_robot(AWKWARD, tip="link3")
    np.testing.assert_array_equal(robot.standard_parameters(), direct.standard_parameters())
    np.testing.assert_array_equal(robot.q_limits, direct.q_limits)
    assert main(["robots", "import", str(AWKWARD), "--tip", "link3", "-o", str(output)]) == 2
    assert "exists (use --force" in capsys.readouterr().err


def test_robots_import_of_a_branching_urdf_names_the_candidates(tmp_path, capsys):
    assert main(["robots", "import", str(AWKWARD), "-o", str(tmp_path / "arm.toml")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("workbench robots: error:") and "aux_tip, finger_a, finger_b" in err


def test_robots_json_states_the_derived_defaults(capsys):
    assert main(["robots", str(AWKWARD), "--tip", "tool", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    defaults = summary["defaults"]
    assert summary["joint_names"][-1] == "wrist" and summary["tip"] == "tool"
    assert defaults["collision_amplitude"] == [1.0, 1.0, 0.8, 0.2]  # 2 % of 40 and 10 N·m
    assert defaults["trajectory_frequency"] == [0.7, 0.6, 0.5, 0.4]
    assert (
        len(defaults["controller"]["kp"]) == 4 and "triple pole" in defaults["controller"]["rule"]
    )


def test_robot_file_home_posture_is_read_and_checked(tmp_path):
    path = _robot_file(tmp_path, 'urdf = "arm.urdf"\ntip = "link2"\nhome = [0.5, -0.5]\n')
    np.testing.assert_array_equal(load_robot(path).home, [0.5, -0.5])
    bad = _robot_file(tmp_path, 'urdf = "arm.urdf"\ntip = "link2"\nhome = [0.5, -2.0]\n')
    with pytest.raises(RobotFileError, match=r"field 'home': value -2.0 of joint shoulder_pitch"):
        load_robot(bad)
