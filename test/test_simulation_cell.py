"""The simulated teleoperation cell without ROS: tasks, motion model, motion scale, clutch."""
import numpy as np
import pytest

from dula_deba_ros.ergonomics.joints import JOINT_INDEX
from dula_deba_ros.exceptions import ConfigError
from dula_deba_ros.kinematics.human import HumanModel
from dula_deba_ros.simulation.cell import CellConfig, default_start_rad
from dula_deba_ros.simulation.human_motion import accepted_goal, HumanMotion, MotionConfig
from dula_deba_ros.simulation.tasks import make_task, PickAndPlace, ValveTurning, Welding
from dula_deba_ros.simulation.teleop_cell import TeleopCell

DT_S = 0.02


@pytest.fixture(scope='module')
def human():
    """One human model for the module (loading it takes a moment)."""
    return HumanModel(1.75)


def run(cell, seconds, dt_s=DT_S):
    """Step ``cell`` for ``seconds`` (or until done); return the states."""
    states = []
    for _ in range(int(round(seconds / dt_s))):
        states.append(cell.step(dt_s))
        if cell.phase == 'done':
            break
    return states


@pytest.mark.parametrize('task', ['pick_and_place', 'valve_turning', 'welding'])
def test_every_task_type_completes_and_the_follower_tracks_scaled(human, task):
    cell = TeleopCell(CellConfig(task=task, motion_scale=2.0), human)
    first = cell.state
    states = run(cell, 30.0)
    assert states[-1].phase == 'done' and states[-1].progress == 1.0
    assert 2.0 < states[-1].time_s < 20.0
    progress = [s.progress for s in states]
    assert max(np.diff(progress)) <= 0.5 and progress[0] < 0.2
    for state in states[::25]:
        # The leader is in the operator's hand; the follower moves twice as far as the leader.
        np.testing.assert_allclose(state.leader_tool[:3, 3], state.hand[:3, 3], atol=1e-3)
        np.testing.assert_allclose(
            state.follower_tool[:3, 3] - first.follower_tool[:3, 3],
            2.0 * (state.leader_tool[:3, 3] - first.leader_tool[:3, 3]), atol=2e-3)


def test_welding_reference_moves_at_its_speed_whatever_the_tool_does():
    task = Welding(start_m=np.zeros(3), length_m=0.3, reference_speed_mps=0.05)
    for _ in range(50):
        reference = task.target(np.zeros(3), 0.02)
    assert task.error_m == pytest.approx(0.05 * 1.0)
    np.testing.assert_allclose(reference, [0.0, 0.05, 0.0])
    assert task.progress == 0.0


def test_valve_turns_only_while_the_tool_is_on_the_rim():
    task = ValveTurning(start_m=np.zeros(3), radius_m=0.1, speed_deg_s=90.0)
    off_rim = np.array([0.0, 0.0, 0.05])
    for _ in range(20):
        rim = task.target(off_rim, 0.05)
    assert task.progress == 0.0
    np.testing.assert_allclose(rim, np.zeros(3), atol=1e-12)
    for _ in range(20):
        rim = task.target(rim, 0.05)
    assert task.progress == pytest.approx(90.0 / 360.0, abs=0.02)
    assert np.linalg.norm(rim - np.array([0.0, 0.0, -0.1])) == pytest.approx(0.1)


def test_pick_and_place_counts_a_goal_after_its_dwell():
    task = PickAndPlace(start_m=np.zeros(3), goals_m=((0.1, 0.0, 0.0), (0.0, 0.0, 0.0)),
                        dwell_s=0.2)
    position = np.zeros(3)
    for _ in range(30):
        position = task.target(position, 0.05)
    assert task.progress >= 0.5
    assert np.linalg.norm(position) < 0.1


def test_accepted_goal_is_alpha_of_the_way():
    start, optimal = np.zeros(22), np.full(22, 0.4)
    np.testing.assert_allclose(accepted_goal(start, optimal, 0.25), np.full(22, 0.1))
    np.testing.assert_allclose(accepted_goal(start, optimal, 0.0), start)
    with pytest.raises(ConfigError, match='acceptance'):
        accepted_goal(start, optimal, 1.5)


def test_posture_drift_stays_in_the_null_space_of_the_hand(human):
    motion = HumanMotion(human, MotionConfig(posture_gain_per_s=2.0))
    start = default_start_rad()
    goal = start.copy()
    goal[JOINT_INDEX['trunk_flexion']] = 0.0
    goal[JOINT_INDEX['neck_flexion']] = 0.0
    hand = motion.hand(start)[:3, 3]
    q = start
    for _ in range(100):
        q = motion.step(q, DT_S, hand, goal)
    assert np.linalg.norm(motion.hand(q)[:3, 3] - hand) < 2e-3
    assert abs(q[JOINT_INDEX['trunk_flexion']]) < 0.5 * start[JOINT_INDEX['trunk_flexion']]
    assert np.all(q >= human.lower_rad - 1e-12) and np.all(q <= human.upper_rad + 1e-12)


def test_clutch_holds_the_follower_and_reanchors_without_a_jump(human):
    cell = TeleopCell(CellConfig(task='welding', clutch_threshold_rad=0.1), human)
    run(cell, 1.0)
    optimal = cell.state.human_rad.copy()
    optimal[JOINT_INDEX['trunk_flexion']] = 0.0
    optimal[JOINT_INDEX['right_shoulder_abduction']] = 0.0
    cell.suggest(optimal)
    assert cell.phase == 'clutch' and cell.clutches == 1
    held = cell.state.follower_tool.copy()
    states = run(cell, 4.0)
    clutched = [s for s in states if s.phase == 'clutch']
    assert clutched and all(np.allclose(s.follower_tool, held) for s in clutched)
    assert any(s.phase == 'task' for s in states)
    # The operator reached the accepted posture (alpha = 1: the suggestion itself).
    after = next(s for s in states if s.phase == 'task')
    assert np.linalg.norm(after.human_rad - optimal) < 0.05
    index = states.index(after)
    jump = np.linalg.norm(after.follower_tool[:3, 3] - held[:3, 3])
    assert jump < 0.02, f'follower jumped {jump} m at step {index} after the clutch'


def test_zero_acceptance_ignores_the_suggestion(human):
    plain = TeleopCell(CellConfig(task='welding'), human)
    deaf = TeleopCell(CellConfig(task='welding', acceptance=0.0), human)
    run(plain, 0.5)
    run(deaf, 0.5)
    deaf.suggest(np.zeros(22))
    assert deaf.phase == 'task'
    a, b = run(plain, 1.0), run(deaf, 1.0)
    np.testing.assert_allclose(a[-1].human_rad, b[-1].human_rad, atol=1e-12)


def test_bad_configuration_is_named():
    with pytest.raises(ConfigError, match='task must be one of'):
        CellConfig(task='juggling')
    with pytest.raises(ConfigError, match='acceptance'):
        CellConfig(acceptance=-0.1)
    with pytest.raises(ConfigError, match='task must be one of'):
        make_task('juggling', np.zeros(3))
