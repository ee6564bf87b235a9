"""SLSQP and CEM.

A convex toy with a known optimum, bounds, deadlines, every failure result, and real
surrogates lowering the exact score while the hand stays put.
"""
import dataclasses

import numpy as np
import pytest

from dula_deba_ros.ergonomics.joints import JOINT_INDEX
from dula_deba_ros.exceptions import ConfigError
from dula_deba_ros.kinematics.human import HumanModel, RIGHT_HAND_FRAME
from dula_deba_ros.optimization.cem import CemSolver
from dula_deba_ros.optimization.objective import (
    ExactObjective, PostureObjective, SurrogateObjective)
from dula_deba_ros.optimization.problem import ProblemConfig
from dula_deba_ros.optimization.result import STATUSES
from dula_deba_ros.optimization.slsqp import SlsqpSolver
from dula_deba_ros.surrogates.model import Surrogate

SMALL_CEM = dict(samples=1000, iterations=15, elite_fraction=0.05)


class Quadratic(PostureObjective):
    """sum w (x - x*)^2 over the canonical joints: convex, minimum at x*."""

    name = 'quadratic'
    differentiable = True

    def __init__(self, optimum_rad, weights=None):
        """Minimum at ``optimum_rad`` (22,), per-joint ``weights``."""
        self.optimum = np.asarray(optimum_rad, dtype=float)
        self.weights = np.ones(22) if weights is None else np.asarray(weights, dtype=float)

    def values(self, angles_rad):
        """Batched values, (N, 22) -> (N,)."""
        return ((np.asarray(angles_rad) - self.optimum) ** 2 * self.weights).sum(axis=-1)

    def value_and_gradient(self, angles_rad):
        """Value and analytic gradient at one posture."""
        delta = np.asarray(angles_rad) - self.optimum
        return float((delta ** 2 * self.weights).sum()), 2.0 * self.weights * delta


@pytest.fixture(scope='module')
def human():
    return HumanModel.from_height(1.75)


def posture(**degrees):
    x = np.zeros(22)
    for name, value in degrees.items():
        x[JOINT_INDEX[name]] = np.deg2rad(value)
    return x


OPTIMUM = posture(trunk_flexion=10, neck_flexion=15, right_shoulder_flexion=40,
                  right_shoulder_abduction=15, right_elbow_flexion=70, right_wrist_flexion=10)


def hand_position(human, x):
    return human.forward_kinematics(x, (RIGHT_HAND_FRAME,))[RIGHT_HAND_FRAME][:3, 3]


@pytest.mark.parametrize('solver', ['slsqp', 'cem'])
def test_convex_toy_reaches_its_known_optimum(human, solver):
    # The optimum is feasible for its own hand position, so it solves the constrained problem.
    target = hand_position(human, OPTIMUM)
    start = OPTIMUM + posture(trunk_flexion=8, right_shoulder_flexion=-10, neck_flexion=20,
                              right_elbow_flexion=12, right_forearm_pronation=15)
    objective = Quadratic(OPTIMUM)
    if solver == 'slsqp':
        result = SlsqpSolver(objective, human, max_iterations=100, ftol=1e-10).solve(
            start, target)
        tolerance_deg = 0.1
    else:
        result = CemSolver(objective, human, **SMALL_CEM).solve(start, target)
        tolerance_deg = 3.0
    assert result.success, result.message
    assert result.status == 'optimal'
    np.testing.assert_allclose(np.rad2deg(result.posture_rad), np.rad2deg(OPTIMUM),
                               atol=tolerance_deg)
    assert result.hand_error_m <= 0.005
    assert result.score_after < result.score_before
    np.testing.assert_array_equal(result.start_rad, start)


