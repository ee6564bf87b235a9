"""``dula-deba report``: score a recording (MVNX, bag, CSV) frame by frame, and an HTML report."""
import argparse
import sys

from dula_deba_ros.commands import PROG
from dula_deba_ros.commands.assess import (
    add_keypoint_options, joint_list, load_task, load_thresholds)

DESCRIPTION = """\
Assess a recording frame by frame with RULA and REBA (the worksheets) and DULA and DEBA (the
differentiable surrogates), both sides, and write:

  OUT/frames.csv    one row per frame: frame, time_s, rula, rula_right, rula_left,
                    rula_action_level, reba, ..., reba_risk_level, dula, dula_right,
                    dula_left, dula_rounded, deba, ..., deba_rounded (--parts: every part
                    score of both sides too)
  OUT/report.html   self-contained: scores over time (exact, rounded and continuous
                    surrogate), deviation of the rounded surrogates from the exact scores,
                    time in each action/risk level, the worst moments with their part scores,
                    the joints the gradient says to change first (with gradient arrows)
  OUT/summary.json  the report's numbers

Recordings: Xsens MVNX files (.mvnx), ROS 2 bags of sensor_msgs/JointState (a bag directory,
.mcap or .db3; canonical or human model joint names, radians) and posture CSV files (as
'dula-deba assess' reads them, plus an optional time_s column). The recording is streamed in
chunks: memory stays flat with its length. Angles are scored as recorded; frames outside the
range of motion are counted in the report."""

EPILOG = f"""\
exit status: 0 written; 2 bad input (the message names the file and the frame, message or
row; no frames.csv is left behind); 1 output not written; 130 interrupted.

examples:
  {PROG} report kicking-003.mvnx -o out/report
  {PROG} report session.mcap --topic human/joint_states --task task.json -o out/session
  {PROG} report postures.csv --rate-hz 60 --neutral neck_rotation --parts -o out/csv"""


def add_arguments(parser: argparse.ArgumentParser):
    """Add the ``report`` options to ``parser``."""
    parser.add_argument('recording', metavar='RECORDING',
                        help='an .mvnx file, a bag (directory, .mcap, .db3) or a .csv file')
    parser.add_argument('-o', '--output', metavar='DIR',
                        help='output folder (default: RECORDING_STEM-report)')
    parser.add_argument('--task', metavar='FILE.json',
                        help='task parameters for every frame, as a JSON object (e.g. '
                             '{"load_kg": 4, "legs": "unilateral"}); CSV task columns '
                             'override it')
    parser.add_argument('--thresholds', metavar='FILE.json',
                        help='thresholds of spec section 2 to change, as a JSON object')
    parser.add_argument('--neutral', metavar='JOINT,...', type=joint_list, default=(),
                        help='joints scored at 0 (neutral) in every frame; the recording may '
                             'lack them')
    parser.add_argument('--topic', default='human/joint_states',
                        help='bags: the JointState topic (default: human/joint_states)')
    parser.add_argument('--radians', action='store_true',
                        help='CSV: canonical joint columns are radians (default: degrees)')
    parser.add_argument('--rate-hz', type=float, metavar='HZ',
                        help='CSV without a time_s column: the frame rate (default 1, so '
                             'times are frame numbers)')
    parser.add_argument('--trunk-reference', choices=('vertical', 'pelvis'),
                        default='vertical', help='MVNX: trunk angles vs gravity (default) or '
                                                 'vs the pelvis')
    parser.add_argument('--shoulder-reference', choices=('trunk', 'shoulder_segment'),
                        default='trunk', help='MVNX: humerus vs the trunk (default) or vs the '
                                              'MVN shoulder segment')
    add_keypoint_options(parser)
    parser.add_argument('--parts', action='store_true',
                        help='add every RULA and REBA part score of both sides to frames.csv')
    parser.add_argument('--figures', metavar='DIR',
                        help='also write the figures as PNG files to DIR '
                             '(RECORDING_STEM_scores.png, ..._deviation, ..._levels, '
                             '..._joints, ..._gradient_arrows)')
    parser.add_argument('--no-html', action='store_true', help='do not write report.html')
    parser.add_argument('--moments', type=int, default=5, metavar='N',
                        help='worst moments listed per method (default: 5)')
    parser.add_argument('--moment-window', type=float, default=1.0, metavar='S',
                        help='one worst moment per window of S seconds (default: 1)')
    parser.add_argument('--max-points', type=int, default=5000, metavar='N',
                        help='most points per plotted series; longer recordings are drawn as '
                             'min-max bands (default: 5000)')
    parser.add_argument('--chunk-size', type=int, default=4096, metavar='N',
                        help='frames scored per chunk (default: 4096)')
    parser.add_argument('--threads', type=int, default=1, metavar='N',
                        help='torch and OpenBLAS threads for DULA and DEBA (default: 1)')
    parser.add_argument('--progress', action=argparse.BooleanOptionalAction, default=None,
                        help='progress bar on stderr (default: when stderr is a terminal)')
    parser.add_argument('--title', default='', help='report title')


def run(args: argparse.Namespace) -> int:
    """Run ``dula-deba report``; return the exit status."""
    import pathlib

    from dula_deba_ros.exceptions import ConfigError
    from dula_deba_ros.report.build import build_report, ReportOptions
    from dula_deba_ros.inputs.sources import SourceOptions
    from dula_deba_ros.threads import limited_threads

    if args.threads < 1:
        raise ConfigError(f'--threads must be at least 1, got {args.threads}')
    thresholds = load_thresholds(args.thresholds)
    task = load_task(args.task)
    recording = pathlib.Path(args.recording)
    output = args.output or f'{recording.resolve().stem}-report'
    progress = sys.stderr.isatty() if args.progress is None else args.progress
    source = SourceOptions(chunk_size=args.chunk_size, topic=args.topic, neutral=args.neutral,
                           radians=args.radians, rate_hz=args.rate_hz,
                           trunk_reference=args.trunk_reference,
                           shoulder_reference=args.shoulder_reference, progress=progress,
                           keypoints_layout=args.keypoints)
    options = ReportOptions(task=task, task_source=args.task or 'task parameters',
                            thresholds=thresholds, parts=args.parts, max_points=args.max_points,
                            moments=args.moments, moment_window_s=args.moment_window,
                            html=not args.no_html, figures_dir=args.figures, title=args.title)
    with limited_threads(args.threads):
        result = build_report(recording, output, source=source, options=options)
    streaming_s = max(result.streaming_s, 1e-9)
    print(f'{PROG}: {result.frames} frames in {result.wall_s:.2f} s: streamed in '
          f'{streaming_s:.3f} s ({result.frames / streaming_s:,.0f} frames/s), report '
          f"{result.stage_s.get('html', 0.0):.2f} s", file=sys.stderr)
    for path in (result.frames_csv, result.html, result.summary_json, *result.figures):
        if path is not None:
            print(path)
    return 0
