"""``dula-deba assess``: score a CSV file of postures with RULA and REBA."""
import argparse
import json
import sys
from typing import Mapping, Optional

from dula_deba_ros.commands import print_errors, PROG
from dula_deba_ros.commands.summary import summary_lines
from dula_deba_ros.ergonomics.reba import reba
from dula_deba_ros.ergonomics.rula import rula
from dula_deba_ros.ergonomics.task import FIELD_NAMES, TaskParameters
from dula_deba_ros.ergonomics.thresholds import Thresholds
from dula_deba_ros.exceptions import ConfigError, InputFileError
from dula_deba_ros.inputs.csv.postures import PostureTable, read_posture_csv
from dula_deba_ros.report.score_table import (
    format_csv, format_json, format_text, output_table, score_columns, write_text_atomic)

MAX_LISTED_ROWS = 50
FORMATS = {'csv': format_csv, 'json': format_json, 'text': format_text}

DESCRIPTION = """\
Score postures with RULA and REBA: both sides, the worse side, the RULA action level, the
REBA risk level and every part score per side, all rows in one vectorized call.

Input: a CSV file, one posture per row. Joint columns are the 22 canonical joints
(trunk_flexion, ..., left_knee_flexion) in degrees (--radians for radians), or the joints of
the human model (middle_lumbar_Z, ..., right_knee_Z) in radians. Task parameter columns
(shoulder_raised, load_kg, legs, coupling, ...) give per-row values and override --task;
booleans are true/false, 1/0 or yes/no. A column named id is copied to the output; any other
column is an error.

Output: one row per posture (id, row, rula, rula_right, rula_left, rula_action_level,
rula_action, reba, ..., reba_risk, rula_right_upper_arm, ...), and a summary on stderr."""

EPILOG = f"""\
task parameters (spec section 5): {', '.join(FIELD_NAMES)}

exit status: 0 scored; 2 bad input (every bad cell is listed with file, row and column, and
no output file is written); 1 output not written; 130 interrupted.

example:
  {PROG} assess postures.csv --task task.json --neutral neck_rotation -o scores.csv"""


def joint_list(text: str) -> tuple:
    """Parse ``--neutral``: comma-separated joint names."""
    return tuple(name.strip() for name in text.split(',') if name.strip())


def add_output_options(parser: argparse.ArgumentParser, *, default_format: str):
    """Add the options ``assess`` and ``demo`` share: output, format and thresholds."""
    parser.add_argument('-o', '--output', metavar='FILE',
                        help='write the scores to FILE (default: stdout); written whole or '
                             'not at all')
    parser.add_argument('--format', choices=sorted(FORMATS), default=default_format,
                        help=f'output format (default: {default_format}); text is an aligned '
                             'table of the main scores')
    parser.add_argument('--thresholds', metavar='FILE.json',
                        help='thresholds of spec section 2 to change, as a JSON object '
                             '(e.g. {"abduction_deg": 45})')


def add_keypoint_options(parser: argparse.ArgumentParser):
    """Add ``--keypoints``, which ``assess`` and ``report`` share."""
    from dula_deba_ros.inputs.keypoints.layouts import LAYOUTS
    parser.add_argument('--keypoints', metavar='LAYOUT', choices=sorted(LAYOUTS),
                        help='the CSV file holds 3D keypoints of LAYOUT (one of '
                             f'{", ".join(sorted(LAYOUTS))}): columns <landmark>_x, _y, _z in '
                             'metres, z up, any heading; see docs/keypoints.md')


def add_surrogate_options(parser: argparse.ArgumentParser):
    """Add the DULA/DEBA options ``assess`` and ``demo`` share."""
    parser.add_argument('--no-surrogates', dest='surrogates', action='store_false',
                        help='leave out the DULA/DEBA columns (dula, dula_right, dula_left, '
                             'deba, ...: continuous scores of the shipped networks)')
    parser.add_argument('--gradient', action='store_true',
                        help='add DULA/DEBA gradient columns, score per radian, per side and '
                             'joint (dula_right_grad_trunk_flexion, ...)')


def add_arguments(parser: argparse.ArgumentParser):
    """Add the ``assess`` options to ``parser``."""
    parser.add_argument('input', metavar='FILE.csv', help='the postures, one per row')
    parser.add_argument('--radians', action='store_true',
                        help='canonical joint columns are radians (default: degrees)')
    parser.add_argument('--neutral', metavar='JOINT,...', type=joint_list, default=(),
                        help='joints to assume 0 (neutral) when the file has no column for '
                             'them; any other missing joint is an error')
    parser.add_argument('--task', metavar='FILE.json',
                        help='task parameters for every row, as a JSON object (e.g. '
                             '{"load_kg": 4, "legs": "sitting"}); task columns override it')
    parser.add_argument('--lenient', action='store_true',
                        help='score the good rows and list the skipped rows on stderr '
                             'instead of failing')
    add_keypoint_options(parser)
    parser.add_argument('--angles', action='store_true',
                        help='add the canonical joint angles (degrees) to the output')
    add_output_options(parser, default_format='csv')
    add_surrogate_options(parser)


