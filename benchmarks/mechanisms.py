"""What each speed mechanism of the report's input and output path buys, as CPU time, JSON.

For each mechanism the work it speeds up is timed with and without it, in this process,
alternating the two ``--rounds`` times; the medians are printed. CPU time
(``time.process_time``) rather than wall time, so that a loaded shared machine (the load
average is printed) moves the figures less; ``benchmarks/report.py`` gives the wall-clock
figure of the whole command.

* ``mvnx_read``: reading the blocks of an MVNX file (frames found, values parsed), per frame:
  the byte scanner (``inputs/mvnx/scan.py``) against the XML reader, and the scanner with its
  values parsed by ``np.array(text.split(), float)`` instead of the SWAR parser
  (``inputs/mvnx/decimals.py``).
* ``mvnx_map``: segment poses to canonical angles (``mvnx_chunk``), per frame.
* ``scoring``: the report's stages from memory (exact, surrogates, ``frames.csv`` by
  ``csv.writer``, summaries, gradients), per frame.
* ``bag_read``: the JointState messages of a bag read as chunks, per message, with the
  slicing decoder (``JointStateDecoder``) and with rosbags' deserializer for every message.

``read_us`` and ``consume_us`` add up the report's work per frame (reading; mapping and
scoring), and ``one_process_estimate_frames_per_s`` is what one idle core would stream:
``1e6 / (read_us + consume_us)``.

Usage: ``python benchmarks/mechanisms.py [--repeats 10] [--rounds 3] [--keep DIR]``
"""
import argparse
import json
import os
import pathlib
import sys
import tempfile
import time

REPO_ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO_ROOT))
sys.path.insert(0, str(REPO_ROOT / 'test'))  # synthetic_recordings

import numpy as np  # noqa: E402

KICKING = REPO_ROOT.parent / 'shared' / 'data' / 'xsens' / 'kicking-003.mvnx'


def cpu_us(function, frames: int) -> float:
    """CPU microseconds per frame of ``function()``."""
    started = time.process_time()
    function()
    return (time.process_time() - started) / frames * 1e6


def read_blocks(path, parser: str = 'scan') -> int:
    """Read every block of an MVNX file; return the frame count."""
    from dula_deba_ros.inputs.mvnx.reader import iter_mvnx_blocks
    return sum(len(block.time_s) for block in iter_mvnx_blocks(path, 4096, parser=parser))


def split_parser(text: bytes):
    """The plain parser the SWAR one replaces: ``float`` of each token, via numpy."""
    return np.array(text.split(), dtype=float)


def mvnx_figures(path, frames: int, rounds: int) -> dict:
    """CPU us per frame: scanner, XML reader, scanner without SWAR, mapping."""
    from dula_deba_ros.inputs.mvnx import reader, scan
    swar = scan.parse_micro_decimals
    runs = {'scan': [], 'xml': [], 'scan_without_swar': [], 'map': []}
    blocks = list(reader.iter_mvnx_blocks(path, 4096))
    for _ in range(rounds):
        runs['scan'].append(cpu_us(lambda: read_blocks(path), frames))
        runs['xml'].append(cpu_us(lambda: read_blocks(path, 'xml'), frames))
        scan.parse_micro_decimals = split_parser
        try:
            runs['scan_without_swar'].append(cpu_us(lambda: read_blocks(path), frames))
        finally:
            scan.parse_micro_decimals = swar
        runs['map'].append(cpu_us(lambda: [reader.mvnx_chunk(b) for b in blocks], frames))
    return runs


def scoring_figures(path, rounds: int, out_dir) -> dict:
    """CPU us per frame of each report stage fed from memory (the stage clock on CPU time)."""
    from dula_deba_ros.inputs.mvnx.reader import read_mvnx
    from dula_deba_ros.inputs.sources import RecordingChunk
    from dula_deba_ros.report import build
    from dula_deba_ros.surrogates.model import Surrogate
    from dula_deba_ros.threads import limited_threads
    surrogates = {kind: Surrogate.shipped(kind) for kind in ('dula', 'deba')}
    recording = read_mvnx(path)
    chunks = [RecordingChunk(s, recording.time_s[s:s + 4096], recording.angles_deg[s:s + 4096])
              for s in range(0, len(recording.time_s), 4096)]
    runs = {}
    clock = build.time.perf_counter
    build.time.perf_counter = time.process_time  # the stage clock counts CPU seconds
    try:
        with limited_threads(1):
            for _ in range(rounds):
                result = build.report_chunks(
                    iter(chunks), out_dir, name=str(path), kind='mvnx',
                    options=build.ReportOptions(html=False), surrogates=surrogates)
                for stage, seconds in result.stage_s.items():
                    if stage not in ('read', 'html'):
                        runs.setdefault(stage, []).append(seconds / result.frames * 1e6)
    finally:
        build.time.perf_counter = clock
    return runs


