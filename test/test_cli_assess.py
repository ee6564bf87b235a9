"""The ``dula-deba assess`` and ``demo`` commands: CSV in, scores out, every bad cell named."""
import csv
import json
import subprocess
import sys

import numpy as np
import pytest

from dula_deba_ros import __version__, cli
from dula_deba_ros.ergonomics import (
    CANONICAL_JOINTS, RangeOfMotion, reba, REBA_PARTS, rula, RULA_PARTS, SIDES, TaskParameters,
    Thresholds)
from dula_deba_ros.ergonomics.sample import sample_angles_deg, SAMPLE_POSTURES
from dula_deba_ros.kinematics.joint_names import canonical_to_human, HUMAN_MODEL_JOINTS

ROM = RangeOfMotion.default()
PART_COLUMNS = ([(f'rula_{side}_{part}', 'rula', side, part)
                 for side in SIDES for part in RULA_PARTS]
                + [(f'reba_{side}_{part}', 'reba', side, part)
                   for side in SIDES for part in REBA_PARTS])


def random_postures(count, seed=0):
    """Postures uniform in the default ranges of motion, shape (count, 22), degrees."""
    return np.random.default_rng(seed).uniform(ROM.lower_deg, ROM.upper_deg, (count, 22))


def write_csv(path, header, rows):
    """Write a CSV file with ``header`` and ``rows`` (lists of cells); return its name."""
    with open(path, 'w', newline='') as stream:
        writer = csv.writer(stream)
        writer.writerow(header)
        writer.writerows(rows)
    return str(path)


def posture_file(path, angles, extra=None, *, names=CANONICAL_JOINTS):
    """Write postures (N, len(names)) and optional extra columns {name: N values}."""
    extra = extra or {}
    rows = [[repr(float(v)) for v in posture] + [str(c[i]) for c in extra.values()]
            for i, posture in enumerate(angles)]
    return write_csv(path, list(names) + list(extra), rows)


def read_scores(path):
    """Read an output CSV as a list of dicts."""
    with open(path, newline='') as stream:
        return list(csv.DictReader(stream))


def run(capsys, *argv):
    """Run the command in this process; return (exit status, stdout, stderr)."""
    status = cli.main(list(argv))
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def error_lines(err):
    """The ``dula-deba: error:`` lines of stderr."""
    return [line for line in err.splitlines() if line.startswith('dula-deba: error: ')]


@pytest.fixture
def good_file(tmp_path):
    """Five random postures in degrees, with an id column."""
    return posture_file(tmp_path / 'postures.csv', random_postures(5),
                        {'id': [f'p{i}' for i in range(5)]})


def _set_cell(path, row, column, value):
    """Rewrite one cell of a CSV file (row 1 = first data row)."""
    with open(path, newline='') as stream:
        records = list(csv.reader(stream))
    records[row][records[0].index(column)] = value
    with open(path, 'w', newline='') as stream:
        csv.writer(stream).writerows(records)


def _drop_column(path, column):
    with open(path, newline='') as stream:
        records = list(csv.reader(stream))
    index = records[0].index(column)
    with open(path, 'w', newline='') as stream:
        csv.writer(stream).writerows([r[:index] + r[index + 1:] for r in records])


def _add_column(path, column, values):
    with open(path, newline='') as stream:
        records = list(csv.reader(stream))
    records[0].append(column)
    for record, value in zip(records[1:], values):
        record.append(value)
    with open(path, 'w', newline='') as stream:
        csv.writer(stream).writerows(records)


# Each kind of bad input: how to break the good file, and the row, column and words expected.
BAD_INPUTS = {
    'missing column': (lambda p: _drop_column(p, 'left_wrist_flexion'), 0,
                       'left_wrist_flexion', 'missing column'),
    'unknown joint': (lambda p: _add_column(p, 'left_pinky_flexion', ['0'] * 5), 0,
                      'left_pinky_flexion', 'unknown joint'),
    'duplicate column': (lambda p: _add_column(p, 'neck_flexion', ['0'] * 5), 0,
                         'neck_flexion', 'duplicate column'),
    'non-numeric cell': (lambda p: _set_cell(p, 3, 'trunk_rotation', '12deg'), 3,
                         'trunk_rotation', 'not a number'),
    'empty cell': (lambda p: _set_cell(p, 2, 'neck_rotation', ''), 2, 'neck_rotation',
                   'empty cell'),
    'NaN cell': (lambda p: _set_cell(p, 4, 'right_elbow_flexion', 'NaN'), 4,
                 'right_elbow_flexion', 'not a finite number'),
    'outside range of motion': (lambda p: _set_cell(p, 5, 'left_knee_flexion', '141'), 5,
                                'left_knee_flexion', 'outside the range of motion'),
    'bad task value': (lambda p: _add_column(
        p, 'legs', ['sitting', 'hopping', 'walking', 'sitting', 'unilateral']), 2, 'legs',
        'hopping'),
    'bad task boolean': (lambda p: _add_column(p, 'shock', ['no', 'yes', 'maybe', '1', '0']),
                         3, 'shock', 'true/false'),
}


