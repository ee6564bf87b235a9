"""Accuracy and speed of DULA, DEBA and the smooth relaxation; prints JSON.

Accuracy: rounded and clipped outputs against the exact labels (DULA: RULA grand score, DEBA:
REBA Score C) on a held-out label-balanced test set (the paper's) and a uniform-ROM test set,
with the lowest diagonal of the row-normalized confusion matrix. Speed: postures per second for
value plus gradient (both sides) through ``Surrogate.evaluate`` at batch 1 (rounds of
``ONE_POSTURE_CALLS`` calls) and 100,000 (the best and the median of ``--repeat`` rounds; a
quarter as many, at least 3, at 100,000; every round times each model in turn), on one
thread (the BLAS and OpenMP thread counts are set to 1 before numpy is imported, and torch uses
one thread), with the process CPU time beside the wall time and the load average (the machine
is shared). Extra checkpoints (e.g. the paper's plain network trained with ``dula-deba train
--paper``) are added with ``--checkpoint NAME=PATH``; ``--speed-only`` skips the accuracy.

Usage: ``python benchmarks/surrogates.py [--test-size 200000] [--checkpoint paper-dula=out.pt]
[--speed-only]``
"""
import argparse
import json
import os
import platform
import time

# Before numpy is imported: its BLAS reads these once, when it loads.
for _variable in ('OMP_NUM_THREADS', 'OPENBLAS_NUM_THREADS', 'MKL_NUM_THREADS'):
    os.environ[_variable] = '1'

import numpy as np  # noqa: E402
import torch  # noqa: E402

from dula_deba_ros.surrogates.checkpoint import read_checkpoint  # noqa: E402
from dula_deba_ros.surrogates.evaluation import make_test_sets, score_test_sets  # noqa: E402
from dula_deba_ros.surrogates.model import Surrogate  # noqa: E402
from dula_deba_ros.surrogates.sampling import uniform_postures  # noqa: E402

SOFT_TEMPERATURES_DEG = (0.002, 0.01, 0.1, 1.0)
# Calls per timed round of one posture.
ONE_POSTURE_CALLS = 200


def speed(surrogates: dict, batch: int, rounds: int, calls: int = 1, seed: int = 0) -> dict:
    """Postures per second (and ms per call) for value and gradient of both sides.

    ``rounds`` rounds, each timing ``calls`` calls of every surrogate in turn (a single posture
    takes a fraction of a millisecond: one call is too short to time on a shared machine; and
    the machine's speed changes within seconds, so models compared are timed in the same
    seconds); per surrogate the best and the median round, per call, wall clock and process
    CPU time.

    Args:
        surrogates: Name to :class:`Surrogate`.
        batch: Postures per call.
        rounds: Timed rounds.
        calls: Calls per round.
        seed: Seed of the postures.

    Returns:
        Name to figures.
    """
    angles = np.deg2rad(uniform_postures(np.random.default_rng(seed), batch))
    if batch == 1:
        angles = angles[0]
    walls = {name: [] for name in surrogates}
    cpus = {name: [] for name in surrogates}
    for surrogate in surrogates.values():
        surrogate.evaluate(angles)
    load = os.getloadavg()[0]
    for _ in range(rounds):
        for name, surrogate in surrogates.items():
            cpu = time.process_time()
            start = time.perf_counter()
            for _ in range(calls):
                surrogate.evaluate(angles)
            walls[name].append((time.perf_counter() - start) / calls)
            cpus[name].append((time.process_time() - cpu) / calls)
    load = [load, os.getloadavg()[0]]
    out = {}
    for name in surrogates:
        best = min(walls[name])
        out[name] = {'batch': batch, 'calls_per_round': calls, 'rounds': rounds,
                     'postures_per_s': batch / best, 'ms_per_call': best * 1e3,
                     'median_ms_per_call': float(np.median(walls[name])) * 1e3,
                     'cpu_postures_per_s': batch / float(np.median(cpus[name])),
                     'median_cpu_ms_per_call': float(np.median(cpus[name])) * 1e3,
                     'load_average_1min': load}
    return out


def main() -> None:
    """Run the benchmark and print JSON."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--test-size', type=int, default=200_000)
    parser.add_argument('--seed', type=int, default=20221)
    parser.add_argument('--repeat', type=int, default=20)
    parser.add_argument('--checkpoint', action='append', default=[],
                        help='NAME=PATH of another checkpoint to score')
    parser.add_argument('--no-speed', action='store_true')
    parser.add_argument('--speed-only', action='store_true', help='skip the accuracy')
    args = parser.parse_args()
    torch.set_num_threads(1)
    models = {'dula': ('dula', Surrogate.shipped('dula'), 'models/dula.pt'),
              'deba': ('deba', Surrogate.shipped('deba'), 'models/deba.pt')}
    for item in args.checkpoint:
        name, path = item.split('=', 1)
        surrogate = Surrogate.load(path)
        models[name] = (surrogate.kind, surrogate, path)
    for kind in ('dula', 'deba'):
        for temperature in SOFT_TEMPERATURES_DEG:
            models[f'soft-{kind}@{temperature}deg'] = (
                kind, Surrogate.smooth(kind, temperature), None)
    sets = {} if args.speed_only else {
        kind: make_test_sets(kind, args.test_size, args.seed) for kind in ('dula', 'deba')}
    out = {'test_size': args.test_size, 'seed': args.seed, 'threads': 1,
           'torch': torch.__version__, 'machine': platform.machine(),
           'cpu_count': os.cpu_count(), 'models': {}}
    for name, (kind, surrogate, path) in models.items():
        entry = {'kind': kind}
        metrics = {}
        if not args.speed_only:
            metrics = score_test_sets(surrogate.module, kind, sets=sets[kind])
        for set_name, m in metrics.items():
            entry[set_name] = {'accuracy': m['accuracy'], 'lowest_diagonal':
                               m['lowest_diagonal'], 'diagonal': m['diagonal']}
        if path is not None:
            payload = read_checkpoint(path)
            entry['train_wall_s'] = payload['metrics'].get('train_wall_s')
            entry['epochs'] = payload['metrics'].get('epochs')
            entry['config'] = {k: v for k, v in payload['config'].items() if k != 'edges'}
        out['models'][name] = entry
    if not args.no_speed:
        timed = {name: surrogate for name, (_, surrogate, path) in models.items()
                 if path is not None or name.endswith('@1.0deg')}
        one = speed(timed, 1, args.repeat, calls=ONE_POSTURE_CALLS)
        many = speed(timed, 100_000, max(3, args.repeat // 4))
        for name in timed:
            out['models'][name]['speed'] = [one[name], many[name]]
    print(json.dumps(out, indent=1))


if __name__ == '__main__':
    main()
