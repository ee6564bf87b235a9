"""Remove the hidden units of a trained ReLU surrogate that no input of its domain activates.

Training with weight decay leaves some ReLU units whose pre-activation is never positive: they
output 0 for every posture and task, and the next layer reads nothing from them. Removing them
(their row of weights and bias, and their column of the next layer's weights) gives the same
function with fewer multiplications. Which units are dead is found on a sample of the whole
input domain: uniform in the ranges of motion, the label-balanced training distribution, and
uniform over the surrogates' input box (every joint within +-``INPUT_LIMIT_DEG``), each with
random task parameters. A unit that any of these inputs activates is kept. It is the sample's
verdict, not a proof (interval bounds over the box are too loose after the first layer): the
``prune`` command scores the pruned model on the test sets again.
"""
from dataclasses import replace

import numpy as np
import torch
from torch import nn

from dula_deba_ros.ergonomics.joints import NUM_JOINTS
from dula_deba_ros.ergonomics.thresholds import Thresholds
from dula_deba_ros.exceptions import ConfigError
from dula_deba_ros.surrogates.encoding import encode, INPUT_LIMIT_DEG
from dula_deba_ros.surrogates.network import SurrogateNet
from dula_deba_ros.surrogates.sampling import balanced_sample, random_tasks, uniform_postures

DEFAULT_SAMPLES = 400_000


def domain_inputs(kind: str, rng: np.random.Generator, n: int = DEFAULT_SAMPLES,
                  thresholds: Thresholds = Thresholds()) -> np.ndarray:
    """Encoded inputs over the whole domain: ``n`` each of uniform-ROM, balanced and box rows."""
    box = rng.uniform(-INPUT_LIMIT_DEG, INPUT_LIMIT_DEG, (n, NUM_JOINTS))
    # Only the balanced rows need their labels (to balance them); the others are encoded.
    uniform = encode(kind, uniform_postures(rng, n), random_tasks(rng, n))
    balanced = balanced_sample(kind, rng, n, thresholds).inputs
    return np.concatenate([uniform, balanced, encode(kind, box, random_tasks(rng, n))])


def active_units(model: SurrogateNet, inputs: np.ndarray, block: int = 65_536) -> list:
    """Per hidden layer, whether each unit's pre-activation is positive for some input row."""
    linear = [layer for layer in model.mlp if isinstance(layer, nn.Linear)]
    active = [torch.zeros(layer.out_features, dtype=torch.bool) for layer in linear[:-1]]
    with torch.no_grad():
        for start in range(0, len(inputs), block):
            h = model.features(torch.from_numpy(inputs[start:start + block]))
            for i, layer in enumerate(linear[:-1]):
                h = layer(h)
                active[i] |= (h > 0).any(0)
                h = torch.relu(h)
    return [a.numpy() for a in active]


def prune_dead_units(model: SurrogateNet, inputs: np.ndarray) -> tuple:
    """A copy of ``model`` without the hidden units that no row of ``inputs`` activates.

    Args:
        model: A trained ReLU surrogate.
        inputs: Encoded rows, float32 (:func:`domain_inputs`).

    Returns:
        ``(pruned model in eval mode, units removed per hidden layer)``; a layer keeps at least
        one unit.

    Raises:
        ConfigError: The model's activation is not ReLU (other units are never exactly 0).
    """
    if model.config.activation != 'relu':
        raise ConfigError(f'only ReLU units are ever exactly 0; this model uses '
                          f'{model.config.activation}')
    keep = [np.flatnonzero(a) for a in active_units(model, np.asarray(inputs, np.float32))]
    keep = [k if len(k) else np.array([0]) for k in keep]
    config = replace(model.config, hidden=tuple(len(k) for k in keep))
    pruned = SurrogateNet(config, model.offset, model.scale)
    state = model.state_dict()
    linear = [i for i, layer in enumerate(model.mlp) if isinstance(layer, nn.Linear)]
    rows = keep + [np.array([0])]
    columns = [None] + keep
    for i, rows_i, columns_i in zip(linear, rows, columns):
        weight, bias = state[f'mlp.{i}.weight'][rows_i], state[f'mlp.{i}.bias'][rows_i]
        if columns_i is not None:
            weight = weight[:, columns_i]
        state[f'mlp.{i}.weight'], state[f'mlp.{i}.bias'] = weight, bias
    pruned.load_state_dict(state)
    removed = [width - len(k) for width, k in zip(model.config.hidden, keep)]
    return pruned.eval(), removed
