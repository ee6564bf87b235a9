"""A human-like motion model: the hand follows the task, the body drifts to an accepted posture.

Paper eq. 4 models the operator as following the task while moving toward the suggested
optimal posture ``q*`` only as far as they accept it. Here, per step of ``dt`` seconds, with
``q`` the canonical posture (22,), radians, and ``J`` the hand position's Jacobian (3, 22)::

    q_goal = q_s + alpha * (q* - q_s)                      (once, when q* arrives at q_s)
    dq     = J+ clip(x_target - x_hand, v_hand dt)          (the task)
             + (I - J+ J) * min(1, k dt) * (q_goal - q)     (the accepted posture)

``J+`` is the damped pseudo-inverse, ``alpha`` in [0, 1] the acceptance (0 ignores the
suggestion, 1 adopts it), ``k`` the posture gain (1/s) and ``v_hand`` the largest hand speed.
The posture term lives in the task's null space, so it never pulls the hand off the task.
While clutched (the leader decoupled) there is no task term and the whole body moves toward
``q_goal``: the reconfiguration. Postures stay inside the ranges of motion: a joint that would
pass its limit is held on it and the step is solved again with the other joints.
"""
from dataclasses import dataclass
from typing import Optional

import numpy as np

from dula_deba_ros.exceptions import check_positive, ConfigError
from dula_deba_ros.kinematics.human import HumanModel, LEFT_HAND_FRAME, RIGHT_HAND_FRAME


@dataclass(frozen=True)
class MotionConfig:
    """Parameters of the motion model.

    Attributes:
        side: The hand that holds the leader, ``'right'`` or ``'left'``.
        hand_speed_mps: Largest hand speed, m/s.
        posture_gain_per_s: Rate ``k`` of the move toward the accepted posture, 1/s.
        damping: Damping of the pseudo-inverse, m^2.
    """

    side: str = 'right'
    hand_speed_mps: float = 0.4
    posture_gain_per_s: float = 3.0
    damping: float = 1e-4

    def __post_init__(self):
        """Check the values."""
        if self.side not in ('right', 'left'):
            raise ConfigError(f'side must be right or left, got {self.side!r}')
        for name in ('hand_speed_mps', 'posture_gain_per_s', 'damping'):
            check_positive(name, getattr(self, name))


def accepted_goal(angles_rad: np.ndarray, optimal_rad: np.ndarray, acceptance: float
                  ) -> np.ndarray:
    """Return ``q + alpha (q* - q)``: the part of a suggestion the operator takes on.

    Raises:
        ConfigError: ``acceptance`` is outside [0, 1] or the shapes differ.
    """
    if not 0.0 <= acceptance <= 1.0:
        raise ConfigError(f'acceptance must be in [0, 1], got {acceptance}')
    angles_rad, optimal_rad = np.asarray(angles_rad, float), np.asarray(optimal_rad, float)
    if angles_rad.shape != optimal_rad.shape:
        raise ConfigError(f'postures of shapes {angles_rad.shape} and {optimal_rad.shape}')
    return angles_rad + acceptance * (optimal_rad - angles_rad)


class HumanMotion:
    """Steps a canonical posture by the motion model.

    Args:
        human: The kinematic model (its ranges of motion bound the posture).
        config: The model's parameters.
    """

    def __init__(self, human: HumanModel, config: MotionConfig = MotionConfig()):
        """Store the model and the hand frame."""
        self.human = human
        self.config = config
        self.frame = RIGHT_HAND_FRAME if config.side == 'right' else LEFT_HAND_FRAME
        self._lower, self._upper = human.lower_rad, human.upper_rad

    def hand(self, angles_rad: np.ndarray) -> np.ndarray:
        """Return the hand frame's world placement, (4, 4), m."""
        return self.human.forward_kinematics(angles_rad, (self.frame,))[self.frame]

    def step(self, angles_rad: np.ndarray, dt_s: float, hand_target_m: Optional[np.ndarray],
             goal_rad: Optional[np.ndarray]) -> np.ndarray:
        """Return the posture after ``dt_s`` seconds.

        Args:
            angles_rad: Current posture, (22,), radians.
            dt_s: Time step, s.
            hand_target_m: Where the task wants the hand, (3,), world frame, m; None while
                clutched.
            goal_rad: The accepted posture, (22,), radians; None when there is none.

        Returns:
            The new posture, (22,), radians, inside the ranges of motion.
        """
        q = np.asarray(angles_rad, dtype=float)
        c = self.config
        posture = np.zeros_like(q) if goal_rad is None else (
            min(1.0, c.posture_gain_per_s * dt_s) * (np.asarray(goal_rad, float) - q))
        if hand_target_m is None:
            return np.clip(q + posture, self._lower, self._upper)
        placement, jacobian = self.human.placement_and_jacobian(q, self.frame)
        error = np.asarray(hand_target_m, float) - placement[:3, 3]
        distance = float(np.linalg.norm(error))
        step = c.hand_speed_mps * dt_s
        if distance > step:
            error *= step / distance
        # Joints that would pass a limit are held there and the task is solved again with
        # the others (a clamping loop), so a joint on its limit does not stall the hand.
        free = np.ones(len(q), dtype=bool)
        for _ in range(4):
            jac = jacobian[:3] * free                                 # (3, 22), m/rad
            pinv = jac.T @ np.linalg.inv(jac @ jac.T + c.damping * np.eye(3))
            drift = posture * free
            dq = pinv @ error + drift - pinv @ (jac @ drift)
            new = q + dq
            blocked = free & (((new < self._lower) & (dq < 0)) | ((new > self._upper) & (dq > 0)))
            if not blocked.any():
                break
            free &= ~blocked
        return np.clip(q + dq * free, self._lower, self._upper)
