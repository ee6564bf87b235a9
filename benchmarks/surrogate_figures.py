"""Figures of the surrogates for docs/: confusion matrices, learning curves, gradient sweeps.

Usage: ``python benchmarks/surrogate_figures.py [--out docs] [--test-size 200000]
[--curve NAME=CHECKPOINT ...]``. Writes ``{dula,deba}_confusion.png``,
``learning_curves.png`` and ``gradient_sweeps.png``.
"""
import argparse
import pathlib

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

from dula_deba_ros.ergonomics import JOINT_INDEX, rula  # noqa: E402
from dula_deba_ros.surrogates.checkpoint import read_checkpoint  # noqa: E402
from dula_deba_ros.surrogates.evaluation import score_test_sets  # noqa: E402
from dula_deba_ros.surrogates.model import Surrogate  # noqa: E402

SWEEPS = (('right_shoulder_flexion', -60, 180), ('trunk_flexion', -30, 90),
          ('neck_flexion', -60, 50), ('right_elbow_flexion', 0, 150))


def confusion_figure(kind: str, matrix: np.ndarray, accuracy: float, path: pathlib.Path):
    """Row-normalized confusion matrix of one model."""
    rows = matrix / np.maximum(matrix.sum(axis=1, keepdims=True), 1)
    labels = np.arange(1, len(rows) + 1)
    fig, ax = plt.subplots(figsize=(5.5, 4.8))
    image = ax.imshow(rows, cmap='Blues', vmin=0, vmax=1)
    for i in range(len(rows)):
        for j in range(len(rows)):
            if matrix[i, j]:
                ax.text(j, i, f'{100 * rows[i, j]:.1f}', ha='center', va='center', fontsize=6,
                        color='white' if rows[i, j] > 0.5 else 'black')
    ax.set_xticks(range(len(rows)), labels)
    ax.set_yticks(range(len(rows)), labels)
    ax.set_xlabel(f'{kind.upper()} (rounded)')
    ax.set_ylabel('RULA' if kind == 'dula' else 'REBA Score C')
    ax.set_title(f'{kind.upper()} on the balanced test set: {100 * accuracy:.2f} % agreement')
    fig.colorbar(image, ax=ax, fraction=0.046)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def curves_figure(curves: dict, path: pathlib.Path):
    """Validation agreement against training wall time."""
    fig, ax = plt.subplots(figsize=(6.5, 4))
    for name, curve in curves.items():
        ax.plot([c['wall_s'] / 60 for c in curve], [100 * c['accuracy'] for c in curve],
                label=name)
    for kind, floor in (('DULA', 99.73), ('DEBA', 99.16)):
        ax.axhline(floor, ls=':', lw=0.8, color='grey')
        ax.text(0, floor, f' paper {kind} {floor} %', fontsize=7, va='bottom')
    ax.set_ylim(80, 100)
    ax.set_xlabel('training wall time (min, one CPU thread)')
    ax.set_ylabel('validation agreement (%)')
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def sweeps_figure(path: pathlib.Path):
    """Value and gradient of each joint along sweeps, exact and every surrogate."""
    base = np.zeros(22)
    base[[JOINT_INDEX['right_elbow_flexion'], JOINT_INDEX['left_elbow_flexion']]] = 80.0
    models = {'DULA': Surrogate.shipped('dula', gradient_temperature_deg=None),
              'DULA steering (2 deg)': Surrogate.shipped('dula'),
              'soft RULA (2 deg)': Surrogate.smooth('dula', 2.0)}
    fig, axes = plt.subplots(2, len(SWEEPS), figsize=(4 * len(SWEEPS), 6), sharex='col')
    for column, (joint, low, high) in enumerate(SWEEPS):
        degrees = np.linspace(low, high, 481)
        postures = np.repeat(base[None], len(degrees), axis=0)
        postures[:, JOINT_INDEX[joint]] = degrees
        axes[0, column].step(degrees, rula(postures).right.score, where='mid', color='k',
                             label='RULA (exact)')
        for name, surrogate in models.items():
            result = surrogate.evaluate(np.deg2rad(postures))
            axes[0, column].plot(degrees, result.right, lw=1, label=name)
            # score per radian -> score per degree for reading.
            axes[1, column].plot(degrees, np.deg2rad(result.gradient_right[:, JOINT_INDEX[joint]]),
                                 lw=1, label=name)
        axes[1, column].set_xlabel(f'{joint} (deg)')
        axes[1, column].set_yscale('symlog', linthresh=0.02)
    axes[0, 0].set_ylabel('score (right side)')
    axes[1, 0].set_ylabel('d score / d joint (per deg)')
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    """Write the figures."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--out', type=pathlib.Path, default=pathlib.Path('docs'))
    parser.add_argument('--test-size', type=int, default=200_000)
    parser.add_argument('--seed', type=int, default=20221)
    parser.add_argument('--curve', action='append', default=[],
                        help='NAME=CHECKPOINT whose learning curve to add')
    args = parser.parse_args()
    torch.set_num_threads(1)
    args.out.mkdir(parents=True, exist_ok=True)
    curves = {}
    for kind in ('dula', 'deba'):
        surrogate = Surrogate.shipped(kind)
        metrics = score_test_sets(surrogate.module, kind, args.test_size, seed=args.seed)
        balanced = metrics['balanced']
        confusion_figure(kind, np.array(balanced['confusion']), balanced['accuracy'],
                         args.out / f'{kind}_confusion.png')
        payload = read_checkpoint(f'models/{kind}.pt')
        curves[f'{kind.upper()} (shipped)'] = payload['metrics'].get('learning_curve', [])
    for item in args.curve:
        name, path = item.split('=', 1)
        curves[name] = read_checkpoint(path)['metrics'].get('learning_curve', [])
    curves_figure(curves, args.out / 'learning_curves.png')
    sweeps_figure(args.out / 'gradient_sweeps.png')


if __name__ == '__main__':
    main()
