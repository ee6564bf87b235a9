"""``dula-deba train``: train a DULA or DEBA network on fresh label-balanced samples, resumably."""
import argparse
import json
import pathlib

DESCRIPTION = """\
Train a surrogate on fresh label-balanced samples every epoch (labels are exact RULA/REBA
scores, cheap to make), keep the best model on a fixed validation set in OUT, and the
resumable state in OUT.last. At the end the best model is scored on held-out balanced and
uniform-ROM test sets and the figures are stored in the checkpoint."""


def add_arguments(parser: argparse.ArgumentParser):
    """Add the ``train`` options to ``parser``."""
    parser.add_argument('out', type=pathlib.Path, help='checkpoint to write, e.g. dula.pt')
    parser.add_argument('--kind', choices=('dula', 'deba'), default='dula')
    parser.add_argument('--resume', action='store_true', help='continue from OUT.last')
    parser.add_argument('--init', type=pathlib.Path,
                        help='fine-tune: start from this checkpoint (its architecture wins)')
    parser.add_argument('--paper', action='store_true',
                        help="the paper's plain network: no band-edge features")
    parser.add_argument('--hidden', type=lambda s: tuple(int(h) for h in s.split(',')),
                        default=None, help="hidden widths, e.g. 124,124,124,7 (the paper's)")
    parser.add_argument('--activation', default='relu')
    parser.add_argument('--band-temperature', type=float, default=1.0,
                        help='initial softness of the band-edge features, deg')
    parser.add_argument('--epochs', type=int, default=60)
    parser.add_argument('--samples-per-epoch', type=int, default=500_000)
    parser.add_argument('--uniform-fraction', type=float, default=0.0,
                        help='share of each epoch drawn uniform in the ranges of motion')
    parser.add_argument('--batch-size', type=int, default=1024)
    parser.add_argument('--lr', type=float, default=2e-3)
    parser.add_argument('--patience', type=int, default=12)
    parser.add_argument('--minutes', type=float, default=120.0, help='wall-time budget')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--device', choices=('auto', 'cpu', 'cuda'), default='auto')
    parser.add_argument('--threads', type=int, default=0, help='torch CPU threads (0: all)')
    parser.add_argument('--test-size', type=int, default=200_000,
                        help='postures in each held-out test set')
    parser.add_argument('--no-progress', action='store_true')


def run(args: argparse.Namespace) -> int:
    """Run ``dula-deba train``; return the exit status."""
    from dataclasses import asdict

    from dula_deba_ros.ergonomics.thresholds import Thresholds
    from dula_deba_ros.surrogates.checkpoint import save_checkpoint
    from dula_deba_ros.surrogates.evaluation import score_test_sets
    from dula_deba_ros.surrogates.network import SurrogateConfig
    from dula_deba_ros.surrogates.training import train, TrainConfig

    thresholds = Thresholds()
    model_config = SurrogateConfig(kind=args.kind, hidden=args.hidden,
                                   activation=args.activation, band_features=not args.paper,
                                   band_temperature=args.band_temperature)
    train_config = TrainConfig(
        epochs=args.epochs, samples_per_epoch=args.samples_per_epoch,
        uniform_fraction=args.uniform_fraction,
        batch_size=args.batch_size, lr=args.lr, patience=args.patience,
        max_wall_s=args.minutes * 60.0, seed=args.seed, device=args.device,
        threads=args.threads)
    model, metrics = train(model_config, train_config, checkpoint=args.out, resume=args.resume,
                           init=args.init, thresholds=thresholds,
                           progress=not args.no_progress)
    metrics['test'] = score_test_sets(model, args.kind, args.test_size,
                                      seed=args.seed + 1000, thresholds=thresholds)
    save_checkpoint(args.out, model, thresholds, metrics=metrics,
                    training={'train_config': asdict(train_config)})
    print(json.dumps({
        'out': str(args.out), 'train_wall_s': round(metrics['train_wall_s'], 1),
        'epochs': metrics['epochs'],
        'accuracy': {name: m['accuracy'] for name, m in metrics['test'].items()},
        'lowest_diagonal': {name: m['lowest_diagonal'] for name, m in metrics['test'].items()},
    }))
    return 0
