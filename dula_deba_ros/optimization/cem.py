"""Gradient-free postural optimization: the cross-entropy method (the paper's baseline).

Each iteration draws a population (default 10,000) from a diagonal Gaussian over the free
joints, clipped to the ranges of motion, and projects it onto the hand constraint: a few
chord-Newton steps ``z += J^+ (p* - p(z))`` with the damped pseudo-inverse of the hand
Jacobian at the distribution's mean and the population's own hand positions (batched forward
kinematics, :class:`~dula_deba_ros.optimization.batch_kinematics.HandChain`). What the
projection cannot bring within the tolerance stays infeasible: the elites are the feasible
samples with the lowest score (ties: the smallest change from the start, in radians), then
the infeasible ones by how far they miss. The Gaussian moves toward the elites (smoothed), and
the best feasible sample ever seen is returned. Works on any objective with batched
``values``: exact RULA/REBA (piecewise constant, where a gradient cannot help) or a surrogate.

Seeded: a solve draws from ``numpy.random.default_rng(seed)``, so the same start and seed
give the same result.
"""
from typing import Optional

import numpy as np

from dula_deba_ros.exceptions import check_positive, ConfigError
from dula_deba_ros.kinematics.human import HumanModel
from dula_deba_ros.optimization.base import Clock, DeadlineReached, PosturalSolver
from dula_deba_ros.optimization.batch_kinematics import HandChain
from dula_deba_ros.optimization.ik import dls_step
from dula_deba_ros.optimization.objective import PostureObjective
from dula_deba_ros.optimization.problem import (
    HAND_FRAMES, HandConstraint, INNER_TOLERANCE, ProblemConfig)
from dula_deba_ros.optimization.result import STATUS_DEADLINE, STATUS_OPTIMAL

# Each update weighs the elites' statistics by SMOOTHING; no spread falls below MIN_STD_RAD,
# and a solve stops once every spread is below STOP_STD_RAD. Each iteration projects the
# population onto the hand target with PROJECTION_STEPS chord-Newton steps.
SMOOTHING = 0.8
MIN_STD_RAD = float(np.deg2rad(0.2))
STOP_STD_RAD = float(np.deg2rad(0.5))
PROJECTION_STEPS = 3


