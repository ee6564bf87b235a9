"""``dula-deba optimize``: CSV in, optimal joints and scores out, errors with row and column."""
import csv
import functools

import numpy as np
import pytest

from dula_deba_ros.cli import main
from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS
from dula_deba_ros.kinematics.human import HumanModel, RIGHT_HAND_FRAME
from dula_deba_ros.kinematics.joint_names import canonical_to_human, HUMAN_MODEL_JOINTS

POSTURES = [
    dict(id='reach', trunk_flexion=30, neck_flexion=30, neck_rotation=20,
         right_shoulder_flexion=60, right_shoulder_abduction=40, right_elbow_flexion=45,
         right_wrist_flexion=25),
    dict(id='bench', trunk_flexion=10, neck_flexion=25, right_shoulder_flexion=30,
         right_elbow_flexion=80, right_wrist_deviation=15),
]


def write_csv(path, rows, extra=None, radians=False):
    extra = extra or [{} for _ in rows]
    names = ['id', *CANONICAL_JOINTS, *extra[0].keys()]
    with open(path, 'w', newline='') as stream:
        writer = csv.DictWriter(stream, fieldnames=names)
        writer.writeheader()
        for row, more in zip(rows, extra):
            angles = {name: row.get(name, 0.0) for name in CANONICAL_JOINTS}
            if radians:
                angles = {name: np.deg2rad(value) for name, value in angles.items()}
            writer.writerow({'id': row['id'], **angles, **more})
    return path


def read_csv(path):
    with open(path, newline='') as stream:
        return list(csv.DictReader(stream))


@functools.lru_cache(maxsize=1)
def human_model():
    return HumanModel.from_height(1.75)


def hand(angles_deg):
    placement = human_model().forward_kinematics(np.deg2rad(angles_deg), (RIGHT_HAND_FRAME,))
    return placement[RIGHT_HAND_FRAME][:3, 3]


def degrees(row):
    return np.array([float(row[name]) for name in CANONICAL_JOINTS])


def test_optimize_writes_joints_and_scores(tmp_path, capsys):
    source = write_csv(tmp_path / 'in.csv', POSTURES)
    output = tmp_path / 'out.csv'
    assert main(['optimize', str(source), '--model', 'soft', '-o', str(output)]) == 0
    rows = read_csv(output)
    assert [r['id'] for r in rows] == ['reach', 'bench']
    assert list(rows[0])[:2] == ['id', 'row']
    assert set(CANONICAL_JOINTS) <= set(rows[0])
    for row, posture in zip(rows, POSTURES):
        assert row['success'] == 'true' and row['status'] == 'optimal'
        assert int(row['score_after']) <= int(row['score_before'])
        assert float(row['hand_error_m']) <= 0.005
        start = np.array([posture.get(name, 0.0) for name in CANONICAL_JOINTS])
        assert np.linalg.norm(hand(degrees(row)) - hand(start)) <= 0.005
        assert float(row['time_s']) > 0
    assert int(rows[0]['score_after']) < int(rows[0]['score_before'])
    assert 'optimized 2 of 2' in capsys.readouterr().err


def test_targets_move_the_hand_and_blank_targets_hold_it(tmp_path):
    start = np.array([POSTURES[0].get(name, 0.0) for name in CANONICAL_JOINTS])
    target = hand(start) + [0.03, -0.02, 0.04]
    extra = [dict(zip(('target_x_m', 'target_y_m', 'target_z_m'), target)),
             dict(target_x_m='', target_y_m='', target_z_m='')]
    source = write_csv(tmp_path / 'in.csv', POSTURES, extra)
    output = tmp_path / 'out.csv'
    assert main(['optimize', str(source), '--model', 'soft', '-o', str(output)]) == 0
    rows = read_csv(output)
    assert np.linalg.norm(hand(degrees(rows[0])) - target) <= 0.005
    bench = np.array([POSTURES[1].get(name, 0.0) for name in CANONICAL_JOINTS])
    assert np.linalg.norm(hand(degrees(rows[1])) - hand(bench)) <= 0.005


def test_units_and_name_sets_of_the_input_are_kept(tmp_path):
    source = write_csv(tmp_path / 'rad.csv', POSTURES[:1], radians=True)
    output = tmp_path / 'rad_out.csv'
    assert main(['optimize', str(source), '--model', 'soft', '--radians',
                 '-o', str(output)]) == 0
    radians = np.array([float(read_csv(output)[0][n]) for n in CANONICAL_JOINTS])
    assert np.abs(radians).max() < np.pi
    model = canonical_to_human({n: np.deg2rad(POSTURES[1].get(n, 0.0))
                                for n in CANONICAL_JOINTS})
    human_csv = tmp_path / 'human.csv'
    with open(human_csv, 'w', newline='') as stream:
        writer = csv.writer(stream)
        writer.writerow(HUMAN_MODEL_JOINTS)
        writer.writerow([float(model[name]) for name in HUMAN_MODEL_JOINTS])
    output = tmp_path / 'human_out.csv'
    assert main(['optimize', str(human_csv), '--model', 'soft', '-o', str(output)]) == 0
    row = read_csv(output)[0]
    assert set(HUMAN_MODEL_JOINTS) <= set(row) and 'trunk_flexion' not in row


def test_cem_on_exact_reba(tmp_path):
    source = write_csv(tmp_path / 'in.csv', POSTURES[:1])
    output = tmp_path / 'out.csv'
    assert main(['optimize', str(source), '--model', 'reba', '--solver', 'cem',
                 '--samples', '500', '--seed', '1', '-o', str(output)]) == 0
    row = read_csv(output)[0]
    assert row['success'] == 'true'
    assert int(row['score_after']) < int(row['score_before'])
    assert float(row['objective_after']) == int(row['score_after'])


def test_an_unreachable_target_is_a_row_not_an_error(tmp_path, capsys):
    extra = [dict(target_x_m=2.0, target_y_m=0.0, target_z_m=1.0)]
    source = write_csv(tmp_path / 'in.csv', POSTURES[:1], extra)
    output = tmp_path / 'out.csv'
    assert main(['optimize', str(source), '--model', 'soft', '-o', str(output)]) == 0
    row = read_csv(output)[0]
    assert row['success'] == 'false' and row['status'] == 'infeasible_target'
    assert 'not reachable' in row['message']
    assert 'row 1: infeasible_target' in capsys.readouterr().err


@pytest.mark.parametrize('args, extra, message', [
    (['--model', 'rula'], None, 'use --solver cem'),
    (['--model', 'soft'], [dict(target_x_m='x', target_y_m=0, target_z_m=0)],
     "row 1, column 'target_x_m'"),
    (['--model', 'soft'], [dict(target_x_m=0.1, target_y_m=0.2)], 'target columns need'),
])
def test_bad_input_exits_2_with_the_reason(tmp_path, capsys, args, extra, message):
    source = write_csv(tmp_path / 'in.csv', POSTURES[:1], extra)
    output = tmp_path / 'out.csv'
    assert main(['optimize', str(source), *args, '-o', str(output)]) == 2
    assert message in capsys.readouterr().err
    assert not output.exists()