@pytest.mark.parametrize('kind', sorted(BAD_INPUTS))
def test_bad_input_exits_2_names_file_row_column_and_writes_nothing(capsys, tmp_path, good_file,
                                                                    kind):
    """Every kind of bad input: exit 2, one error line naming file, row and column, no output."""
    breaker, row, column, words = BAD_INPUTS[kind]
    breaker(good_file)
    output = tmp_path / 'scores.csv'
    status, out, err = run(capsys, 'assess', good_file, '-o', str(output))
    assert status == 2
    lines = error_lines(err)
    assert len(lines) == 1, err
    assert good_file in lines[0] and f'row {row}' in lines[0] and repr(column) in lines[0]
    assert words in lines[0]
    assert not output.exists()
    assert list(tmp_path.iterdir()) == [tmp_path / 'postures.csv']
    assert out == ''


@pytest.mark.parametrize('text, words', [('', 'empty file'), ('\n\n', 'empty file'),
                                         (','.join(CANONICAL_JOINTS) + '\n', 'no postures')])
def test_empty_files_are_errors(capsys, tmp_path, text, words):
    """An empty file, or a header without rows, is exit 2 naming the file."""
    path = tmp_path / 'empty.csv'
    path.write_text(text)
    status, out, err = run(capsys, 'assess', str(path), '-o', str(tmp_path / 'out.csv'))
    assert status == 2
    assert len(error_lines(err)) == 1 and str(path) in err and words in err
    assert not (tmp_path / 'out.csv').exists()


def test_every_bad_cell_is_reported_up_to_the_limit(capsys, tmp_path):
    """All bad cells are listed (one line each), the rest counted past 20."""
    angles = random_postures(30)
    angles[:25, 0] = 200.0  # trunk flexion out of range in 25 rows
    path = posture_file(tmp_path / 'many.csv', angles)
    _set_cell(path, 26, 'neck_flexion', 'x')
    status, _, err = run(capsys, 'assess', path)
    assert status == 2
    lines = error_lines(err)
    assert len(lines) == 21
    assert [f'row {r}, ' in line for r, line in zip(range(1, 21), lines)] == [True] * 20
    assert '... and 6 more errors' in lines[-1]


def test_several_bad_cells_of_one_row_and_a_ragged_row(capsys, tmp_path, good_file):
    """Two bad cells in one row are two errors; a row with too few cells is an error."""
    _set_cell(good_file, 1, 'trunk_flexion', 'up')
    _set_cell(good_file, 1, 'neck_flexion', '-61')
    with open(good_file, 'a') as stream:
        stream.write('1,2,3\n')
    status, _, err = run(capsys, 'assess', good_file)
    lines = error_lines(err)
    assert status == 2 and len(lines) == 3
    assert "row 1, column 'trunk_flexion'" in lines[0]
    assert "row 1, column 'neck_flexion'" in lines[1] and 'outside' in lines[1]
    assert 'row 6' in lines[2] and 'has 3 cells' in lines[2]


def test_failed_run_leaves_an_existing_output_untouched(capsys, tmp_path, good_file):
    """The output is replaced whole or not at all."""
    output = tmp_path / 'scores.csv'
    output.write_text('old\n')
    _set_cell(good_file, 2, 'trunk_flexion', 'bad')
    assert run(capsys, 'assess', good_file, '-o', str(output))[0] == 2
    assert output.read_text() == 'old\n'


