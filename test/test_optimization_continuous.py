"""Continuous optimization: rate limit, warm start, deadline, failures, a moving target."""
import dataclasses

import numpy as np
import pytest

from dula_deba_ros.ergonomics.joints import JOINT_INDEX
from dula_deba_ros.exceptions import ConfigError
from dula_deba_ros.kinematics.human import HumanModel, RIGHT_HAND_FRAME
from dula_deba_ros.optimization.continuous import ContinuousSolver
from dula_deba_ros.optimization.objective import SurrogateObjective
from dula_deba_ros.optimization.slsqp import SlsqpSolver
from dula_deba_ros.surrogates.model import Surrogate


@pytest.fixture(scope='module')
def human():
    return HumanModel.from_height(1.75)


@pytest.fixture(scope='module')
def objective():
    return SurrogateObjective(Surrogate.shipped('dula'))


def start_posture():
    x = np.zeros(22)
    for name, deg in (('trunk_flexion', 35), ('neck_flexion', 30), ('right_shoulder_flexion', 70),
                      ('right_shoulder_abduction', 40), ('right_elbow_flexion', 40),
                      ('right_wrist_flexion', 25), ('left_elbow_flexion', 80)):
        x[JOINT_INDEX[name]] = np.deg2rad(deg)
    return x


def hand(human, x):
    return human.forward_kinematics(x, (RIGHT_HAND_FRAME,))[RIGHT_HAND_FRAME][:3, 3]


def test_rate_limit_warm_start_and_a_moving_target(human, objective):
    continuous = ContinuousSolver(SlsqpSolver(objective, human), rate_hz=30.0, deadline_s=5.0)
    x = start_posture()
    start_hand = hand(human, x)
    accepted = []
    # 100 Hz input; the hand target moves 2 cm along y over the run.
    for i in range(12):
        target = start_hand + np.array([0.0, 0.02 * i / 11, 0.0])
        out = continuous.step(x, target, stamp_s=i * 0.01)
        if out is not None:
            accepted.append((i, out))
    # Due stamps: 0, 0.04, 0.08 (every 1/30 s or more apart).
    assert [i for i, _ in accepted] == [0, 4, 8]
    assert continuous.skipped == 9 and continuous.solves == 3 == continuous.accepted
    assert [out.warm for _, out in accepted] == [False, True, True]
    first = accepted[0][1].result
    for i, out in accepted:
        result = out.result
        assert result.success and out.stamp_s == pytest.approx(i * 0.01)
        assert result.hand_error_m <= 0.005
        target = start_hand + np.array([0.0, 0.02 * i / 11, 0.0])
        np.testing.assert_allclose(hand(human, result.posture_rad), target, atol=0.005)
        assert result.exact_after <= result.exact_before
    # Warm solves run the last stages only, from the previous solution: fewer iterations.
    assert max(out.result.iterations for _, out in accepted[1:]) < first.iterations
    assert first.exact_after < first.exact_before
    np.testing.assert_array_equal(continuous.previous_rad, accepted[-1][1].result.posture_rad)


def test_late_solves_publish_nothing_and_keep_the_warm_start(human, objective):
    continuous = ContinuousSolver(SlsqpSolver(objective, human), rate_hz=10.0, deadline_s=5.0)
    x = start_posture()
    assert continuous.step(x, stamp_s=0.0) is not None
    previous = continuous.previous_rad.copy()
    # Too short a deadline from here on.
    continuous.deadline_s = 1e-6
    continuous.solver.config = dataclasses.replace(continuous.solver.config, deadline_s=1e-6)
    assert continuous.step(x, stamp_s=1.0) is None
    assert continuous.late == 1
    np.testing.assert_array_equal(continuous.previous_rad, previous)


def test_failures_and_a_replay_that_starts_over(human, objective):
    continuous = ContinuousSolver(SlsqpSolver(objective, human), deadline_s=5.0)
    x = start_posture()
    bad = x.copy()
    bad[3] = np.nan
    assert continuous.step(bad, stamp_s=0.0) is None and continuous.failed == 1
    far = hand(human, x) + np.array([2.0, 0.0, 0.0])
    assert continuous.step(x, far, stamp_s=1.0) is None and continuous.failed == 2
    assert continuous.previous_rad is None
    assert continuous.step(x, stamp_s=2.0).warm is False
    assert continuous.step(x, stamp_s=3.0).warm is True
    # Stamps going back: a replay started again; the next solve is cold.
    assert continuous.step(x, stamp_s=0.5).warm is False


@pytest.mark.parametrize('options, message', [
    (dict(rate_hz=0.0), 'rate_hz'), (dict(rate_hz=float('nan')), 'rate_hz'),
    (dict(deadline_s=-1.0), 'deadline_s'), (dict(deadline_s=float('inf')), 'deadline_s')])
def test_bad_settings_are_refused(human, objective, options, message):
    with pytest.raises(ConfigError, match=message):
        ContinuousSolver(SlsqpSolver(objective, human), **options)
    with pytest.raises(ConfigError, match='SLSQP'):
        ContinuousSolver(object())


def test_without_a_rate_every_step_solves(human, objective):
    continuous = ContinuousSolver(SlsqpSolver(objective, human), rate_hz=None, deadline_s=5.0)
    x = start_posture()
    outs = [continuous.step(x, stamp_s=i * 0.001) for i in range(3)]
    assert all(out is not None for out in outs) and continuous.skipped == 0
    assert [out.warm for out in outs] == [False, True, True]
