"""The three teleoperation task types of the paper, as the operator's intention for the follower.

Each task lives in the follower's workspace, laid out around the follower's tool position when
the task starts (``start_m``, world frame, m). At every step :meth:`Task.target` says where the
operator drives the follower's tool next, given where it is; the task keeps its own progress.

- :class:`PickAndPlace` (goal-constrained): reach a sequence of goals, in any path, dwelling at
  each (grasp, release); only the goals matter.
- :class:`ValveTurning` (path-constrained): keep the tool on the valve's rim and turn it; the
  speed is the operator's, the path is fixed.
- :class:`Welding` (trajectory-constrained): follow the seam with a reference point that moves
  at the reference speed; the path and the timing are fixed.
"""
from dataclasses import dataclass
import math

import numpy as np

from dula_deba_ros.exceptions import check_positive, ConfigError

TASK_TYPES = ('pick_and_place', 'valve_turning', 'welding')


@dataclass
class Task:
    """Base class: geometry relative to the start, progress in [0, 1].

    Attributes:
        start_m: Follower tool position at the start, (3,), m.
        tolerance_m: How close counts as on a goal or on the path, m.
        progress: Fraction done, 0..1.
        error_m: Distance from the task's reference (goal, rim, seam point), m.
    """

    start_m: np.ndarray
    tolerance_m: float = 0.01

    def __post_init__(self):
        """Validate the start and set the progress to 0."""
        self.start_m = np.asarray(self.start_m, dtype=float)
        if self.start_m.shape != (3,) or not np.isfinite(self.start_m).all():
            raise ConfigError(f'task start must be a finite position (3,), got {self.start_m}')
        check_positive('task tolerance_m', self.tolerance_m)
        self.progress = 0.0
        self.error_m = 0.0

    @property
    def done(self) -> bool:
        """Whether the task is complete."""
        return self.progress >= 1.0

    def target(self, position_m: np.ndarray, dt_s: float) -> np.ndarray:
        """Return where the operator drives the tool next, (3,), m, and update progress."""
        raise NotImplementedError


@dataclass
class PickAndPlace(Task):
    """Reach ``goals_m`` (offsets from the start) in turn at ``speed_mps``, dwelling at each."""

    goals_m: tuple = ((0.20, 0.15, -0.10), (0.20, -0.15, -0.10), (0.0, 0.0, 0.0))
    speed_mps: float = 0.15
    dwell_s: float = 0.3

    def __post_init__(self):
        """Place the goals."""
        super().__post_init__()
        self._goals = self.start_m + np.asarray(self.goals_m, dtype=float)
        self._index, self._dwell, self._leg_start = 0, 0.0, self.start_m.copy()

    def target(self, position_m, dt_s):
        """Drive to the current goal; count a goal reached after its dwell time."""
        if self.done:
            return self._goals[-1].copy()
        goal = self._goals[self._index]
        self.error_m = float(np.linalg.norm(goal - position_m))
        if self.error_m <= self.tolerance_m:
            self._dwell += dt_s
            if self._dwell >= self.dwell_s:
                self._index, self._dwell, self._leg_start = self._index + 1, 0.0, goal.copy()
        leg = max(float(np.linalg.norm(goal - self._leg_start)), 1e-9)
        partial = min(1.0, max(0.0, 1.0 - self.error_m / leg))
        n = len(self._goals)
        self.progress = 1.0 if self._index >= n else (self._index + 0.99 * partial) / n
        if self.done:
            return goal.copy()
        # The point at most one step of speed_mps away on the way to the (next) goal.
        offset = self._goals[self._index] - position_m
        distance, step_m = float(np.linalg.norm(offset)), self.speed_mps * dt_s
        if distance <= step_m:
            return self._goals[self._index].copy()
        return position_m + offset * (step_m / distance)


@dataclass
class ValveTurning(Task):
    """Turn a valve: follow its rim (radius ``radius_m``) through ``turn_deg`` degrees.

    The start is on the rim; the centre is ``radius_m`` along ``center_direction`` from it;
    the valve's face has the normal ``normal``.
    """

    radius_m: float = 0.10
    turn_deg: float = 360.0
    speed_deg_s: float = 60.0
    normal: tuple = (1.0, 0.0, 0.0)
    center_direction: tuple = (0.0, 0.0, -1.0)

    def __post_init__(self):
        """Build the valve's frame."""
        super().__post_init__()
        normal = np.asarray(self.normal, dtype=float)
        radial = -np.asarray(self.center_direction, dtype=float)
        if abs(float(normal @ radial)) > 1e-9 or not self.radius_m > 0:
            raise ConfigError('valve: normal and center_direction must be orthogonal and '
                              'radius_m > 0')
        self._u = radial / np.linalg.norm(radial)
        self._v = np.cross(normal / np.linalg.norm(normal), self._u)
        self._center = self.start_m - self.radius_m * self._u
        self._angle_rad = 0.0

    def _rim(self, angle_rad):
        return self._center + self.radius_m * (math.cos(angle_rad) * self._u
                                               + math.sin(angle_rad) * self._v)

    def target(self, position_m, dt_s):
        """Advance along the rim only while the tool is on it (the path constraint)."""
        total = math.radians(self.turn_deg)
        self.error_m = float(np.linalg.norm(self._rim(self._angle_rad) - position_m))
        if self.error_m <= self.tolerance_m:
            self._angle_rad = min(total, self._angle_rad + math.radians(self.speed_deg_s) * dt_s)
        self.progress = self._angle_rad / total
        if self.progress >= 1.0 and self.error_m > self.tolerance_m:
            self.progress = 0.999
        return self._rim(self._angle_rad)


@dataclass
class Welding(Task):
    """Weld a straight seam of ``length_m`` along ``direction`` at ``reference_speed_mps``."""

    length_m: float = 0.30
    direction: tuple = (0.0, 1.0, 0.0)
    reference_speed_mps: float = 0.04

    def __post_init__(self):
        """Lay the seam out from the start."""
        super().__post_init__()
        direction = np.asarray(self.direction, dtype=float)
        if not (self.length_m > 0 and self.reference_speed_mps > 0 and np.linalg.norm(direction)):
            raise ConfigError('welding: length_m, reference_speed_mps and direction must be > 0')
        self._direction = direction / np.linalg.norm(direction)
        self._time_s = 0.0

    def target(self, position_m, dt_s):
        """The reference point moves at the reference speed whatever the tool does."""
        self._time_s += dt_s
        s = min(self.length_m, self.reference_speed_mps * self._time_s)
        reference = self.start_m + s * self._direction
        self.error_m = float(np.linalg.norm(reference - position_m))
        along = float((position_m - self.start_m) @ self._direction)
        self.progress = min(1.0, max(0.0, along / self.length_m))
        if s >= self.length_m and self.error_m <= self.tolerance_m:
            self.progress = 1.0
        elif self.progress >= 1.0:
            self.progress = 0.999
        return reference


def make_task(kind: str, start_m: np.ndarray) -> Task:
    """Build a task of type ``kind`` (one of :data:`TASK_TYPES`) starting at ``start_m``."""
    classes = {'pick_and_place': PickAndPlace, 'valve_turning': ValveTurning,
               'welding': Welding}
    if kind not in classes:
        raise ConfigError(f'task must be one of {TASK_TYPES}, got {kind!r}')
    return classes[kind](start_m=np.asarray(start_m, dtype=float))
