"""``dula-deba optimize``: find lower-risk postures that keep the hand on its task (CSV rows)."""
import argparse
import csv
import sys

from dula_deba_ros.commands import PROG
from dula_deba_ros.commands.assess import joint_list, load_task, load_thresholds
from dula_deba_ros.exceptions import ConfigError, InputFileError, InputFileErrorGroup
from dula_deba_ros.optimization.names import MODELS, SOLVERS

TARGET_COLUMNS = ('target_x_m', 'target_y_m', 'target_z_m')

DESCRIPTION = """\
Optimize each posture of a CSV file (one per row): minimize the task side's risk while its
hand stays within --tolerance-mm of its current position (or of the row's target), within the
ranges of motion, moving the trunk, the neck and the task side's arm (--free-joints).

Input: as for "assess" (canonical joints in degrees, --radians for radians, or the human
model's joints in radians; task parameter columns; id), plus optional target columns
target_x_m, target_y_m, target_z_m: the hand target in the human model's world frame (x
forward, y left, z up, origin on the floor under the pelvis), m; a row whose three target
cells are empty keeps its hand where it is.

Output: one row per posture: id, row, the optimal joints in the input's columns and units,
score_before and score_after (the task side's exact RULA, or REBA for deba, reba and
--soft-kind reba), objective_before and objective_after (the minimized model), hand_error_m,
time_s, success, status, iterations and message. A row that cannot be optimized (target out of
reach, deadline) has success false and its reason; the others are still written."""

EPILOG = f"""\
models: dula, deba (the shipped networks, models/dula.pt and deba.pt); soft (the smooth
relaxation of --soft-kind at --temperature-deg); rula, reba (exact, --solver cem only).

exit status: 0 written (rows may still have success false); 2 bad input; 1 output not
written; 130 interrupted.

example:
  {PROG} optimize postures.csv --model dula --solver slsqp -o optimized.csv"""


def add_arguments(parser: argparse.ArgumentParser):
    """Add the ``optimize`` options to ``parser``."""
    parser.add_argument('input', metavar='FILE.csv', help='the start postures, one per row')
    parser.add_argument('--model', choices=MODELS, default='dula',
                        help='what to minimize (default: dula)')
    parser.add_argument('--solver', choices=SOLVERS, default='slsqp',
                        help='slsqp (gradient, fast) or cem (gradient-free; default: slsqp)')
    parser.add_argument('--side', choices=('right', 'left'), default='right',
                        help='the task side: its hand is held and its score minimized')
    parser.add_argument('--tolerance-mm', type=float, default=5.0,
                        help='largest hand distance from its target (default: 5)')
    parser.add_argument('--orientation-tolerance-deg', type=float,
                        help='also hold the hand orientation within this (default: free)')
    parser.add_argument('--free-joints', metavar='JOINT,...', type=joint_list,
                        help='canonical joints to move (default: trunk, neck, the task arm)')
    parser.add_argument('--deadline-ms', type=float,
                        help='wall-clock budget per row; the best posture so far is written')
    parser.add_argument('--height-m', type=float, default=1.75,
                        help='body height of the human model, m (default: 1.75)')
    parser.add_argument('--soft-kind', choices=('rula', 'reba'), default='rula',
                        help='the score --model soft relaxes (default: rula)')
    parser.add_argument('--temperature-deg', type=float, default=2.0,
                        help='temperature of --model soft, deg (default: 2)')
    parser.add_argument('--seed', type=int, default=0, help='CEM seed (default: 0)')
    parser.add_argument('--samples', type=int, default=10_000,
                        help='CEM samples per iteration (default: 10000)')
    parser.add_argument('--radians', action='store_true',
                        help='canonical joint columns are radians, in and out')
    parser.add_argument('--neutral', metavar='JOINT,...', type=joint_list, default=(),
                        help='joints to assume 0 when the file has no column for them')
    parser.add_argument('--task', metavar='FILE.json',
                        help='task parameters for every row (JSON object); columns override')
    parser.add_argument('--thresholds', metavar='FILE.json',
                        help='thresholds of spec section 2 to change (JSON object)')
    parser.add_argument('-o', '--output', metavar='FILE',
                        help='write the CSV to FILE (default: stdout); whole or not at all')


