"""Throughput and peak memory of ``dula-deba report`` on long recordings, printed as JSON.

Long recordings are the Xsens kicking recording repeated (``test/synthetic_recordings.py``:
1x, 10x and 100x its 540 frames, written to a temporary folder), each run through the command
in a fresh process (all four methods: RULA, REBA, DULA, DEBA, both sides; HTML report
included). Per run: the command's wall time (interpreter start and imports included), the
time it streamed the frames (parsing, scoring, ``frames.csv``, summaries; the command prints
it), frames per second of both, and the process's peak resident size (``wait4`` rusage). The
longest also runs as a bag (``dula-deba convert``) and as a CSV file. The 30,000 frames/s
goal (issue 12) is held against ``goal.frames_per_s``: the median streaming rate of
``--repeats`` runs of ``dula-deba report`` on the longest MVNX recording, parsing included
(each streams for about a second, so one run moves with a passing hiccup of a shared machine;
the command's end-to-end rate, interpreter start, imports and HTML included, stands beside
it). In this process, two stages are timed apart: the MVNX readers alone (byte scanner, XML
reader; canonical angles included), and the report pipeline fed from memory (no parsing), per
stage.
``benchmarks/mechanisms.py`` says what each speed mechanism buys.

Usage: ``python benchmarks/report.py [--sizes 1,10,100] [--threads 1] [--keep DIR]
[--repeats 3]``
"""
import argparse
import csv
import json
import os
import pathlib
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import time

REPO_ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO_ROOT))
sys.path.insert(0, str(REPO_ROOT / 'test'))  # synthetic_recordings: the x100 file

import numpy as np  # noqa: E402
from synthetic_recordings import repeat_mvnx  # noqa: E402

from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS  # noqa: E402

KICKING = REPO_ROOT.parent / 'shared' / 'data' / 'xsens' / 'kicking-003.mvnx'
GOAL_FRAMES_PER_S = 30_000
_REPORTED = re.compile(r'(\d+) frames in ([\d.]+) s: streamed in ([\d.]+) s')


def run_measured(args, env) -> dict:
    """Run ``dula-deba ARGS`` in a fresh process: wall and report time, peak resident size."""
    started = time.perf_counter()
    with tempfile.TemporaryFile('w+') as out, tempfile.TemporaryFile('w+') as err:
        process = subprocess.Popen([sys.executable, '-m', 'dula_deba_ros.cli', *args],
                                   env=env, stdout=out, stderr=err, text=True)
        _, status, usage = os.wait4(process.pid, 0)
        process.returncode = os.waitstatus_to_exitcode(status)
        wall_s = time.perf_counter() - started
        err.seek(0)
        text = err.read()
    if process.returncode != 0:
        raise RuntimeError(f'dula-deba {" ".join(args)} failed: {text}')
    measured = {'command_wall_s': round(wall_s, 3),
                'peak_rss_mb': round(usage.ru_maxrss / 1024, 1)}
    found = _REPORTED.search(text)
    if found:  # dula-deba report prints 'N frames in S s'
        frames, report_s, streaming_s = (int(found.group(1)), float(found.group(2)),
                                         float(found.group(3)))
        measured.update(frames=frames, report_s=report_s, streaming_s=streaming_s,
                        command_frames_per_s=round(frames / wall_s),
                        streaming_frames_per_s=round(frames / streaming_s))
    return measured


def parse_rate(path, parser: str = 'scan') -> float:
    """Frames per second of the MVNX reader alone (canonical angles included)."""
    from dula_deba_ros.inputs.mvnx.reader import iter_mvnx_frames
    started, frames = time.perf_counter(), 0
    for chunk in iter_mvnx_frames(path, 4096, parser=parser):
        frames += len(chunk.time_s)
    return frames / (time.perf_counter() - started)


def pipeline_rate(path, threads: int, out_dir) -> dict:
    """Frames per second of the report pipeline fed from memory (no parsing), per stage."""
    from dula_deba_ros.inputs.mvnx.reader import read_mvnx
    from dula_deba_ros.report.build import report_chunks, ReportOptions
    from dula_deba_ros.inputs.sources import RecordingChunk
    from dula_deba_ros.threads import limited_threads
    recording = read_mvnx(path)
    chunks = [RecordingChunk(s, recording.time_s[s:s + 4096], recording.angles_deg[s:s + 4096])
              for s in range(0, len(recording.time_s), 4096)]
    with limited_threads(threads):
        result = report_chunks(iter(chunks), out_dir, name=str(path), kind='mvnx',
                               options=ReportOptions())
    frames = result.frames
    return {'frames': frames, 'streaming_s': round(result.streaming_s, 3),
            'frames_per_s': round(frames / result.streaming_s),
            'html_s': round(result.stage_s['html'], 3),
            'stage_frames_per_s': {stage: round(frames / seconds)
                                   for stage, seconds in result.stage_s.items()
                                   if stage not in ('read', 'html')}}


