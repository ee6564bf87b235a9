"""Continuous postural optimization: re-solve at up to a rate, warm-started, within a deadline.

The paper's point is that a differentiable risk model makes postural optimization fast enough
to run online. :class:`ContinuousSolver` follows the operator the way a controller does: each
:meth:`~ContinuousSolver.step` takes the newest posture (and hand target, if any) with its
stamp and, at most ``rate_hz`` times per second of stamps, re-solves from it warm-started from
the previous solution (:class:`~dula_deba_ros.optimization.slsqp.SlsqpSolver`'s warm start).
A solve that cannot finish within ``deadline_s`` gives nothing new (None), and neither does a
failed one; the solution before stays the warm start. No ROS: the ``posture_optimizer`` node
calls it from its posture callback and publishes what it returns with the input's stamp.
"""
from dataclasses import dataclass, replace
from typing import Optional

import numpy as np

from dula_deba_ros.exceptions import check_positive, ConfigError
from dula_deba_ros.optimization.result import (
    OptimizationResult, STATUS_DEADLINE, STATUS_INFEASIBLE)
from dula_deba_ros.optimization.slsqp import SlsqpSolver

DEFAULT_RATE_HZ = 30.0
DEFAULT_DEADLINE_S = 0.02


@dataclass(frozen=True)
class ContinuousResult:
    """One accepted solve of a continuous optimization.

    Attributes:
        stamp_s: The input's stamp, s (publish the optimal posture with it).
        result: The solver's result (``success`` True, within the deadline).
        warm: Whether the solve started from the previous solution.
    """

    stamp_s: float
    result: OptimizationResult
    warm: bool


class ContinuousSolver:
    """Re-solve from the newest posture, warm-started, rate-limited, within a deadline.

    Args:
        solver: The SLSQP solver; its problem's deadline is replaced by ``deadline_s`` (the
            continuous solver owns it from here on: one per thread).
        rate_hz: Most solves per second of input stamps; inputs in between are skipped.
            None: no limit, every step solves (the caller paces the solves, e.g. a timer).
        deadline_s: Wall-clock budget of each solve, s.

    Attributes:
        solves: Solves run. ``accepted``, ``late``, ``failed``, ``skipped``: how they ended
            (skipped: rate-limited, not solved).
    """

    def __init__(self, solver: SlsqpSolver, rate_hz: float = DEFAULT_RATE_HZ,
                 deadline_s: float = DEFAULT_DEADLINE_S):
        """Check the rate and the deadline."""
        if rate_hz is not None:
            check_positive('rate_hz', rate_hz)
        check_positive('deadline_s', deadline_s)
        if not isinstance(solver, SlsqpSolver):
            raise ConfigError(f'continuous optimization needs the SLSQP solver, got '
                              f'{type(solver).__name__}')
        self.solver = solver
        solver.config = replace(solver.config, deadline_s=float(deadline_s))
        self.rate_hz = None if rate_hz is None else float(rate_hz)
        self.deadline_s = float(deadline_s)
        self.solves = self.accepted = self.late = self.failed = self.skipped = 0
        self.reset()

    def reset(self):
        """Forget the previous solution and stamp (the next step solves cold)."""
        self._previous: Optional[np.ndarray] = None
        self._last_stamp_s: Optional[float] = None

    @property
    def previous_rad(self) -> Optional[np.ndarray]:
        """The last accepted solution, (22,), radians, or None."""
        return self._previous

    def step(self, posture_rad: np.ndarray, hand_target: Optional[np.ndarray] = None,
             stamp_s: float = 0.0) -> Optional[ContinuousResult]:
        """Re-solve from the newest posture, if its stamp is due.

        Args:
            posture_rad: The newest posture, (22,), radians.
            hand_target: The hand's target (see :meth:`PosturalSolver.solve`); None: where
                the hand is.
            stamp_s: The posture's stamp, s. An input less than ``1 / rate_hz`` after the
                last solved one is skipped; a stamp earlier than that one (a replay started
                again) starts over cold.

        Returns:
            The accepted solve, or None: skipped, late (past the deadline: nothing new to
            publish) or failed (an invalid posture or an unreachable target).
        """
        stamp_s = float(stamp_s)
        last = self._last_stamp_s
        if last is not None and stamp_s < last:
            self.reset()
        elif (last is not None and self.rate_hz is not None
              and stamp_s - last < 1.0 / self.rate_hz):
            self.skipped += 1
            return None
        self._last_stamp_s = stamp_s
        warm = self._previous is not None
        result = self.solver.solve(posture_rad, hand_target, warm_start_rad=self._previous)
        self.solves += 1
        if result.wall_time_s > self.deadline_s or result.status == STATUS_DEADLINE:
            self.late += 1
            return None
        if not result.success:
            self.failed += 1
            if result.status == STATUS_INFEASIBLE:
                # The target moved out of reach from here: the next solve starts cold.
                self._previous = None
            return None
        self.accepted += 1
        self._previous = np.array(result.posture_rad)
        return ContinuousResult(stamp_s=stamp_s, result=result, warm=warm)