def rotation_errors(rotation: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Angles and small-angle error vectors of a batch of orientations against a target.

    Args:
        rotation: World <- hand, shape (N, 3, 3).
        target: World <- target, shape (3, 3).

    Returns:
        ``(angle (N,) rad, error (N, 3))``: the angle of ``target^T R``, and the world-frame
        rotation vector (``sin(angle)`` long) that turns the hand back toward the target.
    """
    relative = np.einsum('ji,njk->nik', target, rotation)  # target^T R
    cos = np.clip((np.trace(relative, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    skew = 0.5 * (relative - np.transpose(relative, (0, 2, 1)))
    local = np.stack([skew[:, 2, 1], skew[:, 0, 2], skew[:, 1, 0]], axis=-1)
    return np.arccos(cos), -np.einsum('nij,nj->ni', rotation, local)


def _smallest(count: int, values: np.ndarray) -> np.ndarray:
    """Indices of the ``count`` smallest ``values``, in a stable order.

    A partition, then a sort of the candidates only.
    """
    if count >= len(values):
        return np.argsort(values, kind='stable')
    kth = np.partition(values, count - 1)[count - 1]
    candidates = np.flatnonzero(values <= kth)
    return candidates[np.argsort(values[candidates], kind='stable')[:count]]


def _first(count: int, tie_break: np.ndarray, miss: np.ndarray, ranks: np.ndarray):
    """Indices of the ``count`` first postures by (miss, rank where feasible, tie break).

    The order of ``np.lexsort((tie_break, np.where(miss > 0, 0, ranks), miss))[:count]``
    (infeasible postures after every feasible one, by their miss), without sorting the
    population by both keys (3 ms an iteration at 10,000): a sort of the keys alone finds the
    key of the last one chosen; those below it are ordered, and of those on it (on a plateau
    of the score, often most of the population) the ones with the smallest tie breaks are
    chosen. (``np.partition`` found that key in 1 ms when most keys are equal, the sort in
    0.1 ms.)
    """
    key = np.where(miss > 0, ranks.max() + 1.0 + miss, ranks)
    if count >= len(key):
        return np.lexsort((tie_break, key))
    kth = np.sort(key)[count - 1]
    below = np.flatnonzero(key < kth)
    below = below[np.lexsort((tie_break[below], key[below]))]
    tied = np.flatnonzero(key == kth)
    return np.concatenate([below, tied[_smallest(count - len(below), tie_break[tied])]])


class CemSolver(PosturalSolver):
    """The cross-entropy method with projection onto the hand constraint.

    Args:
        objective: Any objective (exact RULA/REBA or a surrogate).
        human: The human model.
        config: Side, tolerances, free joints, deadline.
        samples: Population per iteration.
        elite_fraction: Share of the population that updates the Gaussian.
        iterations: Most iterations.
        initial_std_deg: Initial standard deviation of every free joint, deg (capped at a
            quarter of its range).
        seed: Seed of the generator of each solve.
    """

    solver_name = 'cem'

    def __init__(self, objective: PostureObjective, human: HumanModel,
                 config: ProblemConfig = ProblemConfig(), *, samples: int = 10_000,
                 elite_fraction: float = 0.02, iterations: int = 20,
                 initial_std_deg: float = 20.0, seed: Optional[int] = 0):
        """Check the settings and read the hand chain."""
        super().__init__(objective, human, config)
        if samples < 2 or not 0 < elite_fraction <= 1 or iterations < 1:
            raise ConfigError(f'need samples >= 2, 0 < elite_fraction <= 1, iterations >= 1; '
                              f'got {samples}, {elite_fraction}, {iterations}')
        check_positive('initial_std_deg', initial_std_deg)
        self.samples = int(samples)
        self.elites = max(2, int(round(elite_fraction * samples)))
        self.iterations = int(iterations)
        span = (self.upper_rad - self.lower_rad)[self.free_index]
        self.initial_std_rad = np.minimum(np.deg2rad(initial_std_deg), span / 4.0)
        self.seed = seed
        self.chain = HandChain(human, HAND_FRAMES[config.side])

    def _errors(self, postures: np.ndarray, constraint: HandConstraint) -> tuple:
        """Hand errors of a joint-major population (22, N), against the constraint's target.

        Without an orientation tolerance, only the hand positions are computed.

        Returns:
            ``(error, angle)``: target minus hand, (3, N) m, then where orientation is
            constrained the rotation vectors back to the target, (3, N) more rows; the
            rotation angles from the target, (N,) rad, or None.
        """
        if constraint.orientation_tolerance_rad is None:
            return constraint.target_position_m[:, None] - self.chain.positions(postures), None
        position, rotation, _ = self.chain.forward(postures.T)
        angle, turn = rotation_errors(rotation, constraint.target_rotation)
        return np.concatenate([constraint.target_position_m - position, turn], axis=-1).T, angle

    def _project(self, postures: np.ndarray, constraint: HandConstraint, mean: np.ndarray):
        """Chord-Newton steps of a joint-major population onto the hand target, in place."""
        free = self.free_index
        jacobian = constraint.state(mean).frame_jacobian[:constraint.error_rows, free]
        # The damped pseudo-inverse J^T (J J^T + lambda^2 I)^-1, shared by the population.
        pseudo_inverse = dls_step(jacobian, np.eye(jacobian.shape[0]))
        lower, upper = self.lower_rad[free, None], self.upper_rad[free, None]
        for _ in range(PROJECTION_STEPS):
            error = self._errors(postures, constraint)[0]
            postures[free] = np.clip(postures[free] + pseudo_inverse @ error, lower, upper)

    def _optimize(self, initial_rad, constraint, clock: Clock, warm):
        rng = np.random.default_rng(self.seed)
        free = self.free_index
        lower, upper = self.lower_rad[free, None], self.upper_rad[free, None]
        start = initial_rad[free]
        mean, std = start.copy(), self.initial_std_rad.copy()
        best_posture = initial_rad
        best_key = (self.value(initial_rad), 0.0)
        tolerance = constraint.tolerance_m * INNER_TOLERANCE
        tolerance_rad = constraint.orientation_tolerance_rad
        # The population joint-major, (22, N): a row per joint, so that every operation on
        # a joint runs along contiguous memory; the held joints' rows never change.
        postures = np.repeat(initial_rad[:, None], self.samples, axis=1)
        iterations = evaluations = 0
        status, message = STATUS_OPTIMAL, ''
        try:
            for iterations in range(1, self.iterations + 1):
                clock.check()
                postures[free] = np.clip(
                    mean[:, None] + std[:, None] * rng.standard_normal((len(free), self.samples)),
                    lower, upper)
                postures[:, 0] = best_posture  # elitism: the best stays in the population
                center = initial_rad.copy()
                center[free] = mean
                self._project(postures, constraint, center)
                error, angle = self._errors(postures, constraint)
                miss = np.maximum(np.linalg.norm(error[:3], axis=0) - tolerance, 0.0) / tolerance
                if angle is not None:
                    miss += np.maximum(angle - tolerance_rad, 0.0) / tolerance_rad
                scores, ranks = self.objective.values_and_ranking(postures.T)
                evaluations += self.samples
                feasible = miss == 0
                if feasible.any():
                    # The best: lowest score, then the smallest change from the start.
                    lowest = np.flatnonzero(feasible & (scores == scores[feasible].min()))
                    change = np.linalg.norm(postures[free[:, None], lowest] - start[:, None],
                                            axis=0)
                    nearest = np.argmin(change)
                    if (scores[lowest[nearest]], change[nearest]) < best_key:
                        best_key = (scores[lowest[nearest]], change[nearest])
                        best_posture = postures[:, lowest[nearest]].copy()
                # Elites: ties (common on exact scores' plateaus) broken at random, so that
                # the Gaussian keeps the spread of a plateau instead of collapsing.
                order = _first(self.elites, rng.random(self.samples), miss, ranks)
                elites = postures[free[:, None], order]
                mean = (1 - SMOOTHING) * mean + SMOOTHING * elites.mean(axis=1)
                std = np.maximum((1 - SMOOTHING) * std + SMOOTHING * elites.std(axis=1),
                                 MIN_STD_RAD)
                if np.all(std < STOP_STD_RAD):
                    message = f'converged after {iterations} iterations'
                    break
            else:
                message = f'stopped after {iterations} iterations'
        except DeadlineReached:
            status = STATUS_DEADLINE
            message = (f'deadline of {self.config.deadline_s * 1e3:g} ms reached after '
                       f'{iterations - 1} iterations; returning the best feasible posture so far')
        return best_posture, iterations, evaluations, status, message
