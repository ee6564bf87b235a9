"""The teleoperation cell stepped in time; see :mod:`dula_deba_ros.simulation.cell`. No ROS."""
from typing import Optional

import numpy as np

from dula_deba_ros.exceptions import check_positive, ConfigError
from dula_deba_ros.kinematics.human import HumanModel
from dula_deba_ros.kinematics.kuka import KukaModel
from dula_deba_ros.simulation.cell import (
    CellConfig, CellState, default_start_rad, FOLLOWER_HOME_RAD, LEADER_HOME_RAD,
    yaw_transform)
from dula_deba_ros.simulation.human_motion import accepted_goal, HumanMotion
from dula_deba_ros.simulation.tasks import make_task

_IK = dict(tol=1e-5, max_iter=40)


class TeleopCell:
    """Operator, leader, follower and task, advanced by :meth:`step`.

    Args:
        config: The set-up.
        human: The operator's kinematic model (default: built from ``config.human_height_m``).
    """

    def __init__(self, config: CellConfig = CellConfig(), human: Optional[HumanModel] = None):
        """Place the robots around the operator's start posture and start the task."""
        self.config = config
        self.human = human or HumanModel(config.human_height_m)
        self.motion = HumanMotion(self.human, config.motion)
        self._start = np.clip(default_start_rad(), self.human.lower_rad, self.human.upper_rad)
        hand = self.motion.hand(self._start)
        # The leader faces the operator, placed so that its home configuration holds the hand.
        probe = KukaModel.load(base=yaw_transform(np.pi, (0.0, 0.0, 0.0)))
        home_tool = probe.forward_kinematics(LEADER_HOME_RAD)
        self.leader = KukaModel.load(base=yaw_transform(np.pi, hand[:3, 3] - home_tool[:3, 3]))
        self.follower = KukaModel.load(base=yaw_transform(0.0, config.follower_offset_m))
        leader_tool = self.leader.forward_kinematics(LEADER_HOME_RAD)
        # The grasp: the leader tool's pose in the hand frame, kept for the whole run.
        self._grasp = np.linalg.inv(hand) @ leader_tool
        self._grasp[:3, 3] = 0.0
        self.reset()

    def reset(self) -> CellState:
        """Start the task again from the start posture."""
        self.time_s = 0.0
        self.phase = 'task'
        self.clutches = 0
        self._q = self._start.copy()
        self._goal = None
        self._manual = False
        self._clutch_s = 0.0
        self._leader_q = LEADER_HOME_RAD.copy()
        self._follower_q = FOLLOWER_HOME_RAD.copy()
        self._update_leader()
        self._follower_tool = self.follower.forward_kinematics(self._follower_q)
        self.task = make_task(self.config.task, self._follower_tool[:3, 3])
        self._follower_target = self._follower_tool[:3, 3].copy()
        self._anchor()
        return self.state

    def _anchor(self) -> None:
        """Take the current tool poses as the teleoperation anchors."""
        self._anchor_leader = self._leader_tool.copy()
        self._anchor_follower = self._follower_tool.copy()

    def _update_leader(self) -> None:
        self._hand = self.motion.hand(self._q)
        result = self.leader.inverse_kinematics(self._hand @ self._grasp, self._leader_q, **_IK)
        self._leader_q = result.q
        self._leader_tool = self.leader.forward_kinematics(self._leader_q)

    def suggest(self, optimal_rad: np.ndarray) -> None:
        """Take a posture suggestion (22,), radians, in part: ``q + alpha (q* - q)``.

        With ``acceptance`` 0 the operator ignores it (the goal is left as it was).
        """
        optimal_rad = np.asarray(optimal_rad, dtype=float)
        if optimal_rad.shape != self._q.shape or not np.isfinite(optimal_rad).all():
            raise ConfigError(f'a suggestion must be a finite posture (22,), got shape '
                              f'{optimal_rad.shape}')
        if self.config.acceptance == 0.0:
            return
        self._goal = np.clip(accepted_goal(self._q, optimal_rad, self.config.acceptance),
                             self.human.lower_rad, self.human.upper_rad)
        far = np.linalg.norm(self._goal - self._q) > self.config.clutch_threshold_rad
        if self.config.auto_clutch and far and self.phase == 'task':
            self._clutch()

    def _clutch(self) -> None:
        self.phase, self._clutch_s = 'clutch', 0.0
        self.clutches += 1

    def clutch(self, engaged: bool) -> None:
        """Press (True) or release (False) the clutch by hand."""
        if engaged and self.phase == 'task':
            self._manual = True
            self._clutch()
        elif not engaged and self.phase == 'clutch':
            self._release()

    def _release(self) -> None:
        self.phase, self._manual = 'task', False
        self._anchor()

    def step(self, dt_s: float) -> CellState:
        """Advance the cell by ``dt_s`` seconds and return its state."""
        check_positive('dt_s', dt_s)
        self.time_s += dt_s
        if self.phase == 'done':
            return self.state
        if self.phase == 'clutch':
            self._q = self.motion.step(self._q, dt_s, None, self._goal)
            self._clutch_s += dt_s
            settled = self._goal is None or (np.linalg.norm(self._goal - self._q)
                                             < self.config.reconfigured_rad)
            self._update_leader()
            if not self._manual and (settled or self._clutch_s >= self.config.max_clutch_s):
                self._release()
            return self.state
        s = self.config.motion_scale
        self._follower_target = self.task.target(self._follower_tool[:3, 3], dt_s)
        hand_target = self._anchor_leader[:3, 3] + (
            self._follower_target - self._anchor_follower[:3, 3]) / s
        self._q = self.motion.step(self._q, dt_s, hand_target, self._goal)
        self._update_leader()
        # The follower tracks the leader's tool about the anchors (see the cell module).
        target = np.eye(4)
        target[:3, 3] = self._anchor_follower[:3, 3] + s * (
            self._leader_tool[:3, 3] - self._anchor_leader[:3, 3])
        target[:3, :3] = (self._anchor_follower[:3, :3] @ self._anchor_leader[:3, :3].T
                          @ self._leader_tool[:3, :3])
        self._follower_q = self.follower.inverse_kinematics(target, self._follower_q, **_IK).q
        self._follower_tool = self.follower.forward_kinematics(self._follower_q)
        if self.task.done:
            self.phase = 'done'
        return self.state

    @property
    def state(self) -> CellState:
        """The current snapshot."""
        return CellState(
            time_s=self.time_s, phase=self.phase, human_rad=self._q.copy(),
            leader_q=self._leader_q.copy(), follower_q=self._follower_q.copy(),
            hand=self._hand.copy(), leader_tool=self._leader_tool.copy(),
            follower_tool=self._follower_tool.copy(),
            follower_target_m=np.asarray(self._follower_target, float).copy(),
            progress=float(self.task.progress), task_error_m=float(self.task.error_m),
            clutches=self.clutches)
