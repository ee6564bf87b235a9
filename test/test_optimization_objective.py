"""Objectives of the postural optimizers.

The one-posture paths against torch, gradients against finite differences, exact scores
and their tie-breaking ranking, continuation.
"""
import numpy as np
import pytest
import torch

from dula_deba_ros.ergonomics.joints import JOINT_INDEX, RangeOfMotion
from dula_deba_ros.ergonomics.reba import reba
from dula_deba_ros.ergonomics.rula import rula
from dula_deba_ros.ergonomics.task import TaskParameters
from dula_deba_ros.exceptions import ConfigError
from dula_deba_ros.optimization.objective import (
    exact_side_scores, ExactObjective, SurrogateObjective)
from dula_deba_ros.surrogates.encoding import encode, JOINT_FEATURES
from dula_deba_ros.surrogates.model import Surrogate
from dula_deba_ros.surrogates.network import SurrogateConfig, SurrogateNet
from dula_deba_ros.surrogates.side_encoder import side_encoder
from dula_deba_ros.surrogates.smooth_scalar import ScalarSmooth

TASKS = {'dula': TaskParameters(load_kg=3.0, muscle_use=True),
         'deba': TaskParameters(load_kg=6.0, coupling=1, legs='unilateral')}


def postures_deg(count, seed=0):
    rom = RangeOfMotion.default()
    return np.random.default_rng(seed).uniform(rom.lower_deg, rom.upper_deg, (count, 22))


def torch_value_and_grad(module, inputs):
    x = torch.tensor(inputs, dtype=torch.float64, requires_grad=True)
    out = module.double()(x)
    (grad,) = torch.autograd.grad(out.sum(), x)
    return out.detach().numpy(), grad.numpy()


@pytest.mark.parametrize('kind', ['dula', 'deba'])
def test_shaping_adds_the_group_scores_with_their_gradient(kind):
    inputs = encode(kind, postures_deg(30, seed=1), TASKS[kind]).astype(float)
    smooth = ScalarSmooth(kind, 10.0)
    joints = len(JOINT_FEATURES[kind])
    step = 1e-5
    for row in inputs:
        plain, _ = smooth.value_and_gradient(row, joints)
        shaped, grad = smooth.value_and_gradient(row, joints, shaping=0.5)
        assert shaped > plain + 0.5  # the two group scores are at least 1 each
        for index in range(joints):
            up, down = row.copy(), row.copy()
            up[index] += step
            down[index] -= step
            fd = (smooth.value_and_gradient(up, joints, 0.5)[0]
                  - smooth.value_and_gradient(down, joints, 0.5)[0]) / (2 * step)
            assert grad[index] == pytest.approx(fd, abs=1e-4)


@pytest.mark.parametrize('activation', ['silu', 'gelu', 'relu', 'tanh', 'softplus'])
def test_network_objective_equals_torch(activation):
    # One posture goes through the network's float64 numpy copy.
    torch.manual_seed(0)
    kind = 'dula'
    config = SurrogateConfig(kind=kind, hidden=(16, 8), activation=activation,
                             band_features=True, band_temperature=2.0,
                             edges=((0, 20.0, 1.0), (3, 45.0, 1.0), (8, -15.0, 1.0)))
    n = config.n_inputs
    net = SurrogateNet(config, offset=torch.full((n,), 10.0), scale=torch.full((n,), 40.0))
    with torch.no_grad():
        for p in net.mlp.parameters():
            p.normal_(0, 0.5)
    angles_deg = postures_deg(50, seed=2)
    inputs = encode(kind, angles_deg, TASKS[kind]).astype(float)
    expected, expected_grad = torch_value_and_grad(net, inputs)
    objective = SurrogateObjective(Surrogate(kind, net), TASKS[kind])
    encoder = side_encoder(kind)
    for angles, value_ref, grad_ref in zip(angles_deg, expected, expected_grad):
        value, grad = objective.value_and_gradient(np.deg2rad(angles))
        assert value == pytest.approx(value_ref, abs=1e-6)
        # 1e-6 per degree of the features, in score per radian.
        np.testing.assert_allclose(
            grad, grad_ref[:encoder.n_joints] @ encoder.chain(angles, 'right'), atol=6e-5)