def test_lenient_scores_good_rows_and_lists_skipped_ones(capsys, tmp_path, good_file):
    """--lenient writes the good rows, lists skipped rows with reasons, exits 0."""
    _set_cell(good_file, 2, 'trunk_flexion', 'bad')
    _set_cell(good_file, 4, 'left_elbow_flexion', '-5')
    output = tmp_path / 'scores.csv'
    status, _, err = run(capsys, 'assess', good_file, '--lenient', '-o', str(output))
    assert status == 0
    scores = read_scores(output)
    assert [r['id'] for r in scores] == ['p0', 'p2', 'p4']
    assert [r['row'] for r in scores] == ['1', '3', '5']
    assert "row 2, column 'trunk_flexion'" in err and "row 4, column 'left_elbow_flexion'" in err
    assert 'skipped 2 rows: 2, 4' in err
    assert 'scored 3 postures' in err


def test_lenient_with_no_good_row_is_an_error(capsys, tmp_path):
    """--lenient still fails when no row can be scored."""
    angles = random_postures(2)
    angles[:, 3] = 99.0
    path = posture_file(tmp_path / 'bad.csv', angles)
    status, _, err = run(capsys, 'assess', path, '--lenient', '-o', str(tmp_path / 'o.csv'))
    assert status == 2 and len(error_lines(err)) == 2
    assert not (tmp_path / 'o.csv').exists()


def test_lenient_still_rejects_a_bad_header(capsys, tmp_path, good_file):
    """A bad header is fatal even with --lenient."""
    _add_column(good_file, 'elbow', ['1'] * 5)
    status, _, err = run(capsys, 'assess', good_file, '--lenient')
    assert status == 2 and "column 'elbow'" in err


def test_radians_give_the_same_scores_as_degrees(capsys, tmp_path):
    """--radians equals degrees; a limit rounded in radians is not out of range."""
    angles = random_postures(50, seed=3)
    angles[0, 0] = 90.0  # trunk flexion at its upper limit; 1.5708 rad is 90.0002 deg
    degrees = posture_file(tmp_path / 'deg.csv', angles)
    radians = posture_file(tmp_path / 'rad.csv', np.deg2rad(angles))
    _set_cell(radians, 1, 'trunk_flexion', '1.5708')
    assert run(capsys, 'assess', degrees, '-o', str(tmp_path / 'd.csv'))[0] == 0
    assert run(capsys, 'assess', radians, '--radians', '-o', str(tmp_path / 'r.csv'))[0] == 0
    assert read_scores(tmp_path / 'd.csv') == read_scores(tmp_path / 'r.csv')
    # Without --radians the radian values are degrees: different scores, no silent guess.
    assert run(capsys, 'assess', radians, '-o', str(tmp_path / 'x.csv'))[0] == 0
    assert read_scores(tmp_path / 'x.csv') != read_scores(tmp_path / 'd.csv')


def test_radians_out_of_range_beyond_the_tolerance(capsys, tmp_path):
    """The radians tolerance is tiny: 0.01 rad past a limit is an error."""
    angles = np.deg2rad(random_postures(2))
    angles[1, CANONICAL_JOINTS.index('neck_flexion')] = np.deg2rad(50.0) + 0.01
    path = posture_file(tmp_path / 'rad.csv', angles)
    status, _, err = run(capsys, 'assess', path, '--radians')
    assert status == 2 and "row 2, column 'neck_flexion'" in err and 'outside' in err


def test_human_model_columns_give_the_canonical_scores(capsys, tmp_path):
    """Columns named by the human model's joints (radians) score as the canonical ones."""
    angles = random_postures(40, seed=5)
    human = canonical_to_human(dict(zip(CANONICAL_JOINTS, np.deg2rad(angles).T)))
    model = np.stack([human[name] for name in HUMAN_MODEL_JOINTS], axis=-1)
    path_h = posture_file(tmp_path / 'human.csv', model, names=HUMAN_MODEL_JOINTS)
    path_c = posture_file(tmp_path / 'canonical.csv', angles)
    assert run(capsys, 'assess', path_h, '-o', str(tmp_path / 'h.csv'))[0] == 0
    assert run(capsys, 'assess', path_c, '-o', str(tmp_path / 'c.csv'))[0] == 0
    assert read_scores(tmp_path / 'h.csv') == read_scores(tmp_path / 'c.csv')