def split_targets(records: list, source: str) -> tuple[list, dict]:
    """Remove the target columns from CSV records.

    Args:
        records: The file's records, lists of cells.
        source: The file name, for errors.

    Returns:
        ``(records without the target columns, {data row: (x, y, z) or None})``; the data rows
        are numbered as the posture reader numbers them (1 after the header).

    Raises:
        InputFileErrorGroup: Only some target columns, or a bad target cell.
    """
    start = next((i for i, r in enumerate(records) if any(c.strip() for c in r)), None)
    if start is None:
        return records, {}
    header = [cell.strip() for cell in records[start]]
    present = [name for name in TARGET_COLUMNS if name in header]
    if not present:
        return records, {}
    if len(present) != len(TARGET_COLUMNS):
        missing = [name for name in TARGET_COLUMNS if name not in header]
        raise InputFileErrorGroup([InputFileError(
            source, f'target columns need all of {TARGET_COLUMNS}; missing {missing}',
            row=0)])
    index = [header.index(name) for name in TARGET_COLUMNS]
    targets, errors = {}, []
    for row, record in enumerate(records[start + 1:], start=1):
        if len(record) != len(header) or not any(c.strip() for c in record):
            continue
        cells = [record[i].strip() for i in index]
        if not any(cells):
            targets[row] = None
            continue
        for name, cell in zip(TARGET_COLUMNS, cells):
            try:
                float(cell)
            except ValueError:
                errors.append(InputFileError(source, 'target cells must be three numbers (m) '
                                             'or all empty', row=row, column=name))
                break
        else:
            targets[row] = tuple(map(float, cells))
    if errors:
        raise InputFileErrorGroup(errors)
    return [[cell for i, cell in enumerate(r) if i not in index] for r in records], targets


