"""KUKA LWR 4: URDF against its published parameters, FK of known poses, IK round trips."""
import pathlib
import xml.etree.ElementTree as ElementTree

import numpy as np
import pinocchio as pin
import pytest

from dula_deba_ros.exceptions import ConfigError, InputFileError
from dula_deba_ros.kinematics import kuka

REPO_ROOT = pathlib.Path(__file__).resolve().parents[1]
# Published kinematic parameters (DH d values of the LWR 4), metres, and limits, degrees.
D_BASE_TO_A2 = 0.3105
A2_TO_A4 = 0.4
A4_TO_A6 = 0.39
A6_TO_FLANGE = 0.078
LIMITS_DEG = (170, 120, 170, 120, 170, 120, 170)
REACH = A2_TO_A4 + A4_TO_A6 + A6_TO_FLANGE


@pytest.fixture(scope='module')
def robot():
    """The LWR 4 from the package's default URDF."""
    return kuka.KukaModel.load()


def joints(**by_number):
    """Return joint angles (7,), radians: 0 but for ``a<n>=value`` (1-based axis numbers)."""
    q = np.zeros(7)
    for name, value in by_number.items():
        q[int(name[1:]) - 1] = value
    return q


def test_default_path_is_the_shipped_urdf():
    """Without a path, the model comes from models/ of the source tree."""
    assert kuka.default_urdf_path() == REPO_ROOT / 'models' / 'kuka_lwr4.urdf'


def test_zero_pose_points_straight_up(robot):
    """At q = 0 the flange is on the A1 axis at the sum of the link lengths, unrotated."""
    tool = robot.forward_kinematics(np.zeros(7))
    np.testing.assert_allclose(tool[:3, 3], [0.0, 0.0, D_BASE_TO_A2 + REACH], atol=1e-12)
    np.testing.assert_allclose(tool[:3, :3], np.eye(3), atol=1e-12)
    assert tool[2, 3] == pytest.approx(1.1785)


def test_known_poses(robot):
    """A2 at 90 deg lays the arm horizontal; A4 at 90 deg bends the forearm; A1 yaws it."""
    tool = robot.forward_kinematics(joints(a2=np.pi / 2))
    np.testing.assert_allclose(tool[:3, 3], [-REACH, 0.0, D_BASE_TO_A2], atol=1e-12)
    np.testing.assert_allclose(tool[:3, 2], [-1.0, 0.0, 0.0], atol=1e-12)
    tool = robot.forward_kinematics(joints(a4=np.pi / 2))
    np.testing.assert_allclose(tool[:3, 3], [A4_TO_A6 + A6_TO_FLANGE, 0.0,
                                             D_BASE_TO_A2 + A2_TO_A4], atol=1e-12)
    tool = robot.forward_kinematics(joints(a1=np.pi / 2, a2=np.pi / 2))
    np.testing.assert_allclose(tool[:3, 3], [0.0, -REACH, D_BASE_TO_A2], atol=1e-12)
    # A7 only rolls the flange about its own axis.
    rolled = robot.forward_kinematics(joints(a2=0.3, a7=1.0))
    plain = robot.forward_kinematics(joints(a2=0.3))
    np.testing.assert_allclose(rolled[:3, 3], plain[:3, 3], atol=1e-12)
    np.testing.assert_allclose(rolled[:3, 2], plain[:3, 2], atol=1e-12)


def test_joint_limits_and_urdf_elements(robot):
    """Limits are the published ones; every link has an inertial and a visual for RViz."""
    np.testing.assert_allclose(np.rad2deg(robot.upper_rad), LIMITS_DEG, atol=1e-6)
    np.testing.assert_allclose(np.rad2deg(robot.lower_rad), np.negative(LIMITS_DEG), atol=1e-6)
    assert robot.model.existFrame(kuka.TOOL_FRAME)
    root = ElementTree.parse(robot.path).getroot()
    links = [link for link in root.iter('link') if link.get('name') != kuka.TOOL_FRAME]
    assert len(links) == 8
    for link in links:
        assert float(link.find('inertial/mass').get('value')) > 0, link.get('name')
        assert link.find('visual/geometry') is not None, link.get('name')