def test_human_model_columns_errors(capsys, tmp_path):
    """Human model files: missing joints, neutral, range of motion and mixing name sets."""
    neutral = canonical_to_human({}, neutral=CANONICAL_JOINTS)
    model = np.tile([float(neutral[name]) for name in HUMAN_MODEL_JOINTS], (2, 1))
    keep = [i for i, n in enumerate(HUMAN_MODEL_JOINTS) if n != 'middle_cervical_Y']
    path = posture_file(tmp_path / 'h.csv', model[:, keep],
                        names=[HUMAN_MODEL_JOINTS[i] for i in keep])
    status, _, err = run(capsys, 'assess', path)
    assert status == 2 and "column 'middle_cervical_Y'" in err and 'missing' in err
    # Naming the canonical joint or the model joint neutral both fill it.
    assert run(capsys, 'assess', path, '--neutral', 'neck_rotation')[0] == 0
    assert run(capsys, 'assess', path, '--neutral', 'middle_cervical_Y')[0] == 0
    capsys.readouterr()
    # Knee beyond 140 deg: the error names the model column and the canonical joint.
    model[1, HUMAN_MODEL_JOINTS.index('left_knee_Z')] = np.deg2rad(150.0)
    path = posture_file(tmp_path / 'h2.csv', model, names=HUMAN_MODEL_JOINTS)
    status, _, err = run(capsys, 'assess', path)
    assert status == 2 and "row 2, column 'left_knee_Z'" in err and 'left_knee_flexion' in err
    # Trunk flexion comes from two model joints: both are named.
    model[1, HUMAN_MODEL_JOINTS.index('left_knee_Z')] = 0.0
    model[0, HUMAN_MODEL_JOINTS.index('middle_lumbar_Z')] = np.deg2rad(100.0)
    path = posture_file(tmp_path / 'h3.csv', model, names=HUMAN_MODEL_JOINTS)
    status, _, err = run(capsys, 'assess', path)
    assert status == 2 and "row 1, column 'middle_lumbar_Z+middle_thoracic_Z'" in err
    _add_column(path, 'trunk_flexion', ['0', '0'])
    status, _, err = run(capsys, 'assess', path)
    assert status == 2 and 'mixes canonical joints' in err
    _add_column(path, 'left_hip_Z', ['0', '0'])
    status, _, err = run(capsys, 'assess', path)
    assert status == 2 and "column 'left_hip_Z'" in err and 'without a canonical joint' in err


def test_neutral_fills_named_joints_only(capsys, tmp_path):
    """--neutral JOINT,... assumes 0 for those joints; unknown names are an error."""
    angles = random_postures(4, seed=7)
    keep = [n for n in CANONICAL_JOINTS if n not in ('neck_rotation', 'trunk_rotation')]
    path = posture_file(tmp_path / 'p.csv', angles[:, [CANONICAL_JOINTS.index(n) for n in keep]],
                        names=keep)
    status, _, err = run(capsys, 'assess', path, '--neutral', 'neck_rotation')
    assert status == 2 and "column 'trunk_rotation'" in err
    output = tmp_path / 'o.csv'
    assert run(capsys, 'assess', path, '--neutral', 'neck_rotation, trunk_rotation', '-o',
               str(output))[0] == 0
    filled = angles.copy()
    filled[:, [CANONICAL_JOINTS.index('trunk_rotation'),
               CANONICAL_JOINTS.index('neck_rotation')]] = 0.0
    expected = rula(filled)
    assert [int(r['rula']) for r in read_scores(output)] == expected.score.tolist()
    status, _, err = run(capsys, 'assess', path, '--neutral', 'elbow')
    assert status == 2 and 'elbow' in error_lines(err)[0]


def test_task_file_and_per_row_columns_override_it(capsys, tmp_path):
    """--task JSON applies to every row; a task column overrides it row by row."""
    angles = random_postures(3, seed=11)
    task_file = tmp_path / 'task.json'
    task_file.write_text(json.dumps({'load_kg': 12.0, 'legs': 'sitting', 'coupling': 2}))
    path = posture_file(tmp_path / 'p.csv', angles,
                        {'load_kg': ['0', '4.5', '11'], 'shock': ['No', 'YES', 'true']})
    output = tmp_path / 'o.csv'
    assert run(capsys, 'assess', path, '--task', str(task_file), '-o', str(output))[0] == 0
    task = TaskParameters(load_kg=np.array([0.0, 4.5, 11.0]), legs='sitting', coupling=2,
                          shock=np.array([False, True, True]))
    scores = read_scores(output)
    assert [int(r['rula']) for r in scores] == rula(angles, task).score.tolist()
    assert [int(r['reba']) for r in scores] == reba(angles, task).score.tolist()
    assert [int(r['reba_right_coupling']) for r in scores] == [2, 2, 2]
    assert [int(r['reba_right_load']) for r in scores] == [0, 1, 3]


