"""Initial postural optimization for path- and trajectory-constrained tasks (paper eq. 2).

The task gives the hand's velocity profile ``v(t)`` (T steps of ``dt_s``). From a start
posture ``q0`` the person's motion is modelled by damped least-squares differential IK on the
free joints, which keeps the hand on the path ``p(q0) + sum v dt`` (with a feedback term on
the drift); the risk of ``q0`` is the objective summed over the T + 1 postures. The optimizer
(a cross-entropy method over ``q0``, a population rolled out at once with batched kinematics)
chooses the start posture of least summed risk whose rollout tracks the path within the
tolerance. Trajectory-constrained tasks leave the path's start free within
``workspace_radius_m`` of the current hand (the interface moves there: the result's
``hand_position_m``); path-constrained tasks fix it (``start_position_m``).

Interface reconfiguration: :meth:`InitialPostureOptimizer.reconfigure` does the same from a
pause at ``t_p`` for the rest of the task, starting from the posture at the pause.
"""
from typing import Optional

import numpy as np

from dula_deba_ros.exceptions import ConfigError
from dula_deba_ros.kinematics.human import HumanModel
from dula_deba_ros.optimization.base import Clock, DeadlineReached
from dula_deba_ros.optimization.cem import CemSolver, MIN_STD_RAD, PROJECTION_STEPS
from dula_deba_ros.optimization.ik import dls_step
from dula_deba_ros.optimization.objective import PostureObjective
from dula_deba_ros.optimization.problem import INNER_TOLERANCE, ProblemConfig
from dula_deba_ros.optimization.result import (
    OptimizationResult, STATUS_DEADLINE, STATUS_INFEASIBLE, STATUS_INVALID, STATUS_OPTIMAL)


def velocities_from_path(path_m: np.ndarray, dt_s: float) -> np.ndarray:
    """Hand velocities of a sampled path, shape (T + 1, 3) m -> (T, 3) m/s."""
    path_m = np.asarray(path_m, dtype=float)
    if path_m.ndim != 2 or path_m.shape[1] != 3 or len(path_m) < 2 or not dt_s > 0:
        raise ConfigError(f'need a path of shape (T + 1, 3), T >= 1, and dt_s > 0; got '
                          f'{path_m.shape} and {dt_s}')
    return np.diff(path_m, axis=0) / dt_s