def run(args: argparse.Namespace) -> int:
    """Run ``dula-deba optimize``; return the exit status."""
    import numpy as np

    from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS
    from dula_deba_ros.ergonomics.task import TaskParameters
    from dula_deba_ros.inputs.csv.postures import parse_posture_records
    from dula_deba_ros.report.score_table import format_csv, write_text_atomic
    from dula_deba_ros.kinematics.human import HumanModel
    from dula_deba_ros.kinematics.joint_names import canonical_to_human, HUMAN_MODEL_JOINTS
    from dula_deba_ros.optimization.cem import CemSolver
    from dula_deba_ros.optimization.objective import make_objective
    from dula_deba_ros.optimization.problem import ProblemConfig
    from dula_deba_ros.optimization.slsqp import SlsqpSolver

    if args.model in ('rula', 'reba') and args.solver == 'slsqp':
        raise ConfigError(f'--model {args.model} is piecewise constant: use --solver cem')
    thresholds = load_thresholds(args.thresholds)
    task = load_task(args.task)
    try:
        with open(args.input, newline='', encoding='utf-8-sig') as stream:
            records = list(csv.reader(stream))
    except OSError as error:
        raise InputFileError(args.input, f'cannot read the file: {error.strerror}') from None
    except UnicodeDecodeError as error:
        raise InputFileError(args.input, f'not a UTF-8 text file ({error.reason})') from None
    except csv.Error as error:
        raise InputFileError(args.input, f'not a CSV file: {error}') from None
    records, targets = split_targets(records, args.input)
    table = parse_posture_records(records, args.input, radians=args.radians,
                                  neutral=args.neutral)
    header = next(r for r in records if any(c.strip() for c in r))
    # The output's joints are in the input's name set: human model joints, or canonical.
    human_columns = any(name.strip() in HUMAN_MODEL_JOINTS for name in header)
    config = ProblemConfig(
        side=args.side, tolerance_m=args.tolerance_mm / 1e3,
        orientation_tolerance_deg=args.orientation_tolerance_deg,
        free_joints=args.free_joints,
        deadline_s=None if args.deadline_ms is None else args.deadline_ms / 1e3)
    human = HumanModel.from_height(args.height_m)
    objectives = {}
    results = []
    for i in range(len(table)):
        values = {**task, **{name: column[i].item() for name, column in
                             table.task_columns.items()}}
        key = tuple(sorted((k, str(v)) for k, v in values.items()))
        if key not in objectives:
            try:
                row_task = TaskParameters.from_mapping(values)
            except ConfigError as error:
                raise InputFileError(args.input, str(error), row=int(table.rows[i])) from None
            objective = make_objective(args.model, row_task, args.side, thresholds,
                                       soft_kind=args.soft_kind,
                                       soft_temperature_deg=args.temperature_deg)
            if args.solver == 'slsqp':
                objectives[key] = SlsqpSolver(objective, human, config)
            else:
                objectives[key] = CemSolver(objective, human, config, samples=args.samples,
                                            seed=args.seed)
        target = targets.get(int(table.rows[i]))
        results.append(objectives[key].solve(np.deg2rad(table.angles_deg[i]),
                                             None if target is None else np.array(target)))
    postures = np.array([r.posture_rad for r in results])
    out = {'id': list(table.ids)} if table.ids is not None else {}
    out['row'] = table.rows.tolist()
    if human_columns:
        model = canonical_to_human({name: postures[:, j]
                                    for j, name in enumerate(CANONICAL_JOINTS)})
        out.update((name, np.round(model[name], 6).tolist()) for name in HUMAN_MODEL_JOINTS)
    else:
        angles = postures if args.radians else np.rad2deg(postures)
        out.update((name, np.round(angles[:, j], 6).tolist())
                   for j, name in enumerate(CANONICAL_JOINTS))
    out['score_before'] = [_number(r.exact_before) for r in results]
    out['score_after'] = [_number(r.exact_after) for r in results]
    out['objective_before'] = [round(r.score_before, 4) for r in results]
    out['objective_after'] = [round(r.score_after, 4) for r in results]
    out['hand_error_m'] = [round(r.hand_error_m, 6) for r in results]
    out['time_s'] = [round(r.wall_time_s, 4) for r in results]
    out['success'] = ['true' if r.success else 'false' for r in results]
    out['status'] = [r.status for r in results]
    out['iterations'] = [r.iterations for r in results]
    out['message'] = [r.message for r in results]
    csv_text = format_csv(out)
    if args.output is None:
        sys.stdout.write(csv_text)
        sys.stdout.flush()
    else:
        write_text_atomic(args.output, csv_text)
    _summary(results, table.rows, args)
    return 0


def _number(value: float):
    """An exact score as an int, NaN as an empty cell."""
    return '' if value != value else int(value)


def _summary(results: list, rows, args: argparse.Namespace):
    """Print counts, mean scores and the failed rows on stderr."""
    done = [r for r in results if r.success]
    kind = results[0].exact_kind.upper() if results else ''
    print(f'{PROG}: optimized {len(done)} of {len(results)} postures with '
          f'{args.solver}/{args.model}', file=sys.stderr)
    if done:
        before = sum(r.exact_before for r in done) / len(done)
        after = sum(r.exact_after for r in done) / len(done)
        slowest = max(r.wall_time_s for r in done)
        print(f'{PROG}: mean {kind} {before:.2f} -> {after:.2f}; slowest {slowest:.3f} s',
              file=sys.stderr)
    for row, r in zip(rows, results):
        if not r.success:
            print(f'{PROG}: row {row}: {r.status}: {r.message}', file=sys.stderr)