@pytest.mark.parametrize('content, words', [
    ('{"load_kg": -1}', 'load_kg'), ('{"weight": 3}', 'unknown task parameters'),
    ('[1, 2]', 'JSON object'), ('{"load_kg": ', 'not valid JSON')])
def test_bad_task_file(capsys, tmp_path, good_file, content, words):
    """A bad --task file is exit 2 naming the file."""
    task_file = tmp_path / 'task.json'
    task_file.write_text(content)
    status, _, err = run(capsys, 'assess', good_file, '--task', str(task_file))
    assert status == 2 and str(task_file) in err and words in err


def test_thresholds_file(capsys, tmp_path, good_file):
    """--thresholds changes the flags; a bad thresholds file is exit 2 naming it."""
    angles = np.zeros((1, 22))
    angles[0, CANONICAL_JOINTS.index('right_shoulder_abduction')] = 40.0
    path = posture_file(tmp_path / 'one.csv', angles)
    thresholds = tmp_path / 'thresholds.json'
    thresholds.write_text('{"abduction_deg": 45}')
    assert run(capsys, 'assess', path, '-o', str(tmp_path / 'a.csv'))[0] == 0
    assert run(capsys, 'assess', path, '--thresholds', str(thresholds),
               '-o', str(tmp_path / 'b.csv'))[0] == 0
    default = read_scores(tmp_path / 'a.csv')[0]['rula_right_upper_arm']
    raised = read_scores(tmp_path / 'b.csv')[0]['rula_right_upper_arm']
    assert (int(default), int(raised)) == (
        int(rula(angles).right.upper_arm[0]),
        int(rula(angles, thresholds=Thresholds(abduction_deg=45)).right.upper_arm[0]))
    assert int(default) == int(raised) + 1
    thresholds.write_text('{"abduction": 45}')
    status, _, err = run(capsys, 'assess', path, '--thresholds', str(thresholds))
    assert status == 2 and str(thresholds) in err and 'unknown thresholds' in err


def test_vectorized_cli_equals_row_by_row_scoring(capsys, tmp_path):
    """Every output column equals rula()/reba() called on one posture at a time."""
    rng = np.random.default_rng(13)
    count = 60
    angles = random_postures(count, seed=13)
    columns = {
        'load_kg': rng.choice([0.0, 1.5, 2.0, 7.0, 10.0, 10.5, 25.0], count),
        'load_mode': rng.choice(['intermittent', 'static', 'repeated'], count),
        'legs': rng.choice(['bilateral', 'walking', 'sitting', 'unilateral'], count),
        'coupling': rng.integers(0, 4, count),
        'force_rule': rng.choice(['worksheet', 'paper'], count),
    }
    for name in ('shoulder_raised', 'arm_supported', 'shock', 'legs_supported',
                 'trunk_supported', 'muscle_use', 'activity_static', 'activity_repeated',
                 'activity_rapid'):
        columns[name] = rng.choice([True, False], count)
    path = posture_file(tmp_path / 'p.csv', angles,
                        {name: [str(v).lower() for v in values]
                         for name, values in columns.items()})
    output = tmp_path / 'o.json'
    assert run(capsys, 'assess', path, '--format', 'json', '-o', str(output))[0] == 0
    postures = json.loads(output.read_text())['postures']
    assert len(postures) == count
    for i, record in enumerate(postures):
        task = TaskParameters(**{name: values[i].item() for name, values in columns.items()})
        results = {'rula': rula(angles[i], task), 'reba': reba(angles[i], task)}
        assert record['row'] == i + 1
        for name in ('rula', 'reba'):
            result = results[name]
            assert record[name] == int(result.score)
            assert record[f'{name}_right'] == int(result.right.score)
            assert record[f'{name}_left'] == int(result.left.score)
        assert record['rula_action_level'] == int(results['rula'].action_level)
        assert record['reba_risk_level'] == int(results['reba'].risk_level)
        for column, name, side, part in PART_COLUMNS:
            assert record[column] == int(getattr(results[name].side(side), part)), column