def test_jacobian_matches_central_differences(robot):
    """The tool Jacobian's linear rows equal central differences of the FK position."""
    q = np.random.default_rng(4).uniform(0.5 * robot.lower_rad, 0.5 * robot.upper_rad)
    jacobian = robot.jacobian(q)
    step = 1e-6
    numeric = np.stack([
        (robot.forward_kinematics(q + step * e)[:3, 3]
         - robot.forward_kinematics(q - step * e)[:3, 3]) / (2 * step) for e in np.eye(7)],
        axis=1)
    np.testing.assert_allclose(jacobian[:3], numeric, atol=1e-6)


def test_inverse_kinematics_round_trip(robot):
    """IK reaches poses produced by FK from random joint angles, within the joint limits."""
    rng = np.random.default_rng(5)
    for _ in range(10):
        target = robot.forward_kinematics(
            rng.uniform(0.9 * robot.lower_rad, 0.9 * robot.upper_rad))
        result = robot.inverse_kinematics(target, tol=1e-8, restarts=5)
        assert result.success and result.error < 1e-8
        np.testing.assert_allclose(robot.forward_kinematics(result.q), target, atol=1e-7)
        assert np.all(result.q >= robot.lower_rad) and np.all(result.q <= robot.upper_rad)
        assert result.position_error_m < 1e-7 and result.iterations > 0


def test_inverse_kinematics_from_a_nearby_start_converges_fast(robot):
    """Started close to a solution, damped least squares needs few iterations."""
    q_true = joints(a1=0.4, a2=0.7, a3=-0.2, a4=-1.1, a5=0.3, a6=0.8, a7=0.1)
    result = robot.inverse_kinematics(robot.forward_kinematics(q_true), q_true + 0.05)
    assert result.success and result.iterations < 30


def test_unreachable_target_fails_within_limits(robot):
    """A target 3 m away is reported as a failure, with the remaining distance."""
    target = np.eye(4)
    target[:3, 3] = [3.0, 0.0, 0.5]
    result = robot.inverse_kinematics(target, max_iter=100)
    assert not result.success
    assert result.position_error_m > 3.0 - D_BASE_TO_A2 - REACH - 0.2
    assert np.all(result.q >= robot.lower_rad) and np.all(result.q <= robot.upper_rad)


def test_base_placement_moves_the_world_frame():
    """With a base transform, FK is world <- tool and IK takes world targets."""
    base = pin.SE3(pin.rpy.rpyToMatrix(0.0, 0.0, np.pi / 2), np.array([1.0, 2.0, 0.7]))
    moved = kuka.KukaModel.load(base=base.homogeneous)
    q = joints(a2=np.pi / 2)
    np.testing.assert_allclose(moved.forward_kinematics(q)[:3, 3],
                               [1.0, 2.0 - REACH, 0.7 + D_BASE_TO_A2], atol=1e-12)
    result = moved.inverse_kinematics(moved.forward_kinematics(joints(a2=0.5, a4=-1.0)))
    assert result.success


def test_bad_files_and_inputs(robot, tmp_path):
    """Missing, unparsable or foreign URDFs and misshapen inputs raise named errors."""
    with pytest.raises(InputFileError, match='missing.urdf'):
        kuka.KukaModel.load(tmp_path / 'missing.urdf')
    broken = tmp_path / 'broken.urdf'
    broken.write_text('<robot name="x"><link name="a"></robot>')
    with pytest.raises(InputFileError, match='broken.urdf'):
        kuka.KukaModel.load(broken)
    other = tmp_path / 'other.urdf'
    other.write_text('<robot name="x"><link name="a"/><link name="b"/><joint name="j" '
                     'type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>'
                     '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>')
    with pytest.raises(InputFileError, match='lwr_joint_1'):
        kuka.KukaModel.load(other)
    with pytest.raises(ConfigError, match='shape'):
        robot.forward_kinematics(np.zeros(6))
    with pytest.raises(ConfigError, match='4x4'):
        robot.inverse_kinematics(np.eye(3))