@pytest.mark.parametrize('solver', ['slsqp', 'cem'])
def test_an_optimum_beyond_the_range_of_motion_stops_at_the_bound(human, solver):
    # Neck flexion does not move the hand; its optimum (80 deg) is past the range (50 deg).
    optimum = posture(neck_flexion=80)
    start = posture(neck_flexion=-20)
    objective = Quadratic(optimum)
    if solver == 'slsqp':
        result = SlsqpSolver(objective, human, max_iterations=100, ftol=1e-10).solve(start)
    else:
        result = CemSolver(objective, human, **SMALL_CEM).solve(start)
    neck = np.rad2deg(result.posture_rad[JOINT_INDEX['neck_flexion']])
    assert neck == pytest.approx(50.0, abs=0.5)
    assert np.all(result.posture_rad <= human.upper_rad + 1e-12)
    assert np.all(result.posture_rad >= human.lower_rad - 1e-12)


def test_only_the_free_joints_move(human):
    config = ProblemConfig(free_joints=('neck_flexion', 'neck_rotation'))
    start = posture(trunk_flexion=30, neck_flexion=30, neck_rotation=30, left_elbow_flexion=40)
    result = SlsqpSolver(Quadratic(np.zeros(22)), human, config).solve(start)
    moved = np.flatnonzero(~np.isclose(result.posture_rad, start))
    assert set(moved) <= {JOINT_INDEX['neck_flexion'], JOINT_INDEX['neck_rotation']}
    assert result.posture_rad[JOINT_INDEX['neck_flexion']] == pytest.approx(0, abs=1e-3)


@pytest.mark.parametrize('solver', ['slsqp', 'cem'])
def test_a_missed_deadline_returns_the_best_feasible_posture(human, solver):
    config = ProblemConfig(deadline_s=1e-6)
    start = posture(trunk_flexion=40, right_shoulder_flexion=60, right_elbow_flexion=30)
    objective = SurrogateObjective(Surrogate.smooth('dula', 3.0))
    if solver == 'slsqp':
        result = SlsqpSolver(objective, human, config).solve(start)
    else:
        result = CemSolver(objective, human, config, **SMALL_CEM).solve(start)
    assert not result.success
    assert result.status == 'deadline'
    assert 'deadline' in result.message
    assert result.hand_error_m <= 0.005
    assert result.score_after <= result.score_before


@pytest.mark.parametrize('solver', ['slsqp', 'cem'])
def test_failures_are_results_with_a_reason(human, solver):
    objective = SurrogateObjective(Surrogate.smooth('dula', 3.0))
    if solver == 'slsqp':
        engine = SlsqpSolver(objective, human)
    else:
        engine = CemSolver(objective, human, **SMALL_CEM)
    outside = posture(right_elbow_flexion=170)
    cases = {
        'invalid_input': [(np.zeros(21), None), (np.full(22, np.nan), None),
                          (np.zeros(22), np.zeros(5))],
        'outside_range': [(outside, None)],
        'infeasible_target': [(np.zeros(22), np.array([1.5, 0.0, 1.2]))],
    }
    for status, calls in cases.items():
        for start, target in calls:
            result = engine.solve(start, target)
            assert not result.success
            assert result.status == status
            assert result.status in STATUSES
            assert result.message
    outside_result = engine.solve(outside)
    assert 'right_elbow_flexion' in outside_result.message
    np.testing.assert_array_equal(outside_result.posture_rad, outside)
    far = engine.solve(np.zeros(22), np.array([1.5, 0.0, 1.2]))
    assert 'not reachable' in far.message
    assert far.hand_error_m > 0.5


def test_a_reachable_new_target_is_reached(human):
    start = posture(right_shoulder_flexion=30, right_elbow_flexion=60)
    target = hand_position(human, start) + np.array([0.05, 0.05, -0.05])
    result = SlsqpSolver(SurrogateObjective(Surrogate.smooth('dula', 3.0)), human).solve(
        start, target)
    assert result.success
    assert np.linalg.norm(result.hand_position_m - target) <= 0.005


