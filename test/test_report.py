"""``dula-deba report``: the Xsens kicking recording, bags and CSV files, self-contained HTML."""
import csv
import json
import pathlib
import re

import numpy as np
import pytest

from dula_deba_ros.cli import main
from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS, JOINT_INDEX
from dula_deba_ros.ergonomics.reba import reba
from dula_deba_ros.ergonomics.rula import rula
from dula_deba_ros.ergonomics.task import TaskParameters
from dula_deba_ros.inputs.bags.files import write_joint_states
from dula_deba_ros.inputs.mvnx.reader import read_mvnx
from dula_deba_ros.kinematics.joint_names import canonical_to_human
from dula_deba_ros.report.frames_csv import FRAME_COLUMNS
from dula_deba_ros.report.score_table import PART_COLUMNS
from dula_deba_ros.surrogates.model import Surrogate

REPO_ROOT = pathlib.Path(__file__).resolve().parents[1]
KICKING = REPO_ROOT / '..' / 'shared' / 'data' / 'xsens' / 'kicking-003.mvnx'


def read_frames(folder) -> dict:
    """frames.csv as column name to a float array."""
    with open(pathlib.Path(folder) / 'frames.csv', newline='') as stream:
        rows = list(csv.reader(stream))
    return {name: np.array([float(r[i]) for r in rows[1:]]) for i, name in enumerate(rows[0])}


def header(folder) -> list:
    """The header row of frames.csv."""
    with open(pathlib.Path(folder) / 'frames.csv', newline='') as stream:
        return next(csv.reader(stream))


@pytest.fixture(scope='module')
def recording():
    """The real recording, read directly."""
    return read_mvnx(KICKING)


@pytest.fixture(scope='module')
def kicking_report(tmp_path_factory):
    """The report of the real recording, with part scores and the figures as files."""
    out = tmp_path_factory.mktemp('kicking')
    assert main(['report', str(KICKING), '-o', str(out / 'report'), '--parts',
                 '--figures', str(out / 'figures')]) == 0
    return out


def test_frames_csv_has_every_frame_and_method(kicking_report, recording):
    """One row per data frame, the documented columns, the recording's times, exact scores."""
    folder = kicking_report / 'report'
    assert header(folder) == list(FRAME_COLUMNS + PART_COLUMNS)
    frames = read_frames(folder)
    n = len(recording.time_s)
    np.testing.assert_array_equal(frames['frame'], np.arange(n))
    np.testing.assert_allclose(frames['time_s'], recording.time_s, atol=1e-6)
    exact_rula, exact_reba = rula(recording.angles_deg), reba(recording.angles_deg)
    np.testing.assert_array_equal(frames['rula'], exact_rula.score)
    np.testing.assert_array_equal(frames['rula_left'], exact_rula.left.score)
    np.testing.assert_array_equal(frames['reba_right'], exact_reba.right.score)
    np.testing.assert_array_equal(frames['reba_risk_level'], exact_reba.risk_level)
    np.testing.assert_array_equal(frames['rula_right_upper_arm'], exact_rula.right.upper_arm)
    for kind in ('dula', 'deba'):
        result = Surrogate.shipped(kind).evaluate(np.deg2rad(recording.angles_deg),
                                                  gradient=False)
        np.testing.assert_allclose(frames[f'{kind}_left'], result.left, atol=1e-4)
        np.testing.assert_allclose(frames[kind], result.value, atol=1e-4)
        np.testing.assert_array_equal(frames[f'{kind}_rounded'], result.rounded)


def test_kick_raises_the_reba_legs_score(kicking_report, recording):
    """The kick bends the right knee past 60 deg: REBA legs goes from 1 (standing) to 3."""
    frames = read_frames(kicking_report / 'report')
    knee = recording.angles_deg[:, JOINT_INDEX['right_knee_flexion']]
    other = recording.angles_deg[:, JOINT_INDEX['left_knee_flexion']]
    kick = knee > 65
    standing = np.maximum(knee, other) < 25
    assert kick.sum() > 20 and standing.sum() > 20
    legs = frames['reba_right_legs']
    # Worksheet step 3: bilateral weight bearing 1, knee flexed more than 60 deg +2.
    assert np.all(legs[kick] == 3)
    assert np.all(legs[standing] == 1)
    assert frames['reba'][kick].mean() > frames['reba'][standing].mean() + 2
    summary = json.loads((kicking_report / 'report' / 'summary.json').read_text())
    worst = summary['worst_moments']['reba'][0]
    assert worst['parts']['legs'] == 3 and worst['score'] == summary['methods']['reba']['max']
    assert knee[worst['frame']] > 60


def test_summary_levels_and_deviation_add_up(kicking_report):
    """Level shares cover every frame; the rounded surrogates match the exact scores mostly."""
    summary = json.loads((kicking_report / 'report' / 'summary.json').read_text())
    frames = read_frames(kicking_report / 'report')
    assert summary['frames'] == len(frames['frame'])
    for name in ('rula', 'reba', 'dula', 'deba'):
        levels = summary['methods'][name]['levels']
        assert sum(level['frames'] for level in levels) == summary['frames']
        assert sum(level['seconds'] for level in levels) == pytest.approx(
            summary['duration_s'], rel=0.01)
    for kind, exact in (('dula', 'rula'), ('deba', 'reba')):
        deviation = summary['methods'][kind]['deviation']['worse']
        equal = np.mean(frames[f'{kind}_rounded'] == frames[exact])
        assert deviation['exact_share'] == pytest.approx(equal)
        assert equal > 0.95
    # The knee decides REBA legs; the gradient must say to bend it less.
    deba = {j['joint']: j for j in summary['joints_to_change']['deba']['joints']}
    assert deba['right_knee_flexion']['direction'] == 'decrease'
    # The ranking averages over the frames of the two highest exact REBA scores present.
    reba = frames['reba'].astype(int)
    high = sorted({s for s in reba.tolist() if s >= reba.max() - 1})
    assert summary['joints_to_change']['deba']['high_scores'] == high and len(high) == 2