def write_csv(path, mvnx):
    """The recording as a posture CSV file with a time_s column."""
    from dula_deba_ros.inputs.mvnx.reader import iter_mvnx_frames
    with open(path, 'w', newline='') as stream:
        writer = csv.writer(stream)
        writer.writerow(['time_s', *CANONICAL_JOINTS])
        for chunk in iter_mvnx_frames(mvnx, 4096):
            writer.writerows(np.column_stack([chunk.time_s, chunk.angles_deg]).round(5)
                             .tolist())


def main() -> int:
    """Run the benchmark and print JSON on stdout."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--sizes', default='1,10,100',
                        help='repeats of the recording (default: 1,10,100)')
    parser.add_argument('--threads', type=int, default=1, help='torch threads (default 1)')
    parser.add_argument('--keep', metavar='DIR', help='write the long recordings here')
    parser.add_argument('--repeats', type=int, default=3,
                        help='runs of the longest MVNX report; the goal is held against their '
                             'median (default 3)')
    args = parser.parse_args()
    sizes = [int(s) for s in args.sizes.split(',')]
    folder = pathlib.Path(args.keep or tempfile.mkdtemp(prefix='dula_deba_report_bench_'))
    folder.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        p for p in (str(REPO_ROOT), os.environ.get('PYTHONPATH')) if p))
    runs = {}
    for size in sizes:
        path = folder / f'kicking_x{size}.mvnx'
        repeat_mvnx(KICKING, path, size)
        runs[f'mvnx_x{size}'] = run_measured(
            ['report', str(path), '-o', str(folder / f'report_x{size}'), '--no-progress',
             '--threads', str(args.threads)], env)
        runs[f'mvnx_x{size}']['file_mb'] = round(path.stat().st_size / 2**20, 1)
    longest = folder / f'kicking_x{max(sizes)}.mvnx'
    # One run streams for about a second: a passing hiccup of a shared machine moves it.
    command = runs[f'mvnx_x{max(sizes)}']
    rates = [command['streaming_frames_per_s']] + [
        run_measured(['report', str(longest), '-o', str(folder / f'report_x{max(sizes)}'),
                      '--no-progress', '--threads', str(args.threads)],
                     env)['streaming_frames_per_s'] for _ in range(max(args.repeats, 1) - 1)]
    command['streaming_frames_per_s_of_repeats'] = rates
    middle = folder / f'kicking_x{max(sizes)}.mvnx'
    bag = folder / 'kicking_bag'
    shutil.rmtree(bag, ignore_errors=True)
    run_measured(['convert', str(middle), str(bag), '--no-progress'], env)
    runs['bag_' + middle.stem.split('_')[-1]] = run_measured(
        ['report', str(bag), '-o', str(folder / 'report_bag'), '--no-progress',
         '--threads', str(args.threads)], env)
    table = folder / 'kicking.csv'
    write_csv(table, middle)
    runs['csv_' + middle.stem.split('_')[-1]] = run_measured(
        ['report', str(table), '-o', str(folder / 'report_csv'), '--no-progress',
         '--threads', str(args.threads)], env)
    largest = folder / f'kicking_x{max(sizes)}.mvnx'
    peaks = [runs[f'mvnx_x{s}']['peak_rss_mb'] for s in sizes]
    pipeline = pipeline_rate(largest, args.threads, folder / 'pipeline')
    median = int(np.median(rates))
    result = {
        'goal': {
            'held_against': f'median streaming frames/s of {len(rates)} runs of dula-deba '
                            f'report on mvnx_x{max(sizes)} (parsing, scoring, frames.csv, '
                            'summaries; the command prints it)',
            'frames_per_s': median,
            'runs_frames_per_s': rates,
            'goal_frames_per_s': GOAL_FRAMES_PER_S,
            'met': median >= GOAL_FRAMES_PER_S,
            'command_end_to_end_frames_per_s': command['command_frames_per_s']},
        'benchmark': 'dula-deba report (RULA, REBA, DULA, DEBA; both sides)',
        'recording': str(KICKING.name), 'threads': args.threads,
        'machine': {'python': platform.python_version(), 'cpu_count': os.cpu_count(),
                    'load_average_1min': round(os.getloadavg()[0], 2)},
        'runs': runs,
        'mvnx_parser_frames_per_s': {
            'scan': round(parse_rate(largest, 'scan')),
            'xml': round(parse_rate(largest, 'xml'))},
        'pipeline_from_memory': pipeline,
        'peak_rss_mb_by_length': dict(zip([f'x{s}' for s in sizes], peaks)),
        'peak_rss_growth_largest_vs_smallest': round(peaks[-1] / peaks[0], 3),
        'pipeline_meets_goal': pipeline['frames_per_s'] >= GOAL_FRAMES_PER_S,
    }
    print(json.dumps(result, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
