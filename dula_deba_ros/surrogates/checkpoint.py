"""Checkpoints that rebuild a surrogate: config, weights, encoding, thresholds, metrics.

Saved with ``torch.save`` as plain dicts, lists, numbers and tensors, and loaded with
``torch.load(weights_only=True)``, so a checkpoint cannot run code.
"""
import os
import pathlib

import torch

from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS
from dula_deba_ros.ergonomics.thresholds import Thresholds
from dula_deba_ros.exceptions import CheckpointError
from dula_deba_ros.surrogates.encoding import FEATURES
from dula_deba_ros.surrogates.network import SurrogateConfig, SurrogateNet

FORMAT = 'dula_deba_ros.surrogate'
FORMAT_VERSION = 1


def save_checkpoint(path, model: SurrogateNet, thresholds: Thresholds, *, metrics=None,
                    training=None) -> None:
    """Write ``model`` and what rebuilds it to ``path`` (atomically: temp file, rename).

    Args:
        path: Destination file.
        model: The network.
        thresholds: The thresholds its labels were made with.
        metrics: JSON-like training and test metrics.
        training: JSON-like training state (config, learning curve, optimizer state).
    """
    path = pathlib.Path(path)
    payload = {
        'format': FORMAT,
        'format_version': FORMAT_VERSION,
        'config': model.config.as_dict(),
        'features': list(FEATURES[model.config.kind]),
        'joints': list(CANONICAL_JOINTS),
        'thresholds': thresholds.as_dict(),
        'state_dict': {k: v.detach().cpu() for k, v in model.state_dict().items()},
        'metrics': metrics or {},
        'training': training or {},
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + '.tmp')
    torch.save(payload, tmp)
    os.replace(tmp, path)


def read_checkpoint(path) -> dict:
    """Read and check a checkpoint's payload.

    Raises:
        CheckpointError: The file is missing or corrupt, or has another format, format
            version, joint set or feature encoding.
    """
    path = pathlib.Path(path)
    if not path.is_file():
        raise CheckpointError(f'{path}: checkpoint not found')
    try:
        payload = torch.load(path, map_location='cpu', weights_only=True)
    except Exception as error:  # torch raises many types for a bad file
        raise CheckpointError(f'{path}: not a readable checkpoint ({error})') from None
    if not isinstance(payload, dict) or payload.get('format') != FORMAT:
        raise CheckpointError(f'{path}: not a dula_deba_ros surrogate checkpoint')
    if payload.get('format_version') != FORMAT_VERSION:
        raise CheckpointError(f'{path}: format version {payload.get("format_version")}, '
                              f'this package reads version {FORMAT_VERSION}')
    if payload.get('joints') != list(CANONICAL_JOINTS):
        raise CheckpointError(f'{path}: made for another joint set: {payload.get("joints")}')
    kind = payload.get('config', {}).get('kind')
    if kind not in FEATURES or payload.get('features') != list(FEATURES[kind]):
        raise CheckpointError(f'{path}: input encoding {payload.get("features")} does not '
                              f"match this package's {kind} encoding")
    return payload


def load_checkpoint(path) -> tuple:
    """Rebuild a surrogate from a checkpoint.

    Returns:
        (model in eval mode, thresholds, payload).

    Raises:
        CheckpointError: See :func:`read_checkpoint`; also weights that do not fit the config,
            or a network with a smooth-relaxation prior (``prior_temperature``, no longer
            supported).
    """
    payload = read_checkpoint(path)
    config = dict(payload['config'])
    if config.pop('prior_temperature', None) is not None:
        raise CheckpointError(f'{path}: a network with a smooth-relaxation prior '
                              '(prior_temperature) is no longer supported')
    config['hidden'] = tuple(config['hidden'])
    config['edges'] = tuple(tuple(e) for e in config.get('edges', ()))
    thresholds = Thresholds(**payload['thresholds'])
    try:
        model = SurrogateNet(SurrogateConfig(**config))
        model.load_state_dict(payload['state_dict'])
    except (TypeError, RuntimeError, ValueError) as error:
        raise CheckpointError(f'{path}: weights do not fit the config ({error})') from None
    model.eval()
    return model, thresholds, payload
