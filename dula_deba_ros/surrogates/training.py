"""Training of DULA/DEBA: fresh label-balanced samples every epoch, resumable checkpoints."""
from dataclasses import asdict, dataclass, replace
import logging
import pathlib
import time
from typing import Optional

import numpy as np
import torch
from tqdm import tqdm

from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS, DEFAULT_RANGE_OF_MOTION_DEG
from dula_deba_ros.ergonomics.thresholds import Thresholds
from dula_deba_ros.exceptions import ConfigError
from dula_deba_ros.surrogates.checkpoint import load_checkpoint, save_checkpoint
from dula_deba_ros.surrogates.encoding import (
    band_edges, FEATURES, joint_columns, JOINT_FEATURES, SCORE_RANGE)
from dula_deba_ros.surrogates.evaluation import predict
from dula_deba_ros.surrogates.metrics import agreement
from dula_deba_ros.surrogates.network import SurrogateConfig, SurrogateNet
from dula_deba_ros.surrogates.sampling import (
    balanced_sample, MAX_LOAD_KG, Sample, uniform_sample)

LOGGER = logging.getLogger(__name__)


@dataclass(frozen=True)
class TrainConfig:
    """How to train.

    Attributes:
        epochs: Number of epochs; each draws ``samples_per_epoch`` fresh balanced samples.
        samples_per_epoch: Fresh label-balanced training postures per epoch.
        uniform_fraction: Share of each epoch's samples drawn uniform in the ranges of motion
            instead (more wide, high-score postures than the balanced sample has).
        val_size: Fixed balanced validation postures (seeded apart from training).
        batch_size: Minibatch size.
        lr: Peak Adam learning rate; cosine decay to ``lr * 0.01`` over ``epochs``.
        weight_decay: AdamW weight decay.
        patience: Stop after this many epochs without a better validation agreement.
        max_wall_s: Stop after this much wall time (seconds, summed over resumed runs).
        seed: Seed of sampling and initialization.
        device: ``'cpu'``, ``'cuda'`` or ``'auto'`` (CUDA when present).
        threads: torch CPU threads (0: torch's default).
    """

    epochs: int = 40
    samples_per_epoch: int = 500_000
    uniform_fraction: float = 0.0
    val_size: int = 120_000
    batch_size: int = 1024
    lr: float = 2e-3
    weight_decay: float = 1e-5
    patience: int = 10
    max_wall_s: float = 7200.0
    seed: int = 0
    device: str = 'auto'
    threads: int = 0

    def __post_init__(self):
        """Validate the numbers."""
        for name in ('epochs', 'samples_per_epoch', 'val_size', 'batch_size', 'patience'):
            if int(getattr(self, name)) < 1:
                raise ConfigError(f'train config {name} must be >= 1')
        if not 0.0 <= self.uniform_fraction < 1.0:
            raise ConfigError('train config uniform_fraction must be in [0, 1)')
        if not (self.lr > 0 and self.max_wall_s > 0):
            raise ConfigError('train config lr and max_wall_s must be > 0')
        if self.device not in ('cpu', 'cuda', 'auto'):
            raise ConfigError(f'train config device must be cpu, cuda or auto, '
                              f'got {self.device!r}')


def input_normalization(kind: str) -> tuple:
    """Fixed input offset and scale (n_inputs,): joints by their range, loads by 10 kg."""
    offset, scale = [], []
    # The canonical joint each joint feature reads on the right side (the knee: the right's).
    joints = dict(zip(JOINT_FEATURES[kind], (CANONICAL_JOINTS[i] for i in joint_columns(kind))))
    for name in FEATURES[kind]:
        joint = joints.get(name)
        if joint is not None:
            low, high = DEFAULT_RANGE_OF_MOTION_DEG[joint]
            offset.append((low + high) / 2)
            scale.append((high - low) / 2)
        elif name == 'load_kg':
            offset.append(MAX_LOAD_KG / 2)
            scale.append(MAX_LOAD_KG / 2)
        elif name == 'coupling':
            offset.append(1.5)
            scale.append(1.5)
        else:
            offset.append(0.5)
            scale.append(0.5)
    return torch.tensor(offset), torch.tensor(scale)


def build_model(config: SurrogateConfig, thresholds: Thresholds = Thresholds()) -> SurrogateNet:
    """Build an untrained network for ``config``, filling in the band edges if it uses them."""
    if config.band_features and not config.edges:
        config = replace(config, edges=tuple(band_edges(config.kind, thresholds)))
    offset, scale = input_normalization(config.kind)
    return SurrogateNet(config, offset, scale)


def _device(name: str) -> torch.device:
    if name == 'auto':
        name = 'cuda' if torch.cuda.is_available() else 'cpu'
    return torch.device(name)