def test_surrogates_lower_the_exact_score_with_the_hand_held(human):
    start = posture(trunk_flexion=35, trunk_rotation=20, neck_flexion=35, neck_rotation=30,
                    right_shoulder_flexion=70, right_shoulder_abduction=40,
                    right_elbow_flexion=40, right_wrist_flexion=30, right_wrist_deviation=15)
    slsqp = SlsqpSolver(SurrogateObjective(Surrogate.smooth('dula', 2.0)), human).solve(start)
    assert slsqp.success, slsqp.message
    assert slsqp.exact_after < slsqp.exact_before
    assert slsqp.hand_error_m <= 0.005
    assert slsqp.iterations > 0 and slsqp.evaluations > 0 and slsqp.wall_time_s > 0
    cem = CemSolver(ExactObjective('rula'), human, **SMALL_CEM).solve(start)
    assert cem.success
    assert cem.exact_after < cem.exact_before
    assert cem.hand_error_m <= 0.005


def test_cem_holds_the_hand_orientation_too(human):
    # With an orientation tolerance, CEM projects and scores with the hand's rotation as well.
    config = ProblemConfig(orientation_tolerance_deg=10.0)
    start = posture(trunk_flexion=35, neck_flexion=35, right_shoulder_flexion=70,
                    right_shoulder_abduction=40, right_elbow_flexion=40, right_wrist_flexion=30)
    result = CemSolver(ExactObjective('rula'), human, config, **SMALL_CEM).solve(start)
    assert result.success, result.message
    assert result.exact_after < result.exact_before
    assert result.hand_error_m <= 0.005
    assert result.orientation_error_rad <= np.deg2rad(10.0)


def test_cem_is_seeded(human):
    start = posture(trunk_flexion=30, neck_flexion=30, right_shoulder_flexion=60)
    first = CemSolver(ExactObjective('reba'), human, seed=3, **SMALL_CEM).solve(start)
    again = CemSolver(ExactObjective('reba'), human, seed=3, **SMALL_CEM).solve(start)
    np.testing.assert_array_equal(first.posture_rad, again.posture_rad)


def test_warm_start_is_used_and_scores_stay_those_of_the_start(human):
    start = posture(trunk_flexion=30, neck_flexion=30, right_shoulder_flexion=60)
    objective = SurrogateObjective(Surrogate.smooth('dula', 2.0))
    solver = SlsqpSolver(objective, human)
    cold = solver.solve(start)
    warm = solver.solve(start, warm_start_rad=cold.posture_rad)
    assert warm.score_before == cold.score_before
    assert warm.score_after <= cold.score_after + 1e-9


def test_results_are_frozen(human):
    result = SlsqpSolver(Quadratic(np.zeros(22)), human).solve(np.zeros(22))
    with pytest.raises(dataclasses.FrozenInstanceError):
        result.success = False
    with pytest.raises(ValueError):
        result.posture_rad[0] = 1.0


def test_solver_settings_are_checked(human):
    with pytest.raises(ConfigError, match='gradient'):
        SlsqpSolver(ExactObjective('rula'), human)
    with pytest.raises(ConfigError, match='side'):
        SlsqpSolver(SurrogateObjective(Surrogate.smooth('dula'), side='left'), human)
    with pytest.raises(ConfigError):
        CemSolver(ExactObjective('rula'), human, samples=1)


def test_cem_elites_are_the_first_of_the_full_order():
    # The partition-based choice equals the full lexicographic sort it replaces, ties and all.
    from dula_deba_ros.optimization.cem import _first
    rng = np.random.default_rng(1)
    for _ in range(200):
        n = int(rng.integers(5, 2000))
        count = int(rng.integers(1, n + 3))
        miss = np.where(rng.random(n) < 0.6, 0.0, rng.integers(1, 5, n) / 4.0)
        ranks = rng.integers(1, 8, n) + rng.integers(0, 3, n) / 10.0
        tie_break = rng.random(n)
        want = np.lexsort((tie_break, np.where(miss > 0, 0.0, ranks), miss))[:count]
        np.testing.assert_array_equal(_first(count, tie_break, miss, ranks), want)
