"""The side encoder and the numpy paths of the surrogates equal their references."""
import numpy as np
import pytest
import torch

from dula_deba_ros.ergonomics.joints import JOINT_INDEX, mirror
from dula_deba_ros.ergonomics.task import TaskParameters
from dula_deba_ros.surrogates.encoding import encode, JOINT_FEATURES
from dula_deba_ros.surrogates.fast import NumpyNet
from dula_deba_ros.surrogates.model import Surrogate
from dula_deba_ros.surrogates.sampling import uniform_postures
from dula_deba_ros.surrogates.side_encoder import side_encoder
from dula_deba_ros.surrogates.smooth_numpy import BLOCK_ROWS, SmoothGradient
from dula_deba_ros.surrogates.smooth_scalar import ScalarSmooth

KINDS = ('dula', 'deba')


def encoded(kind, n, seed, scale=0.5):
    rng = np.random.default_rng(seed)
    task = TaskParameters(load_kg=rng.uniform(0, 12, n), shock=rng.random(n) < 0.2,
                          trunk_supported=rng.random(n) < 0.3, coupling=rng.integers(0, 4, n))
    return encode(kind, scale * uniform_postures(rng, n), task)


@pytest.mark.parametrize('kind', KINDS)
@pytest.mark.parametrize('temperature', [2.0, 20.0])
def test_numpy_relaxation_gradient_is_the_derivative_of_its_value(kind, temperature):
    # Central differences in float64; more rows than a block (blocks joined in order).
    x = encoded(kind, BLOCK_ROWS + 300, 1).astype(np.float64)
    relaxation = SmoothGradient(kind, temperature)
    n_joints = len(JOINT_FEATURES[kind])
    value, grad = relaxation.value_and_gradient(x)
    assert (np.abs(grad) > 1e-3).mean() > 0.05
    eps = 1e-6
    for j in range(n_joints):
        step = np.zeros_like(x)
        step[:, j] = eps
        numeric = (relaxation.value_and_gradient(x + step)[0]
                   - relaxation.value_and_gradient(x - step)[0]) / (2 * eps)
        np.testing.assert_allclose(grad[:, j], numeric, atol=1e-6)
    value32, grad32 = relaxation.value_and_gradient(x.astype(np.float32))
    assert value32.dtype == grad32.dtype == np.float32
    np.testing.assert_allclose(value32, value, atol=2e-5)
    np.testing.assert_allclose(grad32, grad, atol=2e-5)


@pytest.mark.parametrize('kind', KINDS)
@pytest.mark.parametrize('temperature', [0.5, 3.0, 30.0])
@pytest.mark.parametrize('shaping', [0.0, 0.25])
def test_scalar_relaxation_equals_the_numpy_relaxation(kind, temperature, shaping):
    x = encoded(kind, 1000, 2).astype(np.float64)
    n_joints = len(JOINT_FEATURES[kind])
    values, grads = SmoothGradient(kind, temperature).value_and_gradient(x, shaping)
    scalar = ScalarSmooth(kind, temperature)
    for row, value, grad in zip(x, values, grads):
        expected, partial = scalar.value_and_gradient(row.tolist(), n_joints, shaping)
        assert value == pytest.approx(expected, abs=1e-9)
        np.testing.assert_allclose(grad, partial, atol=1e-9)
    assert (np.abs(grads) > 1e-3).mean() > 0.02


