"""``dula-deba dataset``: generate labelled postures for DULA/DEBA, chunked .npz, 80/20 split."""
import argparse
import json
import pathlib

DESCRIPTION = """\
Sample postures in the ranges of motion and task parameters over their full ranges, label
them with the exact scorer (DULA: RULA grand score; DEBA: REBA Score C; right side) and write
them in chunks of .npz files (inputs float32, labels int8), split 80/20 into train/ and test/.
Chunks already on disk are kept, so an interrupted run resumes."""


def add_arguments(parser: argparse.ArgumentParser):
    """Add the ``dataset`` options to ``parser``."""
    parser.add_argument('out', type=pathlib.Path, help='output folder')
    parser.add_argument('--kind', choices=('dula', 'deba'), default='dula')
    parser.add_argument('--distribution', choices=('balanced', 'uniform'), default='balanced',
                        help='balanced: around neutral, every label the same count (paper); '
                             'uniform: uniform in the ranges of motion')
    parser.add_argument('--size', type=int, default=6_000_000, help='postures in all')
    parser.add_argument('--chunk', type=int, default=500_000, help='postures per chunk file')
    parser.add_argument('--train-fraction', type=float, default=0.8)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--no-progress', action='store_true')


def run(args: argparse.Namespace) -> int:
    """Run ``dula-deba dataset``; return the exit status."""
    import numpy as np
    from tqdm import tqdm

    from dula_deba_ros.exceptions import ConfigError
    from dula_deba_ros.surrogates.encoding import FEATURES
    from dula_deba_ros.surrogates.sampling import balanced_sample, uniform_sample

    if args.size < 1 or args.chunk < 1 or not 0 < args.train_fraction < 1:
        raise ConfigError('--size and --chunk must be >= 1, --train-fraction in (0, 1)')
    out = args.out
    (out / 'train').mkdir(parents=True, exist_ok=True)
    (out / 'test').mkdir(parents=True, exist_ok=True)
    manifest = {'kind': args.kind, 'distribution': args.distribution, 'size': args.size,
                'chunk': args.chunk, 'train_fraction': args.train_fraction, 'seed': args.seed,
                'features': list(FEATURES[args.kind]), 'label': (
                    'RULA grand score, right side' if args.kind == 'dula'
                    else 'REBA Score C, right side')}
    manifest_path = out / 'manifest.json'
    if manifest_path.is_file() and json.loads(manifest_path.read_text()) != manifest:
        raise ConfigError(f'{manifest_path}: folder holds a dataset made with other options')
    manifest_path.write_text(json.dumps(manifest, indent=1))
    n_chunks = -(-args.size // args.chunk)
    counts = np.zeros(13, dtype=int)
    for index in tqdm(range(n_chunks), desc=f'{args.kind} {args.distribution}', unit='chunk',
                      disable=args.no_progress):
        name = f'{index:05d}.npz'
        if (out / 'train' / name).is_file() and (out / 'test' / name).is_file():
            continue
        rng = np.random.default_rng([args.seed, index])
        size = min(args.chunk, args.size - index * args.chunk)
        sample = (balanced_sample if args.distribution == 'balanced' else uniform_sample)(
            args.kind, rng, size)
        n_train = int(round(args.train_fraction * len(sample.labels)))
        for split, part in (('train', slice(0, n_train)), ('test', slice(n_train, None))):
            tmp = out / split / f'{name}.tmp.npz'
            np.savez(tmp, inputs=sample.inputs[part], labels=sample.labels[part])
            tmp.replace(out / split / name)
        counts += np.bincount(sample.labels, minlength=13)
    print(json.dumps({'out': str(out), 'chunks': n_chunks,
                      'labels_written_now': {str(k): int(v) for k, v in enumerate(counts) if v}}))
    return 0
