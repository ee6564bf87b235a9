"""The postural optimization problem: free joints, bounds and the hand constraint.

Paper eq. 1 and 5: minimize the task side's risk over the posture, subject to the hand staying
within ``tolerance_m`` of its target (its current position unless one is given), optionally
its orientation within ``orientation_tolerance_deg``, and the ranges of motion.

Free joints (default): the trunk (3), the neck (3) and the task side's arm (7): everything
the task side's RULA or REBA reads except the knees. The other arm is held (it has its own
task), and the knees are held because the model's root is the pelvis: knee flexion does not
move the hand, so freeing it would only drop a standing person into a squat in the model.
``free_joints`` chooses any other set of canonical joints.

Constraint functions are dimensionless and >= 0 when met (SLSQP's ``'ineq'``):
``1 - |p - p*|^2 / tol^2`` and ``1 - |log3(R*^T R)|^2 / tol_rot^2``, with Jacobians from the
Pinocchio frame Jacobian of the hand (world-aligned, at the palm).
"""
from dataclasses import dataclass
import math
from typing import NamedTuple, Optional

import numpy as np
import pinocchio as pin

from dula_deba_ros.ergonomics.joints import (
    AXIAL_JOINTS, CANONICAL_JOINTS, JOINT_INDEX, SIDE_JOINTS)
from dula_deba_ros.exceptions import check_positive, ConfigError
from dula_deba_ros.kinematics.human import HumanModel, LEFT_HAND_FRAME, RIGHT_HAND_FRAME
from dula_deba_ros.surrogates.encoding import check_side

HAND_FRAMES = {'right': RIGHT_HAND_FRAME, 'left': LEFT_HAND_FRAME}
DEFAULT_TOLERANCE_M = 0.005
# The solvers aim inside the tolerance by this factor, so that a constraint met to the solver's
# own accuracy is still met to the tolerance.
INNER_TOLERANCE = 0.98


def default_free_joints(side: str) -> tuple[str, ...]:
    """Trunk, neck and the ``side`` arm: the canonical joints the optimizers move by default."""
    return AXIAL_JOINTS + tuple(f'{check_side(side)}_{joint}' for joint in SIDE_JOINTS
                                if joint != 'knee_flexion')


@dataclass(frozen=True)
class ProblemConfig:
    """Settings shared by the solvers, validated once here.

    Attributes:
        side: The task side: its hand is constrained and its score minimized.
        tolerance_m: Largest hand distance from its target, m.
        orientation_tolerance_deg: Largest hand rotation from its target, deg; None: free.
        free_joints: Canonical joints the solver moves; None: :func:`default_free_joints`.
        deadline_s: Wall-clock budget of a solve, s; None: no deadline.
    """

    side: str = 'right'
    tolerance_m: float = DEFAULT_TOLERANCE_M
    orientation_tolerance_deg: Optional[float] = None
    free_joints: Optional[tuple[str, ...]] = None
    deadline_s: Optional[float] = None

    def __post_init__(self):
        """Validate every field."""
        check_side(self.side)
        check_positive('tolerance_m', self.tolerance_m)
        if self.orientation_tolerance_deg is not None and not (
                np.isfinite(self.orientation_tolerance_deg)
                and 0 < self.orientation_tolerance_deg <= 180):
            raise ConfigError('orientation_tolerance_deg must be in (0, 180] or None, '
                              f'got {self.orientation_tolerance_deg}')
        if self.deadline_s is not None:
            check_positive('deadline_s', self.deadline_s)
        free = default_free_joints(self.side) if self.free_joints is None else tuple(
            self.free_joints)
        unknown = [name for name in free if name not in JOINT_INDEX]
        if unknown:
            raise ConfigError(f'free_joints names unknown joints {unknown}; expected '
                              f'canonical joints such as {CANONICAL_JOINTS[0]!r}')
        if not free or len(set(free)) != len(free):
            raise ConfigError(f'free_joints must be distinct and not empty, got {free}')
        object.__setattr__(self, 'free_joints', free)

    @property
    def free_index(self) -> np.ndarray:
        """Canonical indices of the free joints, shape (k,), in canonical order."""
        return np.array(sorted(JOINT_INDEX[name] for name in self.free_joints))


class HandState(NamedTuple):
    """The hand at one posture, against its target (a named tuple: solvers make many).

    Attributes:
        position_m: Hand position, world frame, shape (3,), m.
        rotation: Hand orientation, world <- hand, shape (3, 3).
        position_error_m: Distance from the target position, m.
        orientation_error_rad: Rotation angle from the target orientation, rad (None when
            orientation is free).
        constraint: Constraint values, shape (c,), >= 0 when met (c = 1 or 2).
        jacobian: Their gradients over the 22 canonical joints, shape (c, 22), per rad.
        frame_jacobian: The hand's frame Jacobian (world-aligned), shape (6, 22): linear
            (m/rad) then angular (rad/rad) rows.
    """

    position_m: np.ndarray
    rotation: np.ndarray
    position_error_m: float
    orientation_error_rad: Optional[float]
    constraint: np.ndarray
    jacobian: np.ndarray
    frame_jacobian: np.ndarray


