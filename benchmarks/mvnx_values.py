"""What the SWAR decimal parser buys ``dula-deba report`` on an MVNX file, as JSON.

The report (one process, HTML off) on the 100-times MVNX file, in this process, with the
scanner's values parsed three ways, alternated ``--rounds`` times: the SWAR parser
(``inputs/mvnx/decimals.py``), ``np.fromstring(text, sep=' ')`` and
``np.array(text.split(), dtype=float)``. Per way: CPU microseconds per frame
(``time.process_time``, which a shared machine's load moves less than wall time) and the
streaming rate the report measures; medians, and the 1-minute load after each run.

Usage: ``python benchmarks/mvnx_values.py [--rounds 3] [--keep DIR]``
"""
import argparse
import json
import os
import pathlib
import sys
import tempfile
import time
import warnings

REPO_ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO_ROOT))
sys.path.insert(0, str(REPO_ROOT / 'test'))  # synthetic_recordings

import numpy as np  # noqa: E402

KICKING = REPO_ROOT.parent / 'shared' / 'data' / 'xsens' / 'kicking-003.mvnx'


def fromstring(text: bytes):
    """``np.fromstring``; None (the scanner hands over) where it stops before the end."""
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        try:
            return np.fromstring(text, sep=' ')
        except (DeprecationWarning, ValueError):
            return None


def split_array(text: bytes):
    """``float`` of each token, via numpy."""
    return np.array(text.split(), dtype=float)


def main() -> int:
    """Run the alternation and print JSON on stdout."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--rounds', type=int, default=3, help='alternations (default 3)')
    parser.add_argument('--keep', metavar='DIR', help='write the files here')
    args = parser.parse_args()
    from dula_deba_ros.inputs.mvnx import scan
    from dula_deba_ros.report.build import build_report, ReportOptions
    from synthetic_recordings import repeat_mvnx
    from dula_deba_ros.surrogates.model import Surrogate
    from dula_deba_ros.threads import limited_threads
    folder = pathlib.Path(args.keep or tempfile.mkdtemp(prefix='dula_deba_values_'))
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / 'kicking_x100.mvnx'
    if not path.exists():
        repeat_mvnx(KICKING, path, 100)
    ways = {'swar': scan.parse_micro_decimals, 'fromstring': fromstring,
            'split_array': split_array}
    surrogates = {kind: Surrogate.shipped(kind) for kind in ('dula', 'deba')}
    runs = {way: {'cpu_us_per_frame': [], 'streaming_frames_per_s': []} for way in ways}
    load = [round(os.getloadavg()[0], 2)]
    try:
        with limited_threads(1):
            for _ in range(args.rounds):
                for way, parse in ways.items():
                    scan.parse_micro_decimals = parse
                    started = time.process_time()
                    result = build_report(path, folder / f'report_{way}',
                                          options=ReportOptions(html=False),
                                          surrogates=surrogates)
                    cpu_s = time.process_time() - started
                    runs[way]['cpu_us_per_frame'].append(round(cpu_s / result.frames * 1e6, 2))
                    runs[way]['streaming_frames_per_s'].append(
                        round(result.frames / result.streaming_s))
                    load.append(round(os.getloadavg()[0], 2))
    finally:
        scan.parse_micro_decimals = ways['swar']
    print(json.dumps({
        'frames': result.frames, 'rounds': args.rounds, 'load_average_1min': load,
        'runs': runs,
        'medians': {way: {key: float(np.median(values)) for key, values in figures.items()}
                    for way, figures in runs.items()}}, indent=1))
    return 0


if __name__ == '__main__':
    sys.exit(main())
