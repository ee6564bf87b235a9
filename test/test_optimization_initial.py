"""Initial postural optimization (paper eq. 2) and interface reconfiguration."""
import numpy as np
import pytest

from dula_deba_ros.ergonomics.joints import JOINT_INDEX
from dula_deba_ros.exceptions import ConfigError
from dula_deba_ros.kinematics.human import HumanModel
from dula_deba_ros.optimization.initial_posture import (
    InitialPostureOptimizer, velocities_from_path)
from dula_deba_ros.optimization.objective import exact_side_scores, ExactObjective

DT_S = 0.1


@pytest.fixture(scope='module')
def human():
    return HumanModel.from_height(1.75)


@pytest.fixture(scope='module')
def circle():
    # A 10 cm circle in the frontal plane, 2 s.
    t = np.linspace(0, 2 * np.pi, 21)
    path = np.stack([0 * t, 0.1 * np.cos(t) - 0.1, 0.1 * np.sin(t)], axis=-1)
    return velocities_from_path(path, DT_S)


def start_posture():
    x = np.zeros(22)
    for name, value in dict(trunk_flexion=25, neck_flexion=25, right_shoulder_flexion=50,
                            right_shoulder_abduction=35, right_elbow_flexion=50,
                            right_wrist_flexion=20).items():
        x[JOINT_INDEX[name]] = np.deg2rad(value)
    return x


def small(human, **kwargs):
    return InitialPostureOptimizer(ExactObjective('rula'), human, population=64, iterations=5,
                                   **kwargs)


def test_rollout_keeps_the_hand_on_the_path(human, circle):
    optimizer = small(human)
    starts = np.stack([start_posture(), np.zeros(22)])
    trajectories, errors = optimizer.rollout(starts, circle, DT_S)
    assert trajectories.shape == (2, len(circle) + 1, 22)
    assert errors.max() < 0.005
    hands = optimizer.chain.forward(trajectories[0])[0]
    path = hands[0] + np.concatenate([np.zeros((1, 3)), np.cumsum(circle * DT_S, axis=0)])
    np.testing.assert_allclose(hands, path, atol=0.005)
    # Only the free joints move.
    fixed = np.setdiff1d(np.arange(22), optimizer.free_index)
    np.testing.assert_array_equal(trajectories[:, :, fixed],
                                  np.repeat(starts[:, None, fixed], len(circle) + 1, axis=1))


def test_initial_posture_lowers_the_summed_risk(human, circle):
    optimizer = small(human)
    result = optimizer.solve(start_posture(), circle, DT_S)
    assert result.success, result.message
    assert result.solver == 'initial-cem'
    assert result.trajectory_rad.shape == (len(circle) + 1, 22)
    np.testing.assert_array_equal(result.trajectory_rad[0], result.posture_rad)
    assert result.exact_after < result.exact_before
    assert result.exact_after == exact_side_scores('rula', result.trajectory_rad, 'right').sum()
    assert result.hand_error_m <= 0.005
    start_hand = optimizer.chain.forward(start_posture()[None])[0][0]
    assert np.linalg.norm(result.hand_position_m - start_hand) <= 0.25 + 1e-9


def test_a_fixed_path_start_is_kept(human, circle):
    optimizer = small(human)
    anchor = optimizer.chain.forward(start_posture()[None])[0][0] + [0.03, 0.02, 0.0]
    result = optimizer.solve(start_posture(), circle, DT_S, start_position_m=anchor)
    assert result.success, result.message
    assert np.linalg.norm(result.hand_position_m - anchor) <= 0.005


def test_reconfiguration_optimizes_the_rest_of_the_task(human, circle):
    optimizer = small(human)
    first = optimizer.solve(start_posture(), circle, DT_S)
    pause = 10
    again = optimizer.reconfigure(first.trajectory_rad[pause], circle, DT_S, pause * DT_S)
    assert again.success, again.message
    assert again.trajectory_rad.shape == (len(circle) - pause + 1, 22)
    assert again.exact_after <= again.exact_before
    late = optimizer.reconfigure(start_posture(), circle, DT_S, 99.0)
    assert late.status == 'invalid_input' and 'pause time' in late.message


def test_bad_inputs_are_results(human, circle):
    optimizer = small(human)
    for start, velocities, dt in ((np.zeros(5), circle, DT_S),
                                  (start_posture(), np.zeros((4, 2)), DT_S),
                                  (start_posture(), circle, 0.0),
                                  (start_posture(), circle * np.nan, DT_S)):
        result = optimizer.solve(start, velocities, dt)
        assert not result.success and result.status == 'invalid_input'
    unreachable = optimizer.solve(start_posture(), circle * 40, DT_S)
    assert unreachable.status == 'infeasible_target'
    assert 'tracks the path' in unreachable.message


def test_settings_and_paths_are_checked(human):
    with pytest.raises(ConfigError):
        InitialPostureOptimizer(ExactObjective('rula'), human, population=1)
    with pytest.raises(ConfigError):
        velocities_from_path(np.zeros((1, 3)), DT_S)
    np.testing.assert_allclose(velocities_from_path(np.array([[0, 0, 0], [0.1, 0, 0]]), 0.5),
                               [[0.2, 0, 0]])