def test_json_and_csv_carry_the_same_scores(capsys, tmp_path, good_file):
    """--format json holds the CSV's columns as numbers, with the thresholds used."""
    assert run(capsys, 'assess', good_file, '-o', str(tmp_path / 'o.csv'))[0] == 0
    status, out, _ = run(capsys, 'assess', good_file, '--format', 'json')
    assert status == 0
    document = json.loads(out)
    assert document['thresholds'] == Thresholds().as_dict()
    as_text = [{k: str(v) for k, v in r.items()} for r in document['postures']]
    assert as_text == read_scores(tmp_path / 'o.csv')
    assert document['postures'][0]['rula_action'] in (
        'acceptable', 'investigate further', 'investigate and change soon',
        'investigate and change now')


def test_csv_to_stdout_and_summary_on_stderr(capsys, good_file):
    """Default output is CSV on stdout; the summary (levels, worst rows) goes to stderr."""
    status, out, err = run(capsys, 'assess', good_file)
    assert status == 0
    rows = list(csv.DictReader(out.splitlines()))
    assert [r['id'] for r in rows] == ['p0', 'p1', 'p2', 'p3', 'p4']
    assert 'scored 5 postures' in err and 'RULA action levels' in err
    assert 'REBA risk levels' in err
    worst = sorted(rows, key=lambda r: (-int(r['rula']), -int(r['reba']), int(r['row'])))[0]
    worst_line = err.split('worst 5 postures (by RULA, then REBA):\n')[1].splitlines()[0]
    assert f'row {worst["row"]} ({worst["id"]}): RULA {worst["rula"]}' in worst_line


def test_demo_scores_the_sample_like_assess(capsys, tmp_path):
    """``demo`` prints a table of every sample posture; its scores equal direct scoring."""
    status, out, err = run(capsys, 'demo')
    assert status == 0
    for posture in SAMPLE_POSTURES:
        assert posture.name in out
    assert f'scored {len(SAMPLE_POSTURES)} postures' in err
    sample = tmp_path / 'sample.csv'
    assert run(capsys, 'demo', '--write-sample', str(sample))[0] == 0
    assert run(capsys, 'assess', str(sample), '-o', str(tmp_path / 'a.csv'))[0] == 0
    assert run(capsys, 'demo', '--format', 'csv', '-o', str(tmp_path / 'd.csv'))[0] == 0
    demo = read_scores(tmp_path / 'd.csv')
    assert demo == read_scores(tmp_path / 'a.csv')
    angles = sample_angles_deg()
    for record, posture, posture_angles in zip(demo, SAMPLE_POSTURES, angles):
        task = TaskParameters.from_mapping(posture.task)
        assert record['id'] == posture.name
        assert int(record['rula']) == int(rula(posture_angles, task).score)
        assert int(record['reba']) == int(reba(posture_angles, task).score)


def test_version_help_and_interrupt(capsys, monkeypatch, good_file):
    """--version, a descriptive --help, and exit 130 on Ctrl-C."""
    status, out, _ = run(capsys, '--version')
    assert status == 0 and out.strip() == f'dula-deba {__version__}'
    status, out, _ = run(capsys, 'assess', '--help')
    assert status == 0
    for words in ('--radians', '--neutral', '--task', '--lenient', '--thresholds',
                  'human model', 'exit status'):
        assert words in out
    assert run(capsys, 'assess')[0] == 2

    def interrupt(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr('dula_deba_ros.commands.assess.read_posture_csv', interrupt)
    assert run(capsys, 'assess', good_file)[0] == 130


@pytest.mark.parametrize('flags', [[], ['-OO']], ids=['plain', 'without-docstrings'])
def test_command_runs_as_a_process(tmp_path, good_file, ros_env, flags):
    """The module runs as a process with the documented exit status and error line.

    Also under ``python -OO``, which strips the docstrings the commands' help is taken from.
    """
    _set_cell(good_file, 2, 'neck_flexion', 'oops')
    output = tmp_path / 'o.csv'
    done = subprocess.run([sys.executable, *flags, '-m', 'dula_deba_ros.cli', 'assess',
                           good_file, '-o', str(output)], capture_output=True, text=True,
                          env=ros_env, timeout=60)
    assert done.returncode == 2
    assert done.stderr.strip() == (f'dula-deba: error: {good_file}, row 2, column '
                                   "'neck_flexion': not a number: 'oops'")
    assert not output.exists()
