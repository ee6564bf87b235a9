"""The one-posture path of DULA/DEBA equals Surrogate.evaluate, and is used where it applies."""
import numpy as np
import pytest

from dula_deba_ros.ergonomics.joints import JOINT_INDEX
from dula_deba_ros.ergonomics.task import TaskParameters
from dula_deba_ros.exceptions import ConfigError
from dula_deba_ros.nodes.assessment import Assessor, MonitorConfig
from dula_deba_ros.surrogates.model import Surrogate

FIELDS = ('right', 'left', 'value', 'gradient_right', 'gradient_left', 'gradient', 'rounded')
TASKS = [TaskParameters(),
         TaskParameters(load_kg=6.0, shock=True, activity_static=True, legs='unilateral',
                        coupling=2, shoulder_raised=True, load_mode='static')]


def postures(n, seed):
    rng = np.random.default_rng(seed)
    angles = rng.uniform(-1.3, 1.3, (n, 22))
    # Half of them with the left knee the more bent (DEBA's knee input is the larger knee).
    left, right = JOINT_INDEX['left_knee_flexion'], JOINT_INDEX['right_knee_flexion']
    angles[::2, left] = np.abs(angles[::2, right]) + 0.2
    return angles


@pytest.mark.parametrize('kind', ['dula', 'deba'])
@pytest.mark.parametrize('temperature', [2.0, None])
def test_one_posture_equals_evaluate_exactly(kind, temperature):
    surrogate = Surrogate.shipped(kind, temperature)
    one = surrogate.one_posture
    for task in TASKS:
        for angles in postures(60, 5):
            x = angles[None]
            assert surrogate.serves_one_posture(x, task)
            expected = surrogate._evaluate_batch(x, task, True)
            for got in (one(x, task), surrogate.evaluate(x, task)):
                for name in FIELDS:
                    e, g = getattr(expected, name), getattr(got, name)
                    assert g.shape == e.shape and g.dtype == e.dtype, name
                    np.testing.assert_array_equal(g, e, err_msg=name)
            # One posture of shape (22,) gives shape () (and (22,) gradients), as the batch
            # path does; without gradients, the same values.
            single = surrogate.evaluate(angles, task)
            flat = surrogate._evaluate_batch(angles, task, True)
            for name in FIELDS:
                e, g = getattr(flat, name), getattr(single, name)
                assert g.shape == e.shape and g.dtype == e.dtype, name
                np.testing.assert_array_equal(g, e, err_msg=name)
            values = surrogate.evaluate(x, task, gradient=False)
            assert values.gradient is None and values.gradient_left is None
            np.testing.assert_array_equal(values.value, expected.value)


@pytest.mark.parametrize('kind', ['dula', 'deba'])
def test_one_side_gradients(kind):
    surrogate = Surrogate.shipped(kind)
    one = surrogate.one_posture
    for angles in postures(30, 6):
        both = one(angles)
        worse = 'left' if both.left[0] > both.right[0] else 'right'
        only_worse = one(angles, gradient='worse')
        np.testing.assert_array_equal(only_worse.gradient, both.gradient)
        np.testing.assert_array_equal(getattr(only_worse, f'gradient_{worse}'),
                                      getattr(both, f'gradient_{worse}'))
        assert getattr(only_worse, 'gradient_' + ('left' if worse == 'right' else 'right')) \
            is None
        for side in ('right', 'left'):
            fixed = one(angles, gradient=side)
            np.testing.assert_array_equal(getattr(fixed, f'gradient_{side}'),
                                          getattr(both, f'gradient_{side}'))
        none = one(angles, gradient='none')
        assert none.gradient is None and none.gradient_right is None
        np.testing.assert_array_equal(none.value, both.value)
    with pytest.raises(ConfigError, match='gradient must be one of'):
        one(angles, gradient='up')


def test_serves_only_one_posture_with_scalar_task():
    surrogate = Surrogate.shipped('dula')
    assert surrogate.serves_one_posture(np.zeros(22), TaskParameters())
    assert not surrogate.serves_one_posture(np.zeros((2, 22)), TaskParameters())
    assert not surrogate.serves_one_posture(np.zeros((1, 22)),
                                            TaskParameters(load_kg=np.array([1.0])))
    # The smooth relaxation has no numpy network: no one-posture path.
    assert not Surrogate.smooth('dula').serves_one_posture(np.zeros(22), TaskParameters())
    with pytest.raises(ConfigError, match='trained network'):
        Surrogate.smooth('deba').one_posture(np.zeros(22))


@pytest.mark.parametrize('side', ['worse', 'right', 'left'])
def test_assessor_one_posture_matches_batch_of_the_same_posture(side):
    # The assessor scores one posture through the one-posture path and two or more through
    # Surrogate.evaluate; what it publishes must not depend on the path (up to float32
    # rounding: the batch path may sum in another order).
    assessor = Assessor(MonitorConfig(side=side))
    angles = postures(12, 7)
    batch = assessor.assess(angles)
    for i in range(len(angles)):
        single = assessor.assess(angles[i:i + 1])
        for method in ('dula', 'deba'):
            np.testing.assert_allclose(single.score(method), batch.score(method)[i:i + 1],
                                       rtol=1e-6)
            np.testing.assert_allclose(single.gradient(method), batch.gradient(method)[i:i + 1],
                                       rtol=1e-5, atol=1e-5)
        for one, many in zip(single.statuses(0), batch.statuses(i)):
            assert (one.name, one.level) == (many.name, many.level)
            assert [k for k, _ in one.values] == [k for k, _ in many.values]
            for (key, a), (_, b) in zip(one.values, many.values):
                try:
                    assert abs(float(a) - float(b)) <= 0.011, key
                except ValueError:
                    assert a == b, key
