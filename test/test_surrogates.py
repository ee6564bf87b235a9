"""DULA/DEBA: training, checkpoints, gradients, the shipped models, the smooth relaxation."""
import copy

import numpy as np
import pytest
import torch

from dula_deba_ros.ergonomics import JOINT_INDEX, mirror, reba, rula, TaskParameters, Thresholds
from dula_deba_ros.exceptions import CheckpointError
from dula_deba_ros.surrogates import checkpoint as ckpt
from dula_deba_ros.surrogates.encoding import encode, FEATURES, JOINT_FEATURES, labels
from dula_deba_ros.surrogates.evaluation import predict, score_test_sets
from dula_deba_ros.surrogates.metrics import agreement
from dula_deba_ros.surrogates.model import Surrogate
from dula_deba_ros.surrogates.network import SurrogateConfig
from dula_deba_ros.surrogates.sampling import balanced_sample, uniform_postures
from dula_deba_ros.surrogates.smooth_numpy import SmoothGradient
from dula_deba_ros.surrogates.training import build_model, train, TrainConfig

# The floor (the paper, on its label-balanced test set): accuracy and lowest
# confusion-matrix diagonal. The paper gives no uniform-ROM figure; 98.5 % is this package's.
FLOOR = {'dula': (0.9973, 0.9938), 'deba': (0.9916, 0.985)}
UNIFORM_FLOOR = 0.985


@pytest.fixture(scope='module', autouse=True)
def one_thread():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def test_tiny_model_trains_in_seconds_and_beats_a_constant_predictor(tmp_path):
    config = SurrogateConfig(kind='dula', hidden=(32, 32), band_features=True)
    model, metrics = train(config, TrainConfig(epochs=4, samples_per_epoch=20_000,
                                               val_size=7_000, batch_size=128, lr=3e-3,
                                               threads=1),
                           checkpoint=tmp_path / 'tiny.pt', progress=False)
    sample = balanced_sample('dula', np.random.default_rng(99), 7_000)
    predicted = predict(model, sample.inputs)
    mse = float(np.mean((predicted - sample.labels) ** 2))
    constant_mse = float(np.var(sample.labels))
    assert mse < 0.5 * constant_mse
    assert agreement(predicted, sample.labels, 1, 7)['accuracy'] > 0.3
    assert len(metrics['learning_curve']) == 4
    assert (tmp_path / 'tiny.pt').is_file() and (tmp_path / 'tiny.pt.last').is_file()


def test_training_resumes_from_its_last_checkpoint(tmp_path):
    config = SurrogateConfig(kind='deba', hidden=(16,))
    first = TrainConfig(epochs=1, samples_per_epoch=6_000, val_size=1_200, threads=1)
    train(config, first, checkpoint=tmp_path / 'm.pt', progress=False)
    more = TrainConfig(epochs=2, samples_per_epoch=6_000, val_size=1_200, threads=1)
    _, metrics = train(config, more, checkpoint=tmp_path / 'm.pt', resume=True,
                       progress=False)
    assert [c['epoch'] for c in metrics['learning_curve']] == [1, 2]


def small_model(kind='dula', band=True):
    return build_model(SurrogateConfig(kind=kind, hidden=(8, 8), band_features=band))


@pytest.mark.parametrize('kind', ['dula', 'deba'])
def test_checkpoint_round_trip_rebuilds_the_same_function(tmp_path, kind):
    model = small_model(kind)
    torch.nn.init.normal_(model.mlp[-1].weight)
    path = tmp_path / 'model.pt'
    ckpt.save_checkpoint(path, model, Thresholds(abduction_deg=25), metrics={'a': 1})
    loaded, thresholds, payload = ckpt.load_checkpoint(path)
    x = torch.from_numpy(balanced_sample(kind, np.random.default_rng(1), 240).inputs)
    with torch.no_grad():
        torch.testing.assert_close(loaded(x), model(x))
    assert thresholds.abduction_deg == 25
    assert payload['metrics'] == {'a': 1}
    assert payload['features'] == list(FEATURES[kind])