def bag_figures(bag, frames: int, rounds: int) -> dict:
    """CPU us per message of the bag's chunks, with the slicing decoder and without it."""
    from dula_deba_ros.inputs.bags import chunks, files
    from dula_deba_ros.inputs.sources import SourceOptions
    decoder = files.JointStateDecoder

    class Plain:
        def __init__(self, deserialize, most=16):
            self.deserialize = deserialize

        def __call__(self, raw):
            return self.deserialize(raw, files.JOINT_STATE)

    runs = {'decoder': [], 'rosbags_deserialize': []}
    options = SourceOptions()
    for _ in range(rounds):
        for label, kind in (('decoder', decoder), ('rosbags_deserialize', Plain)):
            files.JointStateDecoder = kind
            try:
                runs[label].append(cpu_us(
                    lambda: sum(len(t) for _, t, _ in chunks.iter_bag_chunks(bag, options)),
                    frames))
            finally:
                files.JointStateDecoder = decoder
    return runs


def medians(runs: dict) -> dict:
    """Median of each list, rounded."""
    return {key: round(float(np.median(values)), 2) for key, values in runs.items()}


def main() -> int:
    """Run the measurements and print JSON on stdout."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--repeats', type=int, default=10,
                        help='copies of the recording in the file read (default 10)')
    parser.add_argument('--rounds', type=int, default=3, help='alternations (default 3)')
    parser.add_argument('--keep', metavar='DIR', help='write the files here')
    args = parser.parse_args()
    from dula_deba_ros.inputs.bags.files import write_joint_states
    from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS
    from dula_deba_ros.inputs.mvnx.reader import read_mvnx
    from synthetic_recordings import repeat_mvnx
    folder = pathlib.Path(args.keep or tempfile.mkdtemp(prefix='dula_deba_mechanisms_'))
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f'kicking_x{args.repeats}.mvnx'
    if not path.exists():
        repeat_mvnx(KICKING, path, args.repeats)
    recording = read_mvnx(path)
    frames = len(recording.time_s)
    bag = folder / f'kicking_x{args.repeats}_bag'
    if not bag.exists():
        write_joint_states(bag, recording.time_s, CANONICAL_JOINTS,
                           np.deg2rad(recording.angles_deg))
    load = [os.getloadavg()[0]]
    mvnx = medians(mvnx_figures(path, frames, args.rounds))
    load.append(os.getloadavg()[0])
    scoring = medians(scoring_figures(path, args.rounds, folder / 'report'))
    load.append(os.getloadavg()[0])
    bag_read = medians(bag_figures(bag, frames, args.rounds))
    load.append(os.getloadavg()[0])
    consumer = mvnx['map'] + sum(scoring.values())
    reader = mvnx['scan']

    def estimate(read_us, consume_us):
        return round(1e6 / (read_us + consume_us))

    print(json.dumps({
        'unit': 'CPU microseconds per frame (median of rounds)',
        'frames': frames, 'rounds': args.rounds,
        'load_average_1min': [round(x, 2) for x in load], 'cpu_count': os.cpu_count(),
        'mvnx_read': {k: v for k, v in mvnx.items() if k != 'map'},
        'mvnx_map': mvnx['map'], 'scoring': scoring, 'bag_read': bag_read,
        'read_us': reader, 'consume_us': round(consumer, 2),
        'one_process_estimate_frames_per_s': {
            'as_is': estimate(reader, consumer),
            'xml_reader': estimate(mvnx['xml'], consumer),
            'without_swar': estimate(mvnx['scan_without_swar'], consumer),
            'bag': estimate(bag_read['decoder'], consumer - mvnx['map']),
            'bag_without_decoder': estimate(bag_read['rosbags_deserialize'],
                                            consumer - mvnx['map'])},
    }, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