@pytest.mark.parametrize('kind', KINDS)
def test_side_encoder_left_is_the_mirrored_right_and_chains_back(kind):
    encoder = side_encoder(kind)
    rng = np.random.default_rng(3)
    angles = uniform_postures(rng, 50)
    # Half of them with the left knee the more bent, and one tie.
    left, right = JOINT_INDEX['left_knee_flexion'], JOINT_INDEX['right_knee_flexion']
    angles[::2, left] = angles[::2, right] + 5
    angles[1, left] = angles[1, right]
    np.testing.assert_array_equal(encoder.joints(angles, 'left'),
                                  encoder.joints(mirror(angles), 'right'))
    tasks = np.zeros(encoder.n_features - encoder.n_joints)
    both = encoder.encode_both(angles, tasks).reshape(2, 50, -1)
    for i, side in enumerate(('right', 'left')):
        np.testing.assert_allclose(both[i, :, :encoder.n_joints], encoder.joints(angles, side),
                                   atol=1e-4)
        # The chain back: d(features)/d(radians) by finite differences, per joint.
        weights = rng.standard_normal((50, encoder.n_joints))
        got = encoder.to_joints(weights, angles, side)
        eps = 1e-3
        for j in range(22):
            step = np.zeros(22)
            step[j] = eps
            plus = (encoder.joints(angles + np.rad2deg(step), side) * weights).sum(-1)
            minus = (encoder.joints(angles - np.rad2deg(step), side) * weights).sum(-1)
            numeric = (plus - minus) / (2 * eps)
            untied = np.ones(50, bool)
            untied[1] = j not in (left, right)
            np.testing.assert_allclose(got[untied, j], numeric[untied], rtol=1e-6, atol=1e-6)
        for row in (0, 1, 3):
            np.testing.assert_allclose(weights[row] @ encoder.chain(angles[row], side),
                                       got[row], atol=1e-9)


@pytest.mark.parametrize('kind', KINDS)
@pytest.mark.parametrize('dtype', [np.float32, np.float64])
def test_folded_numpy_network_equals_torch(kind, dtype):
    module = Surrogate.shipped(kind).module
    x = encoded(kind, 300, 4, scale=1.0)
    net = NumpyNet(module, dtype=dtype)
    xt = torch.from_numpy(x.astype(np.float64)).requires_grad_(True)
    out = module.double()(xt)
    (reference,) = torch.autograd.grad(out.sum(), xt)
    module.float()
    value, grad = net.value_and_gradient(x.astype(dtype))
    tolerance = 1e-4 if dtype == np.float32 else 1e-8
    np.testing.assert_allclose(value, out.detach().numpy(), atol=tolerance)
    # The trained band steps are a hundredth of a degree wide: large, sharp gradients.
    scale = np.abs(reference.numpy()).max()
    np.testing.assert_allclose(grad, reference.numpy(), rtol=10 * tolerance,
                               atol=tolerance * scale)
    np.testing.assert_array_equal(net.values(x.astype(dtype)), value)


@pytest.mark.parametrize('kind', KINDS)
def test_batch_steering_gradient_equals_the_few_rows_path(kind):
    # Over 16 rows the steering gradient is numpy, up to 16 plain floats: the same numbers.
    surrogate = Surrogate.shipped(kind)
    angles = np.deg2rad(0.4 * uniform_postures(np.random.default_rng(5), 30))
    many = surrogate.evaluate(angles)
    for i in range(0, 30, 7):
        few = surrogate.evaluate(angles[i:i + 2])
        np.testing.assert_allclose(few.gradient_right, many.gradient_right[i:i + 2], atol=1e-4)
        np.testing.assert_allclose(few.gradient_left, many.gradient_left[i:i + 2], atol=1e-4)


@pytest.mark.parametrize('kind', KINDS)
def test_batch_shapes_empty_and_across_blocks(kind):
    surrogate = Surrogate.shipped(kind)
    empty = surrogate.evaluate(np.zeros((0, 22)))
    assert empty.value.shape == (0,) and empty.gradient.shape == (0, 22)
    rng = np.random.default_rng(6)
    angles = rng.uniform(-1, 1, (3, 4, 22))
    task = TaskParameters(load_kg=np.linspace(0, 12, 4))
    shaped = surrogate.evaluate(angles, task)
    flat = surrogate.evaluate(angles.reshape(12, 22),
                              TaskParameters(load_kg=np.tile(np.linspace(0, 12, 4), 3)))
    assert shaped.value.shape == (3, 4) and shaped.gradient_left.shape == (3, 4, 22)
    np.testing.assert_array_equal(shaped.value.reshape(-1), flat.value)
    np.testing.assert_array_equal(shaped.gradient.reshape(12, 22), flat.gradient)
    # A batch of several blocks: each posture as in a batch of one block.
    many = rng.uniform(-1, 1, (5000, 22))
    whole = surrogate.evaluate(many)
    part = surrogate.evaluate(many[2500:])
    np.testing.assert_allclose(whole.value[2500:], part.value, atol=1e-5)
    np.testing.assert_allclose(whole.gradient[2500:], part.gradient, atol=1e-4)