def test_a_module_without_a_numpy_copy_goes_through_torch():
    torch.manual_seed(0)
    linear = torch.nn.Linear(23, 1)
    module = torch.nn.Sequential(linear, torch.nn.Flatten(-2))
    objective = SurrogateObjective(Surrogate('dula', module), TASKS['dula'])
    weights = linear.weight.detach().double().numpy()[0]
    bias = float(linear.bias)
    angles_deg = postures_deg(5, seed=6)
    inputs = encode('dula', angles_deg, TASKS['dula']).astype(float)
    encoder = side_encoder('dula')
    joint_weights = weights[:encoder.n_joints]
    for angles, row in zip(angles_deg, inputs):
        value, grad = objective.value_and_gradient(np.deg2rad(angles))
        assert value == pytest.approx(row @ weights + bias, abs=1e-4)
        np.testing.assert_allclose(grad, joint_weights @ encoder.chain(angles, 'right'),
                                   rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(objective.values(np.deg2rad(angles_deg)), inputs @ weights + bias,
                               atol=1e-4)


@pytest.mark.parametrize('kind', ['dula', 'deba'])
@pytest.mark.parametrize('side', ['right', 'left'])
def test_surrogate_objective_matches_evaluate_and_finite_differences(kind, side):
    task = TaskParameters(activity_static=True, load_kg=1.0)
    surrogate = Surrogate.smooth(kind, 5.0)
    objective = SurrogateObjective(surrogate, task, side)
    angles = np.deg2rad(postures_deg(8, seed=3))
    reference = surrogate.evaluate(angles, task)
    expected = reference.right if side == 'right' else reference.left
    expected_grad = reference.gradient_right if side == 'right' else reference.gradient_left
    step = 1e-6
    for x, value_ref, grad_ref in zip(angles, expected, expected_grad):
        value, grad = objective.value_and_gradient(x)
        assert value == pytest.approx(value_ref, abs=1e-4)
        np.testing.assert_allclose(grad, grad_ref, atol=2e-3 * max(1, np.abs(grad).max()))
        fd = np.array([(objective.value_and_gradient(x + step * e)[0]
                        - objective.value_and_gradient(x - step * e)[0]) / (2 * step)
                       for e in np.eye(22)])
        np.testing.assert_allclose(grad, fd, atol=1e-4)
    np.testing.assert_allclose(objective.values(angles), expected, atol=1e-4)


def test_deba_gradient_goes_to_the_larger_knee():
    objective = SurrogateObjective(Surrogate.smooth('deba', 5.0))
    posture = np.zeros(22)
    posture[JOINT_INDEX['right_knee_flexion']] = np.deg2rad(20)
    posture[JOINT_INDEX['left_knee_flexion']] = np.deg2rad(32)
    grad = objective.value_and_gradient(posture)[1]
    assert grad[JOINT_INDEX['right_knee_flexion']] == 0
    assert grad[JOINT_INDEX['left_knee_flexion']] > 0


@pytest.mark.parametrize('kind', ['rula', 'reba'])
def test_exact_objective_scores_one_side_and_ranks_ties_by_the_groups(kind):
    angles_deg = postures_deg(500, seed=4)
    task = TaskParameters(load_kg=2.5)
    result = (rula if kind == 'rula' else reba)(angles_deg, task)
    for side in ('right', 'left'):
        objective = ExactObjective(kind, task, side)
        values, ranking = objective.values_and_ranking(np.deg2rad(angles_deg))
        np.testing.assert_array_equal(values, result.side(side).score)
        np.testing.assert_array_equal(np.floor(ranking), values)
        groups = result.side(side).table_a.astype(int) + result.side(side).table_b
        same = values == values[0]
        order = np.argsort(ranking[same], kind='stable')
        assert np.all(np.diff(groups[same][order]) >= 0)
    np.testing.assert_array_equal(
        exact_side_scores(kind, np.deg2rad(angles_deg), 'right', task),
        result.right.score)


def test_exact_objective_has_no_gradient():
    with pytest.raises(ConfigError, match='gradient'):
        ExactObjective('rula').value_and_gradient(np.zeros(22))


def test_continuation_softens_then_ends_with_the_objective():
    objective = SurrogateObjective(Surrogate.smooth('dula', 2.0), continuation_deg=(30, 10, 1))
    stages = objective.continuation()
    assert stages[-1] is objective
    assert [s.name for s in stages[:-1]] == [
        'soft-dula@30deg+0.25groups', 'soft-dula@10deg+0.25groups']
    x = np.deg2rad(postures_deg(1, seed=5)[0])
    assert stages[0].value(x) > objective.value(x)  # the group scores are added
    no_stages = SurrogateObjective(Surrogate.smooth('dula', 2.0), continuation_deg=())
    assert no_stages.continuation() == (no_stages,)


def test_bad_objective_settings_are_config_errors():
    with pytest.raises(ConfigError, match='side'):
        SurrogateObjective(Surrogate.smooth('dula'), side='middle')
    with pytest.raises(ConfigError, match='scalar'):
        SurrogateObjective(Surrogate.smooth('dula'), TaskParameters(load_kg=np.array([1, 2])))
    with pytest.raises(ConfigError, match='exact'):
        ExactObjective('owas')