def test_checkpoint_errors_name_the_problem(tmp_path):
    with pytest.raises(CheckpointError, match='not found'):
        ckpt.load_checkpoint(tmp_path / 'missing.pt')
    corrupt = tmp_path / 'corrupt.pt'
    corrupt.write_bytes(b'not a checkpoint')
    with pytest.raises(CheckpointError, match='not a readable checkpoint'):
        ckpt.load_checkpoint(corrupt)
    path = tmp_path / 'model.pt'
    ckpt.save_checkpoint(path, small_model(), Thresholds())
    payload = torch.load(path, weights_only=True)
    for change, message in ((dict(format_version=99), 'format version 99'),
                            (dict(joints=['a', 'b']), 'another joint set'),
                            (dict(features=['x']), 'encoding'),
                            (dict(format='other'), 'not a dula_deba_ros')):
        torch.save({**payload, **change}, tmp_path / 'bad.pt')
        with pytest.raises(CheckpointError, match=message):
            ckpt.load_checkpoint(tmp_path / 'bad.pt')
    wrong = dict(payload, config={**payload['config'], 'hidden': [5]})
    torch.save(wrong, tmp_path / 'wrong.pt')
    with pytest.raises(CheckpointError, match='do not fit'):
        ckpt.load_checkpoint(tmp_path / 'wrong.pt')
    # The smooth-relaxation prior is gone: such a checkpoint is refused by name; one saved
    # with the field set to None (the shipped models) still loads.
    torch.save(dict(payload, config={**payload['config'], 'prior_temperature': None}),
               tmp_path / 'unset.pt')
    ckpt.load_checkpoint(tmp_path / 'unset.pt')
    torch.save(dict(payload, config={**payload['config'], 'prior_temperature': 4.0}),
               tmp_path / 'prior.pt')
    with pytest.raises(CheckpointError, match='prior.pt: .*prior_temperature'):
        ckpt.load_checkpoint(tmp_path / 'prior.pt')


def posture_rad(rng, n):
    return np.deg2rad(uniform_postures(rng, n))


def finite_difference(surrogate, angles_rad, side, eps=1e-3):
    grad = np.zeros(22)
    for j in range(22):
        step = np.zeros(22)
        step[j] = eps
        plus = surrogate.evaluate(angles_rad + step, gradient=False)
        minus = surrogate.evaluate(angles_rad - step, gradient=False)
        grad[j] = (getattr(plus, side) - getattr(minus, side)) / (2 * eps)
    return grad


@pytest.mark.parametrize('kind', ['dula', 'deba'])
def test_smooth_relaxation_gradients_match_finite_differences(kind):
    surrogate = Surrogate.smooth(kind, temperature_deg=4.0)
    checked = 0
    for angles in posture_rad(np.random.default_rng(5), 6).astype(np.float64):
        result = surrogate.evaluate(angles)
        for side in ('right', 'left'):
            numeric = finite_difference(surrogate, angles, side)
            analytic = getattr(result, f'gradient_{side}')
            np.testing.assert_allclose(analytic, numeric, atol=2e-2 * max(
                1.0, np.abs(numeric).max()))
            checked += np.abs(numeric).max() > 1e-3
    assert checked > 0, 'no posture had a non-zero gradient to check'


@pytest.mark.parametrize('kind', ['dula', 'deba'])
def test_shipped_network_gradients_match_finite_differences_in_float64(kind):
    # The trained band steps are a hundredth of a degree wide: differences need float64 and
    # steps far below that width.
    module = copy.deepcopy(Surrogate.shipped(kind).module).double()
    x = torch.from_numpy(balanced_sample(kind, np.random.default_rng(12), 24).inputs).double()
    x.requires_grad_(True)
    (grad,) = torch.autograd.grad(module(x).sum(), x)
    n_joints = len(JOINT_FEATURES[kind])
    eps = 1e-6
    with torch.no_grad():
        for j in range(n_joints):
            step = torch.zeros_like(x)
            step[:, j] = eps
            numeric = (module(x + step) - module(x - step)) / (2 * eps)
            torch.testing.assert_close(grad[:, j], numeric, atol=1e-4 * max(
                1.0, float(numeric.abs().max())), rtol=1e-3)


