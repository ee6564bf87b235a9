"""What every postural solver shares: checking the start, reaching the target, the result.

:meth:`PosturalSolver.solve` turns every run-time failure into a result (``success`` False):
a start of another shape or with non-finite angles, a start outside the ranges of motion, a
bad or unreachable target, a missed deadline. A subclass implements :meth:`_optimize` from a
feasible start. Solvers are not thread safe (they share the human model's Pinocchio data and
keep per-solve caches): one solver per thread.
"""
import logging
import time
from typing import Optional

import numpy as np

from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS, NUM_JOINTS
from dula_deba_ros.exceptions import ConfigError
from dula_deba_ros.kinematics.human import HumanModel
from dula_deba_ros.optimization.ik import reach
from dula_deba_ros.optimization.objective import ExactObjective, PostureObjective
from dula_deba_ros.optimization.problem import hand_target, HandConstraint, ProblemConfig
from dula_deba_ros.optimization.result import (
    OptimizationResult, STATUS_INFEASIBLE, STATUS_INVALID, STATUS_OPTIMAL, STATUS_OUTSIDE_RANGE)

_LOG = logging.getLogger(__name__)
# Start angles this close outside a limit (rad) count as on it: radians written to files.
RANGE_SLACK_RAD = 1e-6


class DeadlineReached(Exception):
    """Raised inside a solver's callbacks to stop it at its deadline (never escapes)."""


class Clock:
    """Wall-clock time since a solve began, against its deadline.

    Args:
        deadline_s: Budget, s; None: none.
    """

    def __init__(self, deadline_s: Optional[float]):
        """Start the clock."""
        self.start = time.perf_counter()
        self.deadline_s = deadline_s

    def elapsed_s(self) -> float:
        """Seconds since the start."""
        return time.perf_counter() - self.start

    def check(self):
        """Raise :class:`DeadlineReached` once the budget is spent."""
        if self.deadline_s is not None and self.elapsed_s() > self.deadline_s:
            raise DeadlineReached