def load_json_object(path: str) -> dict:
    """Read a JSON object from ``path``.

    Raises:
        InputFileError: The file cannot be read, is not JSON, or is not an object.
    """
    try:
        with open(path, encoding='utf-8') as stream:
            value = json.load(stream)
    except OSError as error:
        raise InputFileError(path, f'cannot read the file: {error.strerror}') from None
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise InputFileError(path, f'not valid JSON: {error}') from None
    if not isinstance(value, dict):
        raise InputFileError(path, f'must hold a JSON object, not {type(value).__name__}')
    return value


def load_thresholds(path: Optional[str]) -> Thresholds:
    """Return the thresholds of a JSON file, or the defaults when ``path`` is None."""
    if path is None:
        return Thresholds()
    try:
        return Thresholds.from_mapping(load_json_object(path))
    except ConfigError as error:
        raise InputFileError(path, str(error)) from None


def load_task(path: Optional[str]) -> dict:
    """Return the validated task parameters of a JSON file, ``{}`` when ``path`` is None."""
    if path is None:
        return {}
    values = load_json_object(path)
    TaskParameters.from_file(values, {}, path)
    return values


def report(table: PostureTable, args: argparse.Namespace, task: Mapping[str, object],
           thresholds: Thresholds, *, task_source: str = 'task parameters') -> int:
    """Score ``table`` in one call each of :func:`rula` and :func:`reba`; write the scores.

    The scores go to stdout or ``--output``, the summary to stderr.

    Args:
        table: The postures.
        args: The options of :func:`add_output_options` and :func:`add_surrogate_options`,
            and ``angles`` where the command has it (add the canonical joint angles, degrees,
            as columns named by the joints).
        task: Task parameters for every row (the table's task columns override them).
        thresholds: The thresholds.
        task_source: Where ``task`` came from, for errors.

    Returns:
        The exit status, 0.
    """
    parameters = TaskParameters.from_file(task, table.task_columns, task_source)
    columns = score_columns(rula(table.angles_deg, parameters, thresholds),
                            reba(table.angles_deg, parameters, thresholds))
    if args.surrogates or args.gradient:
        from dula_deba_ros.surrogates.columns import surrogate_columns
        columns.update(surrogate_columns(table.angles_deg, parameters, gradient=args.gradient))
    if getattr(args, 'angles', False):
        from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS
        columns.update((name, table.angles_deg[:, i]) for i, name in enumerate(CANONICAL_JOINTS))
    scores = output_table(columns, rows=table.rows, ids=table.ids)
    if args.format == 'json':
        text = format_json(scores, source=table.source, thresholds=thresholds.as_dict(),
                           skipped_rows=list(table.skipped_rows))
    else:
        text = FORMATS[args.format](scores)
    if args.output is None:
        sys.stdout.write(text)
        sys.stdout.flush()
    else:
        write_text_atomic(args.output, text)
    print_errors('skipped', table.skipped, table.skipped_total)
    if table.skipped_rows:
        shown = ', '.join(map(str, table.skipped_rows[:MAX_LISTED_ROWS]))
        more = len(table.skipped_rows) - MAX_LISTED_ROWS
        print(f'{PROG}: skipped {len(table.skipped_rows)} rows: {shown}'
              + (f', ... ({more} more)' if more > 0 else ''), file=sys.stderr)
    for line in summary_lines(scores, source=table.source):
        print(line, file=sys.stderr)
    return 0


def run(args: argparse.Namespace) -> int:
    """Run ``dula-deba assess``; return the exit status."""
    thresholds = load_thresholds(args.thresholds)
    task = load_task(args.task)
    if args.keypoints is not None:
        from dula_deba_ros.inputs.keypoints.files import KeypointOptions, read_keypoint_file
        if args.lenient or args.radians:
            raise ConfigError('--lenient and --radians do not apply to --keypoints files')
        table = read_keypoint_file(args.input, KeypointOptions(args.keypoints,
                                                               neutral=args.neutral))
    else:
        table = read_posture_csv(args.input, radians=args.radians, neutral=args.neutral,
                                 lenient=args.lenient)
    return report(table, args, task, thresholds, task_source=args.task or 'task parameters')