def test_html_is_self_contained(kicking_report):
    """No external src or href; the figures are inline PNGs; the sections are there."""
    page = (kicking_report / 'report' / 'report.html').read_text()
    references = re.findall(r'(?:src|href)\s*=\s*["\']?([^"\'\s>]+)', page, flags=re.I)
    assert references and all(r.startswith('data:image/png;base64,') for r in references)
    assert not re.search(r'<(script|link|iframe)\b', page, flags=re.I)
    assert not re.search(r'url\(', page)
    for title in ('Scores over time', 'Deviation of the rounded surrogates',
                  'Time in each action / risk level', 'Worst moments', 'Joints to change first'):
        assert f'>{title}<' in page
    # The page says which thresholds scored it (they are configurable): the defaults here.
    assert '>thresholds (deg)<' in page and 'trunk_upright=5, wrist_neutral=5' in page
    figures = sorted(p.name for p in (kicking_report / 'figures').iterdir())
    assert figures == [f'kicking-003_{n}.png' for n in sorted(
        ('scores', 'deviation', 'levels', 'joints', 'gradient_arrows'))]
    assert len(references) == len(figures)


def test_bag_report_equals_the_mvnx_report(tmp_path, recording):
    """A bag of the recording's joint states (canonical, then human model names) scores alike."""
    rows = slice(200, 330)
    angles_rad = np.deg2rad(recording.angles_deg[rows])
    time_s = 5.0 + recording.time_s[rows]
    write_joint_states(tmp_path / 'canonical', time_s, CANONICAL_JOINTS, angles_rad)
    human = canonical_to_human(dict(zip(CANONICAL_JOINTS, angles_rad.T)))
    write_joint_states(tmp_path / 'human.db3', time_s, list(human),
                       np.stack(list(human.values()), axis=-1), topic='mocap/joints')
    assert main(['report', str(tmp_path / 'canonical'), '-o', str(tmp_path / 'a'),
                 '--no-html', '--chunk-size', '50']) == 0
    assert main(['report', str(tmp_path / 'human.db3'), '-o', str(tmp_path / 'b'),
                 '--no-html', '--topic', 'mocap/joints']) == 0
    a, b = read_frames(tmp_path / 'a'), read_frames(tmp_path / 'b')
    exact = rula(recording.angles_deg[rows]).score
    np.testing.assert_array_equal(a['rula'], exact)
    np.testing.assert_allclose(a['time_s'], recording.time_s[rows] - recording.time_s[200],
                               atol=1e-6)
    for column in ('rula', 'reba', 'dula_rounded', 'deba_rounded', 'time_s'):
        np.testing.assert_array_equal(a[column], b[column])
    np.testing.assert_allclose(a['deba'], b['deba'], atol=2e-4)


def test_csv_report_with_time_and_task_columns(tmp_path, recording):
    """CSV rows with time_s and a per-row load: REBA's load score is 2 (> 10 kg) only there."""
    path = tmp_path / 'postures.csv'
    angles = recording.angles_deg[::10]
    load = np.where(np.arange(len(angles)) % 2 == 0, 0.0, 12.0)
    with open(path, 'w', newline='') as stream:
        writer = csv.writer(stream)
        writer.writerow(['time_s', *CANONICAL_JOINTS, 'load_kg'])
        for t, row, kg in zip(recording.time_s[::10], angles, load):
            writer.writerow([f'{t:.4f}', *(f'{v:.6f}' for v in row), kg])
    task = tmp_path / 'task.json'
    task.write_text(json.dumps({'legs': 'unilateral'}))
    assert main(['report', str(path), '-o', str(tmp_path / 'out'), '--task', str(task),
                 '--parts', '--chunk-size', '16', '--no-html']) == 0
    frames = read_frames(tmp_path / 'out')
    assert len(frames['frame']) == len(angles)
    rounded = np.round(angles, 6)
    expected = reba(rounded, TaskParameters(load_kg=load, legs='unilateral'))
    np.testing.assert_array_equal(frames['reba'], expected.score)
    assert np.all(frames['reba_right_load'][load > 0] == 2)
    assert np.all(frames['reba_right_load'][load == 0] == 0)
    np.testing.assert_allclose(frames['time_s'], recording.time_s[::10] - recording.time_s[0],
                               atol=1e-4)
    summary = json.loads((tmp_path / 'out' / 'summary.json').read_text())
    assert summary['task_columns'] == ['load_kg'] and summary['task']['legs'] == 'unilateral'


def test_neutral_joints_are_scored_at_zero(tmp_path, recording):
    """--neutral zeroes a joint present in the recording and allows one missing from a CSV."""
    path = tmp_path / 'p.csv'
    joints = [j for j in CANONICAL_JOINTS if j != 'neck_rotation']
    with open(path, 'w', newline='') as stream:
        writer = csv.writer(stream)
        writer.writerow(joints)
        for row in recording.angles_deg[:40]:
            writer.writerow([f'{row[JOINT_INDEX[j]]:.5f}' for j in joints])
    assert main(['report', str(path), '-o', str(tmp_path / 'csv'), '--no-html', '--neutral',
                 'neck_rotation,right_knee_flexion']) == 0
    angles = np.round(recording.angles_deg[:40], 5)
    angles[:, [JOINT_INDEX['neck_rotation'], JOINT_INDEX['right_knee_flexion']]] = 0
    np.testing.assert_array_equal(read_frames(tmp_path / 'csv')['reba'], reba(angles).score)