class InitialPostureOptimizer(CemSolver):
    """Start postures of least summed risk for a hand velocity profile.

    The cross-entropy method over start postures: :class:`CemSolver`'s settings, checks and
    hand chain, and a :meth:`solve` that takes the task's velocity profile instead of a hand
    target.

    Args:
        objective: The task side's score (batched ``values``: exact or surrogate).
        human: The human model.
        config: Side, tolerance (path tracking), free joints, deadline.
        population: Start postures per iteration.
        elite_fraction: Share of them that updates the Gaussian.
        iterations: Most iterations.
        initial_std_deg: Initial standard deviation of the free joints, deg.
        workspace_radius_m: How far the path's start may move from the current hand, m.
        gain: Share of the tracking error corrected at each step, in [0, 1].
        seed: Seed of each solve's generator.
    """

    solver_name = 'initial-cem'

    def __init__(self, objective: PostureObjective, human: HumanModel,
                 config: ProblemConfig = ProblemConfig(), *, population: int = 256,
                 elite_fraction: float = 0.1, iterations: int = 12,
                 initial_std_deg: float = 20.0, workspace_radius_m: float = 0.25,
                 gain: float = 0.5, seed: Optional[int] = 0):
        """Check the settings and read the hand chain."""
        if population < 2:
            raise ConfigError(f'need population >= 2, got {population}')
        super().__init__(objective, human, config, samples=population,
                         elite_fraction=elite_fraction, iterations=iterations,
                         initial_std_deg=initial_std_deg, seed=seed)
        if not (workspace_radius_m >= 0 and 0 <= gain <= 1):
            raise ConfigError('need workspace_radius_m >= 0 and 0 <= gain <= 1')
        self.workspace_radius_m = float(workspace_radius_m)
        self.gain = float(gain)

    def rollout(self, starts_rad: np.ndarray, velocities_mps: np.ndarray, dt_s: float
                ) -> tuple[np.ndarray, np.ndarray]:
        """Follow the hand path from each start by differential IK.

        Args:
            starts_rad: Start postures, shape (P, 22), radians.
            velocities_mps: Hand velocities, shape (T, 3), m/s, world frame.
            dt_s: Time step, s.

        Returns:
            ``(trajectories, errors)``: postures (P, T + 1, 22) and the hand's distance from
            its path at each of them, (P, T + 1), m.
        """
        postures = np.array(starts_rad, dtype=float)
        trajectory = [postures.copy()]
        position, _, jacobian = self.chain.forward(postures, jacobian=True)
        reference = position.copy()
        errors = [np.zeros(len(postures))]
        for velocity in velocities_mps:
            # Feed forward the path's step, feed back a share of the drift from the path.
            error = velocity * dt_s + self.gain * (reference - position)
            reference = reference + velocity * dt_s
            self._dls_step(postures, jacobian, error)
            position, _, jacobian = self.chain.forward(postures, jacobian=True)
            trajectory.append(postures.copy())
            errors.append(np.linalg.norm(position - reference, axis=-1))
        return np.stack(trajectory, axis=1), np.stack(errors, axis=1)

    def _summed(self, trajectories: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Summed values and rankings of trajectories (P, T + 1, 22) -> 2 x (P,)."""
        p, steps = trajectories.shape[:2]
        values, ranks = self.objective.values_and_ranking(trajectories.reshape(p * steps, -1))
        return values.reshape(p, steps).sum(axis=1), ranks.reshape(p, steps).sum(axis=1)

    def solve(self, start_rad: np.ndarray, velocities_mps: np.ndarray, dt_s: float, *,
              start_position_m: Optional[np.ndarray] = None) -> OptimizationResult:
        """Choose the start posture of least summed risk over the task.

        Args:
            start_rad: The current posture, shape (22,), radians (the "before").
            velocities_mps: Hand velocities over the task, shape (T, 3), m/s.
            dt_s: Time step, s.
            start_position_m: Fix the path's start here (path-constrained task), shape (3,);
                None lets it move within ``workspace_radius_m`` of the current hand.

        Returns:
            The result: ``posture_rad`` the start posture, ``trajectory_rad`` its rollout,
            ``hand_position_m`` the path's start, scores summed over the rollout.
        """
        clock = Clock(self.config.deadline_s)
        start = np.asarray(start_rad, dtype=float)
        velocities = np.asarray(velocities_mps, dtype=float)
        problem = None
        if start.shape != (22,) or not np.isfinite(start).all():
            problem = f'start posture must be 22 finite angles, got shape {start.shape}'
        elif velocities.ndim != 2 or velocities.shape[1] != 3 or not len(velocities) or \
                not np.isfinite(velocities).all() or not (np.isfinite(dt_s) and dt_s > 0):
            problem = (f'velocities must be finite, of shape (T, 3) with T >= 1, and dt_s > 0; '
                       f'got {velocities.shape} and {dt_s}')
        elif start_position_m is not None and np.shape(start_position_m) != (3,):
            problem = f'start_position_m must have shape (3,), got {np.shape(start_position_m)}'
        if problem is not None:
            return self._result(np.zeros(22) if start.shape != (22,) else start, None, None,
                                None, clock, STATUS_INVALID, problem, 0, 0)
        start = np.clip(start, self.lower_rad, self.upper_rad)
        anchor = (self.chain.forward(start[None])[0][0] if start_position_m is None
                  else np.asarray(start_position_m, float))
        radius = self.workspace_radius_m if start_position_m is None else 0.0
        before, before_errors = self.rollout(start[None], velocities, dt_s)
        best_trajectory, best_errors, iterations, evaluations, status, message = \
            self._search(start, velocities, dt_s, anchor, radius, clock)
        if best_trajectory is None:
            # Nothing found: the start as it is, with its own rollout's tracking error.
            best_errors, status = before_errors[0], STATUS_INFEASIBLE
            message = ('no start posture found whose rollout tracks the path within '
                       f'{self.config.tolerance_m * 1e3:g} mm' + (
                           '' if start_position_m is None else ' from the given start position'))
        return self._result(start, before[0], best_trajectory, best_errors, clock, status,
                            message, iterations, evaluations)

    def reconfigure(self, posture_at_pause_rad: np.ndarray, velocities_mps: np.ndarray,
                    dt_s: float, pause_time_s: float) -> OptimizationResult:
        """Interface reconfiguration: re-optimize at a pause ``t_p`` for the rest of the task.

        Args:
            posture_at_pause_rad: The posture at the pause, shape (22,), radians.
            velocities_mps: Hand velocities of the whole task, shape (T, 3), m/s.
            dt_s: Time step, s.
            pause_time_s: The pause time ``t_p`` from the task's start, s.

        Returns:
            As :meth:`solve` for the steps from ``t_p`` on; ``hand_position_m`` is where the
            interface moves to.
        """
        velocities = np.asarray(velocities_mps, dtype=float)
        index = int(round(pause_time_s / dt_s)) if dt_s > 0 and np.isfinite(pause_time_s) else -1
        if not 0 <= index < len(velocities):
            return self._result(np.zeros(22), None, None, None, Clock(None), STATUS_INVALID,
                                f'pause time {pause_time_s} s is not within the task '
                                f'(0 .. {len(velocities) * dt_s:g} s)', 0, 0)
        return self.solve(posture_at_pause_rad, velocities[index:], dt_s)

    def _search(self, start, velocities, dt_s, anchor, radius, clock):
        """The CEM over start postures; returns the best feasible one's rollout (or None)."""
        rng = np.random.default_rng(self.seed)
        free = self.free_index
        lower, upper = self.lower_rad[free], self.upper_rad[free]
        mean, std = start[free].copy(), self.initial_std_rad.copy()
        best_trajectory = best_errors = None
        best_key = (np.inf, np.inf)
        iterations = evaluations = 0
        status, message = STATUS_OPTIMAL, ''
        tolerance = self.config.tolerance_m
        try:
            for iterations in range(1, self.iterations + 1):
                clock.check()
                starts = np.repeat(start[None], self.samples, axis=0)
                starts[:, free] = np.clip(
                    mean + std * rng.standard_normal((self.samples, len(free))), lower, upper)
                starts[0] = start if best_trajectory is None else best_trajectory[0]
                if radius == 0.0:
                    # A fixed path start: chord-Newton steps of the hands onto it.
                    for _ in range(PROJECTION_STEPS):
                        position, _, jacobian = self.chain.forward(starts, jacobian=True)
                        self._dls_step(starts, jacobian, anchor - position)
                hands = self.chain.forward(starts)[0]
                # A fixed path start must be met within the tolerance, a free one within the
                # workspace.
                allowed = radius if radius > 0 else INNER_TOLERANCE * tolerance
                outside = np.maximum(np.linalg.norm(hands - anchor, axis=-1) - allowed, 0.0)
                trajectories, errors = self.rollout(starts, velocities, dt_s)
                miss = outside + np.maximum(errors.max(axis=1) - tolerance, 0.0)
                values, ranks = self._summed(trajectories)
                evaluations += trajectories.shape[0] * trajectories.shape[1]
                change = np.linalg.norm(starts[:, free] - start[free], axis=-1)
                feasible = np.flatnonzero(miss == 0)
                if len(feasible):
                    first = feasible[np.lexsort((change[feasible], values[feasible]))[0]]
                    if (values[first], change[first]) < best_key:
                        best_key = (values[first], change[first])
                        best_trajectory, best_errors = trajectories[first], errors[first]
                order = np.lexsort((rng.random(len(miss)), np.where(miss > 0, 0.0, ranks), miss))
                elites = starts[order[:self.elites]][:, free]
                mean = 0.2 * mean + 0.8 * elites.mean(axis=0)
                std = np.maximum(0.2 * std + 0.8 * elites.std(axis=0), MIN_STD_RAD)
            message = f'stopped after {iterations} iterations'
        except DeadlineReached:
            status = STATUS_DEADLINE
            message = (f'deadline of {self.config.deadline_s * 1e3:g} ms reached after '
                       f'{iterations - 1} iterations; returning the best start posture so far')
        return best_trajectory, best_errors, iterations, evaluations, status, message

    def _dls_step(self, postures: np.ndarray, jacobian: np.ndarray, error: np.ndarray):
        """One damped least-squares step of each posture (P, 22) toward its hand error (P, 3).

        In place, over the free joints, clipped to the ranges of motion; ``jacobian`` is the
        hands' (P, 3, 22) of :meth:`HandChain.forward`.
        """
        free = self.free_index
        step = dls_step(jacobian[:, :, free], error[:, :, None])[..., 0]    # (P, k)
        postures[:, free] = np.clip(postures[:, free] + step, self.lower_rad[free],
                                    self.upper_rad[free])

    def _result(self, start, before, after, errors, clock, status, message, iterations,
                evaluations) -> OptimizationResult:
        nan = float('nan')
        scored_before = before is not None
        posture = start if after is None else after[0]
        hand = self.chain.forward(posture[None])[0][0]
        return self._finish(
            clock, status, message, iterations, evaluations, posture_rad=posture,
            start_rad=start,
            score_before=float(self._summed(before[None])[0][0]) if scored_before else nan,
            score_after=(float(self._summed(after[None])[0][0]) if after is not None
                         else nan),
            exact_before=float(self._exact.values(before).sum()) if scored_before else nan,
            exact_after=float(self._exact.values(after).sum()) if after is not None else nan,
            hand_error_m=float(errors.max()) if errors is not None else nan,
            orientation_error_rad=None, hand_position_m=hand, trajectory_rad=after)