@pytest.mark.parametrize('kind', ['dula', 'deba'])
def test_left_side_is_the_mirrored_right_side(kind):
    surrogate = Surrogate.smooth(kind, 2.0)
    angles = posture_rad(np.random.default_rng(6), 50)
    direct, mirrored = surrogate.evaluate(angles), surrogate.evaluate(mirror(angles))
    np.testing.assert_allclose(direct.left, mirrored.right, atol=1e-5)
    np.testing.assert_allclose(direct.gradient_left, mirror(mirrored.gradient_right), atol=1e-4)


def test_steering_gradient_points_to_a_lower_band_inside_a_plateau():
    surrogate = Surrogate.shipped('dula')
    angles = np.zeros(22)
    angles[[JOINT_INDEX['right_elbow_flexion'], JOINT_INDEX['left_elbow_flexion']]] = 1.4
    angles[JOINT_INDEX['right_shoulder_flexion']] = np.deg2rad(24)  # band 2, edge at 20 deg
    result = surrogate.evaluate(angles)
    assert result.gradient_right[JOINT_INDEX['right_shoulder_flexion']] > 0
    sharp = Surrogate.shipped('dula', gradient_temperature_deg=None).evaluate(angles)
    np.testing.assert_allclose(sharp.value, result.value)


def test_deba_value_adds_the_activity_score():
    surrogate = Surrogate.smooth('deba', 0.01)
    angles = posture_rad(np.random.default_rng(7), 20)
    base = surrogate.evaluate(angles, gradient=False).value
    active = surrogate.evaluate(angles, TaskParameters(activity_static=True,
                                                       activity_rapid=True), gradient=False)
    np.testing.assert_allclose(active.value, base + 2, atol=1e-5)


@pytest.mark.parametrize('kind', ['dula', 'deba'])
def test_shipped_models_agree_with_exact_scores_on_20000_fresh_postures(kind):
    module = Surrogate.shipped(kind).module
    metrics = score_test_sets(module, kind, n=20_000, seed=424242)
    accuracy, lowest = FLOOR[kind]
    assert metrics['balanced']['accuracy'] >= accuracy
    assert metrics['balanced']['lowest_diagonal'] >= lowest
    assert metrics['uniform']['accuracy'] >= UNIFORM_FLOOR


@pytest.mark.parametrize('kind', ['dula', 'deba'])
def test_shipped_models_on_the_joint_level_api(kind):
    rng = np.random.default_rng(8)
    angles_deg = uniform_postures(rng, 5_000)
    task = TaskParameters(load_kg=rng.uniform(0, 15, 5_000), shock=rng.random(5_000) < 0.2)
    result = Surrogate.shipped(kind).evaluate(np.deg2rad(angles_deg), task, gradient=False)
    if kind == 'dula':
        exact = rula(angles_deg, task)
    else:
        exact = reba(angles_deg, task)
    assert np.mean(result.rounded == exact.score) > 0.99


@pytest.mark.parametrize('kind', ['dula', 'deba'])
def test_smooth_relaxation_is_exact_away_from_band_edges(kind):
    sample = balanced_sample(kind, np.random.default_rng(9), 20_000)
    smooth = SmoothGradient(kind, temperature_deg=0.002)
    predicted = predict(smooth, sample.inputs)
    high = 7 if kind == 'dula' else 12
    assert agreement(predicted, sample.labels, 1, high)['accuracy'] > 0.998


