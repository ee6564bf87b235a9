"""The one result type of every postural optimizer (SLSQP, CEM, initial posture).

Solvers never raise into a node for what can happen at run time: an unreachable target, a
start outside the ranges of motion, a missed deadline or bad numbers in the input are a result
with ``success`` False, a ``status`` and a ``message`` that says why. Programming errors (a bad
configuration) still raise :class:`~dula_deba_ros.exceptions.ConfigError` when a solver is
built.
"""
from dataclasses import dataclass
from typing import Optional

import numpy as np

# Status values, in the order a solve can stop.
STATUS_OPTIMAL = 'optimal'
STATUS_DEADLINE = 'deadline'
STATUS_INVALID = 'invalid_input'
STATUS_OUTSIDE_RANGE = 'outside_range'
STATUS_INFEASIBLE = 'infeasible_target'
STATUSES = (STATUS_OPTIMAL, STATUS_DEADLINE, STATUS_INVALID, STATUS_OUTSIDE_RANGE,
            STATUS_INFEASIBLE)


@dataclass(frozen=True)
class OptimizationResult:
    """Outcome of one postural optimization.

    Attributes:
        posture_rad: The returned posture, shape (22,), radians. On success and for
            ``deadline``: the best feasible posture found (in time), within the ranges of
            motion; for an unreachable target the closest posture reached; for the other
            failures the start as given.
        start_rad: The start posture, shape (22,), radians.
        objective: Name of the minimized model, e.g. ``'dula'``, ``'soft-deba'``, ``'rula'``.
        solver: ``'slsqp'``, ``'cem'`` or ``'initial-cem'``.
        side: The task side whose score was minimized.
        exact_kind: ``'rula'`` or ``'reba'``: the exact score of ``exact_before/after``.
        score_before: The objective at the start (summed over a task for an initial posture).
        score_after: The objective at ``posture_rad`` (summed likewise).
        exact_before: Exact RULA/REBA of the side at the start (summed likewise).
        exact_after: Exact RULA/REBA of the side at ``posture_rad`` (summed likewise).
        hand_error_m: Distance of the hand from its target at ``posture_rad``, m (for a task:
            the largest tracking error along it).
        orientation_error_rad: Angle between the hand's orientation and the target's, rad;
            None when orientation is free.
        iterations: Solver iterations (SLSQP: over all continuation stages).
        evaluations: Objective evaluations (postures scored).
        wall_time_s: Wall-clock time of the solve, s.
        success: True when ``status`` is ``'optimal'``: a feasible posture, found in time.
        status: One of :data:`STATUSES`.
        message: What happened, in words.
        hand_position_m: The hand's position at ``posture_rad``, world frame, shape (3,), m:
            where to place the interface.
        trajectory_rad: For an initial posture: the postures along the task from
            ``posture_rad``, shape (T + 1, 22); otherwise None.
    """

    posture_rad: np.ndarray
    start_rad: np.ndarray
    objective: str
    solver: str
    side: str
    exact_kind: str
    score_before: float
    score_after: float
    exact_before: float
    exact_after: float
    hand_error_m: float
    orientation_error_rad: Optional[float]
    iterations: int
    evaluations: int
    wall_time_s: float
    success: bool
    status: str
    message: str
    hand_position_m: Optional[np.ndarray] = None
    trajectory_rad: Optional[np.ndarray] = None

    def __post_init__(self):
        """Freeze the arrays too."""
        for name in ('posture_rad', 'start_rad', 'hand_position_m', 'trajectory_rad'):
            value = getattr(self, name)
            if value is not None:
                value = np.array(value, dtype=float)
                value.flags.writeable = False
                object.__setattr__(self, name, value)
