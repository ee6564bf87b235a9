"""The simulated teleoperation cell of the paper: operator, leader KUKA, follower KUKA, task.

The operator (the human model) holds the leader's tool in one hand; the leader follows the hand
(inverse kinematics every step). The follower tracks the leader's tool with a motion scale::

    p_follower = a_follower + scale * (p_leader - a_leader)
    R_follower = R_a_follower * R_a_leader^T * R_leader

about the anchors ``a`` (both tools' poses when teleoperation last engaged). The operator
drives the follower through the task (:mod:`~dula_deba_ros.simulation.tasks`) by moving the hand
(:mod:`~dula_deba_ros.simulation.human_motion`). A posture suggestion (``q*``) is accepted in
part (``acceptance``); when it is far from the current posture and ``auto_clutch`` is on, the
operator clutches: the follower holds still, the operator moves to the accepted posture with
the leader in hand, and on release the anchors are taken again, so the follower does not jump.

World frame: the human model's (x forward, y left, z up, floor at z = 0). The leader stands in
front of the operator, facing them; the follower stands ``follower_offset_m`` away.
"""
from dataclasses import dataclass

import numpy as np

from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS, posture_from_mapping
from dula_deba_ros.exceptions import check_positive, ConfigError
from dula_deba_ros.simulation.human_motion import MotionConfig
from dula_deba_ros.simulation.tasks import TASK_TYPES

# A reaching posture that RULA scores high (bent trunk, raised and abducted arm), degrees.
DEFAULT_START_DEG = {
    'trunk_flexion': 25.0, 'neck_flexion': 25.0, 'right_shoulder_flexion': 70.0,
    'right_shoulder_abduction': 35.0, 'right_elbow_flexion': 50.0, 'right_wrist_flexion': 20.0,
    'left_elbow_flexion': 20.0, 'right_knee_flexion': 5.0, 'left_knee_flexion': 5.0,
}
# Robot joint angles (rad) at the start: the follower's, and the leader's, which holds the
# operator's hand there.
FOLLOWER_HOME_RAD = np.array([0.0, 0.6, 0.0, -1.3, 0.0, 0.7, 0.0])
LEADER_HOME_RAD = np.array([0.0, 0.5, 0.0, -1.2, 0.0, 0.6, 0.0])


def default_start_rad() -> np.ndarray:
    """Return :data:`DEFAULT_START_DEG` as a canonical posture, (22,), radians."""
    return np.deg2rad(posture_from_mapping(DEFAULT_START_DEG, neutral=CANONICAL_JOINTS))


def yaw_transform(angle_rad: float, translation) -> np.ndarray:
    """A transform: rotation about z by ``angle_rad``, then ``translation`` (m)."""
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    out = np.eye(4)
    out[:2, :2] = [[c, -s], [s, c]]
    out[:3, 3] = translation
    return out


@dataclass(frozen=True)
class CellConfig:
    """The cell's set-up.

    Attributes:
        task: One of :data:`~dula_deba_ros.simulation.tasks.TASK_TYPES`.
        motion_scale: Follower displacement per leader displacement.
        acceptance: Alpha of the motion model, 0..1.
        auto_clutch: Clutch to reconfigure when a suggestion is farther than
            ``clutch_threshold_rad`` (norm over the 22 joints).
        clutch_threshold_rad: See ``auto_clutch``.
        reconfigured_rad: The reconfiguration ends this close to the accepted posture.
        max_clutch_s: ... or after this long.
        human_height_m: Operator's body height, m.
        motion: Parameters of the motion model.
        follower_offset_m: Follower base position in the world frame, m.
    """

    task: str = 'pick_and_place'
    motion_scale: float = 1.5
    acceptance: float = 1.0
    auto_clutch: bool = True
    clutch_threshold_rad: float = 0.3
    reconfigured_rad: float = 0.05
    max_clutch_s: float = 3.0
    human_height_m: float = 1.75
    motion: MotionConfig = MotionConfig()
    follower_offset_m: tuple = (2.5, 0.0, 0.5)

    def __post_init__(self):
        """Check the values."""
        if self.task not in TASK_TYPES:
            raise ConfigError(f'task must be one of {TASK_TYPES}, got {self.task!r}')
        check_positive('motion_scale', self.motion_scale)
        if not 0.0 <= self.acceptance <= 1.0:
            raise ConfigError(f'acceptance must be in [0, 1], got {self.acceptance}')
        for name in ('clutch_threshold_rad', 'reconfigured_rad', 'max_clutch_s'):
            check_positive(name, getattr(self, name))


@dataclass(frozen=True)
class CellState:
    """A snapshot of the cell.

    Attributes:
        time_s: Simulated time since the start, s.
        phase: ``'task'``, ``'clutch'`` or ``'done'``.
        human_rad: Operator posture, (22,), radians.
        leader_q: Leader joint angles, (7,), radians.
        follower_q: Follower joint angles, (7,), radians.
        hand: Operator's hand placement, (4, 4), world, m.
        leader_tool: Leader tool placement, (4, 4).
        follower_tool: Follower tool placement, (4, 4).
        follower_target_m: Where the task wants the follower's tool, (3,), m.
        progress: Task progress, 0..1.
        task_error_m: Distance from the task's reference, m.
        clutches: Reconfigurations so far.
    """

    time_s: float
    phase: str
    human_rad: np.ndarray
    leader_q: np.ndarray
    follower_q: np.ndarray
    hand: np.ndarray
    leader_tool: np.ndarray
    follower_tool: np.ndarray
    follower_target_m: np.ndarray
    progress: float
    task_error_m: float
    clutches: int
