"""Throughput of exact RULA and REBA scoring, printed as JSON.

Postures per second of :func:`rula` and :func:`reba` (both sides and the worse one) at several
batch sizes, on postures drawn uniformly in the default ranges of motion (seeded), against a
plain Python loop that scores one posture at a time (batch shape ``()``). The loop is timed on
a subset and extrapolated per posture; the JSON says so. One thread: the BLAS and OpenMP
thread counts are set to 1 before numpy is imported, and the process is pinned to one core.

Usage: ``python benchmarks/scoring.py [--sizes 1,1000,1000000] [--repeat 5]``
"""
import argparse
import ctypes
import json
import os
import pathlib
import platform
import sys
import time

# Before numpy is imported: its BLAS reads these once, when it loads.
for _variable in ('OMP_NUM_THREADS', 'OPENBLAS_NUM_THREADS', 'MKL_NUM_THREADS',
                  'NUMEXPR_NUM_THREADS', 'VECLIB_MAXIMUM_THREADS'):
    os.environ[_variable] = '1'
# Run from a checkout without an install.
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from dula_deba_ros.ergonomics import RangeOfMotion, reba, rula  # noqa: E402

GOAL_POSTURES_PER_S = 5_000_000
SCORERS = {'rula': rula, 'reba': reba}


def random_postures(count: int, seed: int) -> np.ndarray:
    """Postures uniform in the default ranges of motion, shape (count, 22), degrees."""
    rom = RangeOfMotion.default()
    return np.random.default_rng(seed).uniform(rom.lower_deg, rom.upper_deg, (count, 22))


def best_seconds(function, argument, repeat: int) -> float:
    """Return the fastest of ``repeat`` timed calls of ``function(argument)``, seconds."""
    best = float('inf')
    for _ in range(repeat):
        start = time.perf_counter()
        function(argument)
        best = min(best, time.perf_counter() - start)
    return best


def loop_seconds_per_posture(function, postures: np.ndarray) -> float:
    """Return the seconds per posture of a Python loop scoring one posture (shape (22,))."""
    start = time.perf_counter()
    for posture in postures:
        function(posture)
    return (time.perf_counter() - start) / len(postures)


def _openblas_threads():
    """Return OpenBLAS's own thread count, or None if no OpenBLAS is loaded or it cannot say."""
    try:
        maps = pathlib.Path('/proc/self/maps').read_text()
    except OSError:
        return None
    paths = sorted({line.split()[-1] for line in maps.splitlines()
                    if 'openblas' in line.lower() and line.split()[-1].startswith('/')})
    for path in paths:
        library = ctypes.CDLL(path)
        for symbol in ('scipy_openblas_get_num_threads64_', 'openblas_get_num_threads64_',
                       'openblas_get_num_threads'):
            if hasattr(library, symbol):
                return {'library': path, 'threads': int(getattr(library, symbol)())}
    return None


def thread_info() -> dict:
    """Return what sets and shows the thread count: variables, BLAS, OS threads, CPU set."""
    info = {name: os.environ.get(name) for name in ('OMP_NUM_THREADS', 'OPENBLAS_NUM_THREADS',
                                                    'MKL_NUM_THREADS')}
    try:
        import threadpoolctl
    except ImportError:
        info['threadpoolctl'] = 'not installed'
    else:
        info['threadpoolctl'] = threadpoolctl.threadpool_info()
    blas = np.show_config(mode='dicts').get('Build Dependencies', {}).get('blas', {})
    info['numpy_blas'] = {key: blas.get(key) for key in ('name', 'version')}
    info['openblas'] = _openblas_threads()
    if os.path.isdir('/proc/self/task'):
        info['os_threads_in_process'] = len(os.listdir('/proc/self/task'))
    if hasattr(os, 'sched_getaffinity'):
        info['cpus_allowed'] = sorted(os.sched_getaffinity(0))
    return info


def run(sizes, repeat: int, loop_postures: int, seed: int, pin: bool) -> dict:
    """Measure and return the figures (see the module docstring)."""
    if pin and hasattr(os, 'sched_setaffinity'):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    postures = random_postures(max(max(sizes), loop_postures), seed)
    loop = {}
    for name, function in SCORERS.items():
        function(postures[0])  # warm-up
        per_posture_s = loop_seconds_per_posture(function, postures[:loop_postures])
        loop[name] = {'seconds_per_posture': per_posture_s,
                      'postures_per_s': 1.0 / per_posture_s}
    batches = []
    for size in sizes:
        batch = postures[:size]
        entry = {'batch_size': size}
        for name, function in SCORERS.items():
            function(batch[:1])  # warm-up
            seconds = best_seconds(function, batch, repeat)
            rate = size / seconds
            entry[name] = {'seconds': seconds, 'postures_per_s': rate,
                           'speedup_vs_loop': rate / loop[name]['postures_per_s']}
        batches.append(entry)
    largest = batches[-1]
    return {
        'benchmark': 'exact RULA and REBA scoring, both sides and the worse side',
        'postures': 'uniform in the default ranges of motion, degrees, seed '
                    f'{seed}; the first batch_size of one draw',
        'timing': f'best of {repeat} calls per batch size, time.perf_counter, one thread',
        'loop': {**loop, 'method': f'Python loop, one posture (shape (22,)) per call, timed on '
                                   f'{loop_postures} postures and extrapolated per posture'},
        'batches': batches,
        'goal': {'postures_per_s': GOAL_POSTURES_PER_S, 'batch_size': largest['batch_size'],
                 'met': {name: largest[name]['postures_per_s'] >= GOAL_POSTURES_PER_S
                         for name in SCORERS}},
        'numpy': np.__version__,
        'python': platform.python_version(),
        'machine': platform.machine(),
        'processor': platform.processor() or None,
        'threads': thread_info(),
    }


def _sizes(text: str):
    try:
        sizes = [int(part) for part in text.split(',') if part.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f'not a comma-separated list of integers: {text!r}')
    if not sizes or min(sizes) < 1:
        raise argparse.ArgumentTypeError(f'batch sizes must be >= 1, got {text!r}')
    return sorted(sizes)


def main(argv=None) -> int:
    """Parse the options, run the benchmark and print its JSON on stdout."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--sizes', type=_sizes, default=[1, 1_000, 1_000_000],
                        help='comma-separated batch sizes (default: 1,1000,1000000)')
    parser.add_argument('--repeat', type=int, default=5,
                        help='timed calls per batch size; the best counts (default: 5)')
    parser.add_argument('--loop-postures', type=int, default=2_000,
                        help='postures the per-posture loop is timed on (default: 2000)')
    parser.add_argument('--seed', type=int, default=0, help='random seed (default: 0)')
    parser.add_argument('--no-pin', action='store_true',
                        help='do not pin the process to one CPU core')
    args = parser.parse_args(argv)
    if args.repeat < 1 or args.loop_postures < 1:
        parser.error('--repeat and --loop-postures must be >= 1')
    figures = run(args.sizes, args.repeat, args.loop_postures, args.seed, not args.no_pin)
    print(json.dumps(figures, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