class PosturalSolver:
    """Base class of the solvers: minimize ``objective`` subject to the hand constraint.

    Args:
        objective: The task side's score.
        human: The human model (kinematics and ranges of motion).
        config: Side, tolerances, free joints, deadline.
    """

    solver_name = 'solver'

    def __init__(self, objective: PostureObjective, human: HumanModel,
                 config: ProblemConfig = ProblemConfig()):
        """Check that the objective scores the config's side."""
        if objective.side != config.side:
            raise ConfigError(f'the objective scores the {objective.side} side but the '
                              f'problem constrains the {config.side} hand')
        self.objective = objective
        self.human = human
        self.config = config
        self.free_index = config.free_index
        self.lower_rad = human.lower_rad
        self.upper_rad = human.upper_rad
        # The exact score the results report: the objective's kind, side and task.
        self._exact = ExactObjective(objective.exact_kind, objective.task, objective.side,
                                     objective.thresholds)
        self._values = {}

    def _check_start(self, start: np.ndarray) -> Optional[tuple[str, str]]:
        """Return ``(status, message)`` if the start cannot be optimized, else None."""
        if start.shape != (NUM_JOINTS,):
            return STATUS_INVALID, f'start posture must have shape (22,), got {start.shape}'
        bad = [CANONICAL_JOINTS[i] for i in np.flatnonzero(~np.isfinite(start))]
        if bad:
            return STATUS_INVALID, f'start posture has non-finite angles: {bad}'
        outside = np.flatnonzero((start < self.lower_rad - RANGE_SLACK_RAD)
                                 | (start > self.upper_rad + RANGE_SLACK_RAD))
        if len(outside):
            i = outside[0]
            return STATUS_OUTSIDE_RANGE, (
                f'start posture outside the range of motion: {CANONICAL_JOINTS[i]} = '
                f'{np.rad2deg(start[i]):.4g} deg, range [{np.rad2deg(self.lower_rad[i]):g}, '
                f'{np.rad2deg(self.upper_rad[i]):g}] deg' + (
                    f' (and {len(outside) - 1} more joints)' if len(outside) > 1 else ''))
        return None

    def solve(self, start_rad: np.ndarray, target: Optional[np.ndarray] = None, *,
              warm_start_rad: Optional[np.ndarray] = None) -> OptimizationResult:
        """Optimize the posture.

        Args:
            start_rad: The current posture, shape (22,), radians; scores "before" are its.
            target: Hand target: None (where the hand is at the start), a position (3,) m, or a
                pose (4, 4), world frame of the human model.
            warm_start_rad: Where the solver starts, e.g. the last solve's posture (22,); the
                start posture if None.

        Returns:
            The result; failures are results with ``success`` False, never exceptions.
        """
        clock = Clock(self.config.deadline_s)
        self._values = {}
        start = np.asarray(start_rad, dtype=float)
        problem = self._check_start(start)
        if problem is not None:
            shaped = np.nan_to_num(start if start.shape == (NUM_JOINTS,) else np.zeros(NUM_JOINTS))
            return self._result(shaped, shaped, None, clock, *problem, 0, 0)
        try:
            constraint = hand_target(self.human, self.config, start, target)
        except ConfigError as error:
            return self._result(start, start, None, clock, STATUS_INVALID, str(error), 0, 0)
        initial = start
        if warm_start_rad is not None:
            warm = np.asarray(warm_start_rad, dtype=float)
            if warm.shape == (NUM_JOINTS,) and np.isfinite(warm).all():
                initial = warm
        initial = np.clip(initial, self.lower_rad, self.upper_rad)
        state = constraint.state(initial)
        iterations = 0
        if not constraint.feasible(state):
            reached = reach(constraint, initial, self.free_index, self.lower_rad,
                            self.upper_rad)
            iterations = reached.iterations
            if not reached.feasible:
                return self._result(
                    start, reached.angles_rad, constraint, clock, STATUS_INFEASIBLE,
                    f'hand target not reachable with the free joints: closest '
                    f'{reached.state.position_error_m * 1e3:.1f} mm away (tolerance '
                    f'{constraint.tolerance_m * 1e3:g} mm)', iterations, 0)
            initial = reached.angles_rad
        posture, more, evaluations, status, message = self._optimize(
            initial, constraint, clock, warm_start_rad is not None)
        return self._result(start, posture, constraint, clock, status, message,
                            iterations + more, evaluations)

    def _optimize(self, initial_rad: np.ndarray, constraint: HandConstraint, clock: Clock,
                  warm: bool) -> tuple[np.ndarray, int, int, str, str]:
        """Optimize from a feasible posture (``warm``: ``solve`` was given a warm start).

        Returns:
            ``(posture, iterations, evaluations, status, message)``; ``posture`` feasible.
        """
        raise NotImplementedError

    def value(self, angles_rad: np.ndarray) -> float:
        """The objective at one posture (22,), remembered for the rest of the solve."""
        key = np.asarray(angles_rad, dtype=float).tobytes()
        if key not in self._values:
            self._values[key] = self.objective.value(angles_rad)
        return self._values[key]

    def _result(self, start: np.ndarray, posture: np.ndarray,
                constraint: Optional[HandConstraint], clock: Clock, status: str, message: str,
                iterations: int, evaluations: int) -> OptimizationResult:
        """The result of a solve.

        Without a ``constraint`` (the start cannot be moved) the hand errors are NaN, and so
        are the scores of an invalid start.
        """
        score_before = score_after = exact_before = exact_after = float('nan')
        state = None if constraint is None else constraint.state(posture)
        if status != STATUS_INVALID:
            score_before, score_after = self.value(start), self.value(posture)
            exact_before, exact_after = self._exact.values(np.stack([start, posture]))
        return self._finish(
            clock, status, message, iterations, evaluations, posture_rad=posture,
            start_rad=start, score_before=score_before, score_after=score_after,
            exact_before=float(exact_before), exact_after=float(exact_after),
            hand_error_m=float('nan') if state is None else state.position_error_m,
            orientation_error_rad=None if state is None else state.orientation_error_rad,
            hand_position_m=None if state is None else state.position_m)

    def _finish(self, clock: Clock, status: str, message: str, iterations: int,
                evaluations: int, **fields) -> OptimizationResult:
        """The result of a solve: its ``fields``, and what every solver reports alike."""
        result = OptimizationResult(
            objective=self.objective.name, solver=self.solver_name, side=self.config.side,
            exact_kind=self.objective.exact_kind, iterations=int(iterations),
            evaluations=int(evaluations), wall_time_s=clock.elapsed_s(),
            success=status == STATUS_OPTIMAL, status=status, message=message, **fields)
        if not result.success:
            _LOG.info('%s on %s: %s: %s', self.solver_name, self.objective.name, status,
                      message)
        return result