def test_smooth_relaxation_on_whole_degree_edges_follows_the_spec():
    rng = np.random.default_rng(10)
    angles = np.round(uniform_postures(rng, 20_000))
    task = TaskParameters(load_kg=rng.integers(0, 13, 20_000).astype(float))
    for kind in ('dula', 'deba'):
        x = encode(kind, angles, task)
        exact = labels(kind, angles, task)
        predicted = predict(SmoothGradient(kind, 0.002), x)
        high = 7 if kind == 'dula' else 12
        assert agreement(predicted, exact, 1, high)['accuracy'] > 0.999


@pytest.mark.parametrize('kind', ['dula', 'deba'])
@pytest.mark.parametrize('activation', ['relu', 'silu'])
@pytest.mark.parametrize('steering', [None, 3.0])
def test_numpy_fast_path_equals_torch(kind, activation, steering):
    model = build_model(SurrogateConfig(kind=kind, hidden=(16, 8), activation=activation,
                                        band_features=True))
    with torch.no_grad():
        for p in model.parameters():
            p.add_(torch.randn_like(p) * 0.3)
    fast = Surrogate(kind, model, gradient_temperature_deg=steering)
    slow = Surrogate(kind, model, gradient_temperature_deg=steering)
    slow.network = None
    assert fast.network is not None
    angles = posture_rad(np.random.default_rng(11), 300)
    a, b = fast.evaluate(angles), slow.evaluate(angles)
    np.testing.assert_allclose(a.right, b.right, atol=1e-4)
    np.testing.assert_allclose(a.left, b.left, atol=1e-4)
    scale = max(1.0, np.abs(b.gradient).max())
    np.testing.assert_allclose(a.gradient_right, b.gradient_right, atol=1e-4 * scale)
    np.testing.assert_allclose(a.gradient_left, b.gradient_left, atol=1e-4 * scale)


@pytest.mark.parametrize('kind', ['dula', 'deba'])
def test_steering_gradient_is_the_relaxation_gradient_for_one_or_many_postures(kind):
    surrogate = Surrogate.shipped(kind, gradient_temperature_deg=3.0)
    relaxation = Surrogate.smooth(kind, temperature_deg=3.0)
    angles = posture_rad(np.random.default_rng(13), 40)
    many = surrogate.evaluate(angles)                      # 80 rows: numpy
    few = surrogate.evaluate(angles[:3])                   # 6 rows: plain floats
    reference = relaxation.evaluate(angles)
    np.testing.assert_allclose(many.gradient_right, reference.gradient_right, atol=1e-3)
    np.testing.assert_allclose(few.gradient_left, reference.gradient_left[:3], atol=1e-3)
    own = Surrogate.shipped(kind, gradient_temperature_deg=None).evaluate(angles)
    np.testing.assert_allclose(many.value, own.value)


@pytest.mark.parametrize('kind', ['dula', 'deba'])
@pytest.mark.parametrize('count', [3, 40])
def test_worse_side_gradient_is_the_both_sides_gradient_of_the_worse_side(kind, count):
    """gradient='worse' differentiates each posture on its worse side only: the same numbers."""
    surrogate = Surrogate.shipped(kind, gradient_temperature_deg=3.0)
    # Moderate postures (not all at the top score, whose gradient is 0).
    angles = 0.4 * posture_rad(np.random.default_rng(56), count)
    task = TaskParameters(load_kg=np.linspace(0, 12, count))
    both = surrogate.evaluate(angles, task)
    worse = surrogate.evaluate(angles, task, gradient='worse')
    np.testing.assert_array_equal(worse.value, both.value)
    np.testing.assert_array_equal(worse.rounded, both.rounded)
    assert worse.gradient_right is None and worse.gradient_left is None
    # Torch's kernels round the last bit by a row's place in the batch (vector body, tail).
    np.testing.assert_allclose(worse.gradient, both.gradient, rtol=1e-6, atol=1e-7)
    assert (np.abs(worse.gradient).max(axis=1) > 0).mean() > 0.5