def train(model_config: SurrogateConfig, train_config: TrainConfig = TrainConfig(), *,
          checkpoint: Optional[pathlib.Path] = None, resume: bool = False,
          init: Optional[pathlib.Path] = None, thresholds: Thresholds = Thresholds(),
          progress: bool = True) -> tuple:
    """Train a surrogate; checkpoint the best model every epoch, resumable.

    Args:
        model_config: Architecture.
        train_config: Schedule and budget.
        checkpoint: Where the best model goes; ``<checkpoint>.last`` holds the resumable state.
        resume: Continue from ``<checkpoint>.last`` if it exists.
        init: Start from this checkpoint's weights (and its architecture) with a fresh
            optimizer and schedule: fine-tuning.
        thresholds: Thresholds of the exact labels.
        progress: Show a tqdm bar.

    Returns:
        (best model, metrics dict with the learning curve).
    """
    tc = train_config
    if tc.threads:
        torch.set_num_threads(tc.threads)
    device = _device(tc.device)
    kind = model_config.kind
    torch.manual_seed(tc.seed)
    if init is not None:
        model, thresholds, init_payload = load_checkpoint(init)
        model = model.to(device).train()
        kind = model.config.kind
    else:
        model = build_model(model_config, thresholds).to(device)
    low, high = SCORE_RANGE[kind]
    optimizer = torch.optim.AdamW(model.parameters(), lr=tc.lr, weight_decay=tc.weight_decay)
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(optimizer, tc.epochs,
                                                          eta_min=tc.lr * 0.01)
    state = {'epoch': 0, 'wall_s': 0.0, 'best_accuracy': -1.0, 'stale': 0, 'curve': [],
             'base_wall_s': 0.0}
    if init is not None:
        # Fine-tuning continues the initial model's wall time and learning curve.
        state['base_wall_s'] = float(init_payload['metrics'].get('train_wall_s', 0.0))
        state['curve'] = list(init_payload['metrics'].get('learning_curve', []))
    last = pathlib.Path(f'{checkpoint}.last') if checkpoint else None
    if resume and last is not None and last.is_file():
        resumed, _, payload = load_checkpoint(last)
        model.load_state_dict(resumed.state_dict())
        optimizer.load_state_dict(payload['training']['optimizer'])
        schedule.load_state_dict(payload['training']['schedule'])
        state = payload['training']['state']
        LOGGER.info('resumed %s at epoch %d', last, state['epoch'])
    validation = balanced_sample(kind, np.random.default_rng([tc.seed, 1]), tc.val_size,
                                 thresholds)
    best_state = {k: v.detach().clone() for k, v in model.state_dict().items()}
    bar = tqdm(total=tc.epochs, initial=state['epoch'], disable=not progress,
               desc=f'train {kind}', unit='epoch')
    while state['epoch'] < tc.epochs and state['wall_s'] < tc.max_wall_s:
        start = time.monotonic()
        rng = np.random.default_rng([tc.seed, 2, state['epoch']])
        n_uniform = int(tc.uniform_fraction * tc.samples_per_epoch)
        sample = balanced_sample(kind, rng, tc.samples_per_epoch - n_uniform, thresholds)
        if n_uniform:
            extra = uniform_sample(kind, rng, n_uniform, thresholds)
            sample = Sample(np.concatenate([sample.inputs, extra.inputs]),
                            np.concatenate([sample.labels, extra.labels]))
        x = torch.from_numpy(sample.inputs).to(device)
        y = torch.from_numpy(sample.labels.astype(np.float32)).to(device)
        model.train()
        order = torch.randperm(len(y), device=device)
        total = 0.0
        for first in range(0, len(y), tc.batch_size):
            batch = order[first:first + tc.batch_size]
            loss = torch.nn.functional.mse_loss(model(x[batch]), y[batch])
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
            total += loss.item() * len(batch)
        schedule.step()
        model.eval()
        metrics = agreement(predict(model, validation.inputs), validation.labels, low, high)
        state['epoch'] += 1
        state['wall_s'] += time.monotonic() - start
        state['curve'].append({'epoch': state['epoch'],
                               'wall_s': round(state['base_wall_s'] + state['wall_s'], 2),
                               'loss': total / len(y), 'accuracy': metrics['accuracy'],
                               'lowest_diagonal': metrics['lowest_diagonal']})
        if metrics['accuracy'] > state['best_accuracy']:
            state['best_accuracy'] = metrics['accuracy']
            state['stale'] = 0
            best_state = {k: v.detach().clone() for k, v in model.state_dict().items()}
            if checkpoint:
                save_checkpoint(checkpoint, model.cpu(), thresholds, metrics={
                    'validation': metrics,
                    'train_wall_s': state['base_wall_s'] + state['wall_s'],
                    'epoch': state['epoch'], 'learning_curve': state['curve']},
                    training={'train_config': asdict(tc)})
                model.to(device)
        else:
            state['stale'] += 1
        if last is not None:
            save_checkpoint(last, model.cpu(), thresholds, training={
                'optimizer': optimizer.state_dict(), 'schedule': schedule.state_dict(),
                'state': state})
            model.to(device)
        bar.update(1)
        bar.set_postfix(acc=f'{metrics["accuracy"]:.4f}',
                        low=f'{metrics["lowest_diagonal"]:.4f}')
        if state['stale'] >= tc.patience:
            LOGGER.info('early stop at epoch %d', state['epoch'])
            break
    bar.close()
    model.load_state_dict(best_state)
    model.cpu().eval()
    return model, {'best_accuracy': state['best_accuracy'],
                   'train_wall_s': state['base_wall_s'] + state['wall_s'],
                   'epochs': state['epoch'], 'learning_curve': state['curve']}
