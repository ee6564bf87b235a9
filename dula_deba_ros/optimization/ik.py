"""Differential inverse kinematics of the hand over the free canonical joints.

Damped least squares (Levenberg-Marquardt) steps ``dq = J^T (J J^T + lambda^2 I)^-1 e`` on the
free joints, each iterate clipped to the ranges of motion. The solvers use it to bring the hand
onto a new target before optimizing (a feasible, warm start), and the initial-posture
optimization to keep the hand on its path.
"""
from dataclasses import dataclass

import numpy as np

from dula_deba_ros.optimization.problem import HandConstraint, HandState

# Damping lambda of every step (units of the task: m, rad).
DEFAULT_DAMPING = 1e-2
# :func:`reach` stops once the errors are below this share of the tolerances.
REACH_GOAL = 0.5
# A step is at most this long (rad, over the free joints), so that far targets are approached
# along the path instead of flipping the arm.
MAX_STEP_RAD = 0.3


@dataclass(frozen=True)
class ReachResult:
    """Outcome of :func:`reach`.

    Attributes:
        angles_rad: The posture reached, shape (22,), radians, within the bounds.
        state: The hand there.
        feasible: Whether the hand meets the constraint's tolerances there.
        iterations: Steps taken.
    """

    angles_rad: np.ndarray
    state: HandState
    feasible: bool
    iterations: int


def dls_step(jacobian: np.ndarray, error: np.ndarray) -> np.ndarray:
    """One damped least-squares step (damping :data:`DEFAULT_DAMPING`), or a batch of them.

    Args:
        jacobian: d(task)/d(free joints), shape (m, k), or (P, m, k) for P postures.
        error: Task error (target - current), shape (m,) or (m, r); (P, m, 1) for a batch.

    Returns:
        Joint step, shape (k,), (k, r) or (P, k, 1), radians.
    """
    transposed = np.swapaxes(jacobian, -1, -2)
    return transposed @ np.linalg.solve(
        jacobian @ transposed + DEFAULT_DAMPING ** 2 * np.eye(jacobian.shape[-2]), error)


def reach(constraint: HandConstraint, start_rad: np.ndarray, free_index: np.ndarray,
          lower_rad: np.ndarray, upper_rad: np.ndarray, *, max_iterations: int = 100
          ) -> ReachResult:
    """Move the hand onto the constraint's target by damped least squares.

    Stops once the errors are below :data:`REACH_GOAL` times the tolerances.

    Args:
        constraint: The hand target and tolerances.
        start_rad: Start posture, shape (22,), radians.
        free_index: Canonical indices of the joints that may move, shape (k,).
        lower_rad: Lower bounds, shape (22,), radians.
        upper_rad: Upper bounds, shape (22,), radians.
        max_iterations: Most steps.

    Returns:
        The posture reached; ``feasible`` says whether it meets the tolerances.
    """
    angles = np.clip(np.array(start_rad, dtype=float), lower_rad, upper_rad)
    iterations = 0
    for iterations in range(max_iterations + 1):
        state = constraint.state(angles)
        if constraint.feasible(state, REACH_GOAL) or iterations == max_iterations:
            break
        step = dls_step(state.frame_jacobian[:constraint.error_rows, free_index],
                        constraint.error_vector(state))
        norm = np.linalg.norm(step)
        if norm > MAX_STEP_RAD:
            step *= MAX_STEP_RAD / norm
        angles[free_index] = np.clip(angles[free_index] + step, lower_rad[free_index],
                                     upper_rad[free_index])
    return ReachResult(angles_rad=angles, state=state, feasible=constraint.feasible(state),
                       iterations=iterations)
