"""Kinematics of the optimizers.

The batched hand chain against Pinocchio, the hand constraint's Jacobian against finite
differences, and reaching a target by damped least squares.
"""
import numpy as np
import pinocchio as pin
import pytest

from dula_deba_ros.ergonomics.joints import JOINT_INDEX, RangeOfMotion
from dula_deba_ros.exceptions import ConfigError
from dula_deba_ros.kinematics.human import HumanModel
from dula_deba_ros.optimization.batch_kinematics import HandChain
from dula_deba_ros.optimization.cem import rotation_errors
from dula_deba_ros.optimization.ik import reach
from dula_deba_ros.optimization.problem import (
    default_free_joints, HAND_FRAMES, hand_target, ProblemConfig)


@pytest.fixture(scope='module')
def human():
    return HumanModel.from_height(1.62)


def random_postures(count, seed=0):
    rom = RangeOfMotion.default()
    return np.deg2rad(np.random.default_rng(seed).uniform(rom.lower_deg, rom.upper_deg,
                                                          (count, 22)))


@pytest.mark.parametrize('side', ['right', 'left'])
def test_hand_chain_equals_pinocchio(human, side):
    frame = HAND_FRAMES[side]
    chain = HandChain(human, frame)
    angles = random_postures(20)
    position, rotation, jacobian = chain.forward(angles, jacobian=True)
    for i, x in enumerate(angles):
        placement, expected = human.placement_and_jacobian(x, frame)
        np.testing.assert_allclose(position[i], placement[:3, 3], atol=1e-6)
        np.testing.assert_allclose(rotation[i], placement[:3, :3], atol=1e-6)
        np.testing.assert_allclose(jacobian[i], expected[:3], atol=1e-6)
    # Without the Jacobian: the same placements; the positions alone, from joint-major rows.
    np.testing.assert_allclose(chain.forward(angles)[0], position)
    np.testing.assert_allclose(chain.positions(np.ascontiguousarray(angles.T)).T, position,
                               rtol=0, atol=1e-12)


def test_rotation_errors_give_the_angle_and_the_way_back():
    target = pin.exp3(np.array([0.1, -0.2, 0.3]))
    turns = np.array([[0.0, 0.0, 0.05], [0.02, -0.01, 0.0], [0.0, 0.0, 0.0]])
    rotations = np.stack([target @ pin.exp3(w) for w in turns])
    angle, error = rotation_errors(rotations, target)
    np.testing.assert_allclose(angle, np.linalg.norm(turns, axis=1), atol=1e-7)
    # The world-frame vector turns the hand back toward the target (to first order).
    for rotation, e, w in zip(rotations, error, turns):
        back = pin.exp3(e) @ rotation
        assert np.linalg.norm(pin.log3(target.T @ back)) < 0.1 * np.linalg.norm(w) + 1e-12


@pytest.mark.parametrize('orientation', [None, 20.0])
def test_constraint_jacobian_equals_finite_differences(human, orientation):
    config = ProblemConfig(orientation_tolerance_deg=orientation)
    start = random_postures(1, seed=1)[0]
    target = np.eye(4)
    target[:3, :3] = pin.exp3(np.array([0.3, 0.1, -0.2])) @ human.forward_kinematics(
        start, (HAND_FRAMES['right'],))[HAND_FRAMES['right']][:3, :3]
    target[:3, 3] = [0.3, -0.2, 1.1]
    constraint = hand_target(human, config, start, target if orientation else target[:3, 3])
    x = random_postures(1, seed=2)[0]
    state = constraint.state(x)
    assert state.constraint.shape == (1 if orientation is None else 2,)
    step = 1e-6
    fd = np.stack([(constraint.state(x + step * e).constraint
                    - constraint.state(x - step * e).constraint) / (2 * step)
                   for e in np.eye(22)], axis=1)
    np.testing.assert_allclose(state.jacobian, fd, rtol=1e-5, atol=1e-3)
    assert state.position_error_m == pytest.approx(np.linalg.norm(state.position_m
                                                                  - target[:3, 3]))


def test_constraint_is_met_inside_the_tolerance_only(human):
    config = ProblemConfig(tolerance_m=0.01)
    start = np.zeros(22)
    constraint = hand_target(human, config, start)
    assert constraint.feasible(constraint.state(start))
    assert constraint.state(start).position_error_m == 0
    moved = start.copy()
    moved[JOINT_INDEX['right_shoulder_flexion']] = np.deg2rad(5)  # about 6 cm at the palm
    assert not constraint.feasible(constraint.state(moved))


def test_reach_moves_only_the_free_joints_onto_the_target(human):
    config = ProblemConfig()
    start = np.zeros(22)
    start[JOINT_INDEX['right_elbow_flexion']] = np.deg2rad(60)
    hand = human.forward_kinematics(start, (HAND_FRAMES['right'],))[HAND_FRAMES['right']]
    target = hand[:3, 3] + [0.1, -0.05, 0.08]
    constraint = hand_target(human, config, start, target)
    free = config.free_index
    result = reach(constraint, start, free, human.lower_rad, human.upper_rad)
    assert result.feasible
    assert result.state.position_error_m <= 0.5 * config.tolerance_m
    fixed = np.setdiff1d(np.arange(22), free)
    np.testing.assert_array_equal(result.angles_rad[fixed], start[fixed])
    assert np.all(result.angles_rad >= human.lower_rad)
    assert np.all(result.angles_rad <= human.upper_rad)


def test_reach_reports_an_unreachable_target(human):
    constraint = hand_target(human, ProblemConfig(), np.zeros(22), np.array([2.0, 0.0, 1.0]))
    result = reach(constraint, np.zeros(22), ProblemConfig().free_index, human.lower_rad,
                   human.upper_rad, max_iterations=30)
    assert not result.feasible
    assert result.state.position_error_m > 1.0


def test_problem_config_validates_once():
    assert ProblemConfig().free_joints == default_free_joints('right')
    assert 'left_elbow_flexion' in default_free_joints('left')
    assert 'right_knee_flexion' not in default_free_joints('right')
    for bad, match in (({'side': 'up'}, 'side'), ({'tolerance_m': 0.0}, 'tolerance_m'),
                       ({'orientation_tolerance_deg': 200.0}, 'orientation'),
                       ({'deadline_s': -1.0}, 'deadline'),
                       ({'free_joints': ('elbow',)}, 'unknown'),
                       ({'free_joints': ()}, 'empty')):
        with pytest.raises(ConfigError, match=match):
            ProblemConfig(**bad)
    with pytest.raises(ConfigError, match='shape'):
        hand_target(HumanModel(), ProblemConfig(), np.zeros(22), np.zeros(2))