class HandConstraint:
    """The task side's hand held near a target: values, Jacobians and feasibility.

    :attr:`HandState.constraint` aims inside the tolerances by :data:`INNER_TOLERANCE`;
    feasibility is always judged at the full tolerances.

    Args:
        human: The human model.
        config: The problem settings (side, tolerances).
        target_position_m: Target hand position, world frame, shape (3,), m.
        target_rotation: Target orientation, world <- hand, (3, 3); needed when the config
            constrains orientation.
    """

    def __init__(self, human: HumanModel, config: ProblemConfig, target_position_m: np.ndarray,
                 target_rotation: Optional[np.ndarray] = None):
        """Store the target; the last evaluated posture is cached."""
        self.human = human
        self.frame = HAND_FRAMES[config.side]
        self.target_position_m = np.array(target_position_m, dtype=float).reshape(3)
        self.tolerance_m = config.tolerance_m
        degrees = config.orientation_tolerance_deg
        self.orientation_tolerance_rad = None if degrees is None else float(np.deg2rad(degrees))
        if self.orientation_tolerance_rad is not None and target_rotation is None:
            raise ConfigError('an orientation tolerance needs a target orientation')
        self.target_rotation = None if target_rotation is None else np.array(
            target_rotation, dtype=float).reshape(3, 3)
        # The rows of :meth:`error_vector` (and of the frame Jacobian that moves them).
        self.error_rows = 3 if self.orientation_tolerance_rad is None else 6
        self._position_scale = 1.0 / (self.tolerance_m * INNER_TOLERANCE) ** 2
        self._cache_key = None
        self._cache = None

    def state(self, angles_rad: np.ndarray) -> HandState:
        """Evaluate the hand at one posture (22,), radians, in one Pinocchio pass."""
        angles_rad = np.asarray(angles_rad, dtype=float)
        key = angles_rad.tobytes()
        if key == self._cache_key:
            return self._cache
        placement, jacobian = self.human.placement_and_jacobian(angles_rad, self.frame)
        position, rotation = placement[:3, 3], placement[:3, :3]
        delta = position - self.target_position_m
        distance2 = float(delta @ delta)
        scale = self._position_scale
        orientation_error = None
        if self.orientation_tolerance_rad is None:
            constraint = np.array([1.0 - distance2 * scale])
            rows = (-2.0 * scale) * (delta @ jacobian[:3])[None]
        else:
            relative = self.target_rotation.T @ rotation
            error = pin.log3(relative)
            orientation_error = math.sqrt(float(error @ error))
            rotation_scale = 1.0 / (self.orientation_tolerance_rad * INNER_TOLERANCE) ** 2
            # d(error) = Jlog3(R*^T R) R^T omega_world: the hand's angular velocity in its own
            # frame, through the log map.
            d_error = pin.Jlog3(relative) @ rotation.T @ jacobian[3:]
            constraint = np.array([1.0 - distance2 * scale,
                                   1.0 - orientation_error ** 2 * rotation_scale])
            rows = np.stack([(-2.0 * scale) * (delta @ jacobian[:3]),
                             (-2.0 * rotation_scale) * (error @ d_error)])
        state = HandState(position, rotation, math.sqrt(distance2), orientation_error,
                          constraint, rows, jacobian)
        self._cache_key, self._cache = key, state
        return state

    def feasible(self, state: HandState, share: float = 1.0) -> bool:
        """Whether ``state`` meets ``share`` of the tolerances (default: the full ones)."""
        if state.position_error_m > self.tolerance_m * share:
            return False
        return (self.orientation_tolerance_rad is None
                or state.orientation_error_rad <= self.orientation_tolerance_rad * share)

    def error_vector(self, state: HandState) -> np.ndarray:
        """Target minus current: position (3,) m, then orientation (3,) rad if constrained."""
        parts = [self.target_position_m - state.position_m]
        if self.orientation_tolerance_rad is not None:
            parts.append(-(state.rotation @ pin.log3(self.target_rotation.T @ state.rotation)))
        return np.concatenate(parts)


def hand_target(human: HumanModel, config: ProblemConfig, start_rad: np.ndarray,
                target: Optional[np.ndarray] = None) -> HandConstraint:
    """Build the hand constraint of a solve.

    Args:
        human: The human model.
        config: The problem settings.
        start_rad: The start posture, shape (22,), radians.
        target: None (hold the hand where it is at the start), a position (3,) m, or a pose
            world <- hand (4, 4); a position keeps the start orientation as the target one.

    Returns:
        The constraint.

    Raises:
        ConfigError: ``target`` has another shape or is not finite.
    """
    frame = HAND_FRAMES[config.side]
    placement = human.forward_kinematics(start_rad, (frame,))[frame]
    rotation = placement[:3, :3]
    if target is None:
        position = placement[:3, 3]
    else:
        target = np.asarray(target, dtype=float)
        if not np.isfinite(target).all():
            raise ConfigError(f'target hand pose is not finite: {target.tolist()}')
        if target.shape == (3,):
            position = target
        elif target.shape == (4, 4):
            position, rotation = target[:3, 3], target[:3, :3]
        else:
            raise ConfigError(f'target must be a position (3,) or a pose (4, 4), got shape '
                              f'{target.shape}')
    return HandConstraint(human, config, position, rotation)
