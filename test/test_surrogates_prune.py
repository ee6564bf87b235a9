"""Pruning the dead ReLU units of a surrogate: the same function with fewer units."""
import json

import numpy as np
import pytest
import torch

from dula_deba_ros import cli
from dula_deba_ros.ergonomics.thresholds import Thresholds
from dula_deba_ros.exceptions import ConfigError
from dula_deba_ros.surrogates.checkpoint import load_checkpoint, save_checkpoint
from dula_deba_ros.surrogates.evaluation import predict
from dula_deba_ros.surrogates.network import SurrogateConfig
from dula_deba_ros.surrogates.prune import domain_inputs, prune_dead_units
from dula_deba_ros.surrogates.training import build_model


def model_with_dead_units(kind='dula', activation='relu'):
    torch.manual_seed(3)
    model = build_model(SurrogateConfig(kind=kind, hidden=(12, 10, 6), activation=activation,
                                        band_features=True)).eval()
    with torch.no_grad():
        # Units 2 and 5 of the first hidden layer and unit 0 of the second: never positive.
        for layer, unit in ((0, 2), (0, 5), (2, 0)):
            model.mlp[layer].weight[unit] = 0.0
            model.mlp[layer].bias[unit] = -1.0
    return model


@pytest.mark.parametrize('kind', ['dula', 'deba'])
def test_pruning_removes_the_dead_units_and_keeps_the_function(kind):
    model = model_with_dead_units(kind)
    pruned, removed = prune_dead_units(model, domain_inputs(kind, np.random.default_rng(0),
                                                            3_000))
    assert removed[:2] == [2, 1]
    assert pruned.config.hidden == tuple(w - r for w, r in zip((12, 10, 6), removed))
    rows = domain_inputs(kind, np.random.default_rng(1), 2_000)
    np.testing.assert_allclose(predict(pruned, rows), predict(model, rows), atol=1e-5)
    # A live unit removed would change the function: the test can tell.
    live = model_with_dead_units(kind)
    with torch.no_grad():
        live.mlp[0].bias[2] = 5.0
    assert prune_dead_units(live, rows)[1][0] == 1


def test_pruning_needs_relu_units():
    with pytest.raises(ConfigError, match='ReLU'):
        prune_dead_units(model_with_dead_units(activation='silu'), np.zeros((1, 23), np.float32))


def test_prune_command_rewrites_the_checkpoint_with_its_test_scores(tmp_path, capsys):
    path, out = tmp_path / 'm.pt', tmp_path / 'pruned.pt'
    save_checkpoint(path, model_with_dead_units('deba'), Thresholds(),
                    metrics={'epochs': 3}, training={'train_config': {'seed': 0}})
    assert cli.main(['prune', str(path), '--out', str(out), '--samples', '2000',
                     '--test-size', '1200']) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary['removed'][:2] == [2, 1]
    assert summary['accuracy_after'] == summary['accuracy_before']
    model, _, payload = load_checkpoint(out)
    assert list(model.config.hidden) == summary['hidden_after']
    assert payload['metrics']['epochs'] == 3
    assert payload['metrics']['pruned']['removed'] == summary['removed']
    assert payload['metrics']['test']['balanced']['n'] == 1200
    assert cli.main(['prune', str(tmp_path / 'missing.pt')]) == 2
