"""3D keypoints to canonical joints: layouts, segment geometry, angles, bad input, CSV files.

The skeletons are built in code (``keypoint_skeleton``) from known postures by forward
kinematics, for every layout and at arbitrary headings.
"""
import csv
import io
import json
import sys

from keypoint_skeleton import geometry_from_keypoints, keypoints
import numpy as np
import pytest

from dula_deba_ros import cli
from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS, JOINT_INDEX
from dula_deba_ros.exceptions import ConfigError, InputFileError, JointError, KeypointError
from dula_deba_ros.inputs.keypoints.angles import keypoint_angles_deg, KeypointOptions
from dula_deba_ros.inputs.keypoints.files import iter_keypoint_rows, read_keypoint_file
from dula_deba_ros.inputs.keypoints.geometry import plan_for, UP_AXES
from dula_deba_ros.inputs.keypoints.layouts import LAYOUTS
from dula_deba_ros.inputs.sources import iter_recording, SourceOptions

HAND = ('forearm_pronation', 'wrist_flexion', 'wrist_deviation')
HAND_JOINTS = tuple(f'{side}_{j}' for side in ('right', 'left') for j in HAND)
UNDETERMINED = {
    'mediapipe33': (), 'kinect32': (), 'coco17': HAND_JOINTS, 'h36m17': HAND_JOINTS,
    'xsens23': ('neck_rotation',) + HAND_JOINTS}

# Postures with one known answer each (degrees): every joint on its own, and the arm's
# hinge, pronation and wrist together.
CASES = [
    {'trunk_flexion': 35.0}, {'trunk_flexion': -15.0}, {'trunk_rotation': 25.0},
    {'neck_flexion': 30.0}, {'neck_flexion': -20.0}, {'neck_rotation': -35.0},
    {'neck_flexion': 20.0, 'neck_rotation': 30.0},
    {'right_shoulder_flexion': 60.0, 'left_shoulder_flexion': 120.0},
    {'right_shoulder_flexion': -30.0, 'left_shoulder_flexion': 20.0},
    {'right_shoulder_abduction': 45.0, 'left_shoulder_abduction': 80.0},
    {'right_elbow_flexion': 90.0, 'left_elbow_flexion': 40.0},
    {'right_elbow_flexion': 80.0, 'right_shoulder_rotation': 30.0,
     'left_elbow_flexion': 70.0, 'left_shoulder_rotation': -25.0},
    {'right_shoulder_flexion': 45.0, 'right_elbow_flexion': 60.0, 'trunk_flexion': 20.0},
    {'right_knee_flexion': 65.0, 'left_knee_flexion': 20.0},
    {'right_knee_flexion': 45.0, 'left_knee_flexion': 90.0, 'hip_flexion': 30.0},
]
HAND_CASES = [
    {'right_elbow_flexion': 80.0, 'right_forearm_pronation': 50.0,
     'left_elbow_flexion': 80.0, 'left_forearm_pronation': -40.0},
    {'right_wrist_flexion': 35.0, 'left_wrist_flexion': -25.0},
    {'right_wrist_deviation': 15.0, 'left_wrist_deviation': -12.0},
    {'right_elbow_flexion': 70.0, 'right_forearm_pronation': 35.0, 'right_wrist_flexion': 25.0,
     'right_wrist_deviation': 12.0, 'left_elbow_flexion': 100.0,
     'left_forearm_pronation': -60.0, 'left_wrist_flexion': -30.0,
     'left_wrist_deviation': 20.0},
]


def expected(case: dict) -> np.ndarray:
    return np.array([case.get(name, 0.0) for name in CANONICAL_JOINTS])


def options(name: str, **kwargs) -> KeypointOptions:
    return KeypointOptions(name, neutral=UNDETERMINED[name], **kwargs)


def test_layout_orders_are_the_trackers():
    """Spot checks of the official orders, and the sizes."""
    assert {n: lay.size for n, lay in LAYOUTS.items()} == {
        'mediapipe33': 33, 'coco17': 17, 'h36m17': 17, 'kinect32': 32, 'xsens23': 23}
    mp, coco, h36m, kinect, xsens = (LAYOUTS[n].landmarks for n in (
        'mediapipe33', 'coco17', 'h36m17', 'kinect32', 'xsens23'))
    assert (mp[0], mp[11], mp[16], mp[19], mp[24], mp[32]) == (
        'nose', 'left_shoulder', 'right_wrist', 'left_index', 'right_hip', 'right_foot_index')
    assert (coco[5], coco[10], coco[16]) == ('left_shoulder', 'right_wrist', 'right_ankle')
    assert (h36m[0], h36m[3], h36m[8], h36m[10], h36m[11], h36m[16]) == (
        'hip', 'right_ankle', 'thorax', 'head', 'left_shoulder', 'right_wrist')
    assert (kinect[3], kinect[8], kinect[12], kinect[18], kinect[26], kinect[31]) == (
        'neck', 'hand_left', 'shoulder_right', 'hip_left', 'head', 'ear_right')
    assert (xsens[0], xsens[4], xsens[8], xsens[15], xsens[22]) == (
        'Pelvis', 'T8', 'RightUpperArm', 'RightUpperLeg', 'LeftToe')


@pytest.mark.parametrize('name', sorted(LAYOUTS))
def test_geometry_is_the_skeletons(name):
    """Every segment frame and axis equals the one the skeleton was built from."""
    rng = np.random.default_rng(len(name))
    for _ in range(20):
        case = {joint: rng.uniform(-40.0, 40.0) for joint in (
            'trunk_flexion', 'trunk_rotation', 'neck_flexion', 'neck_rotation')}
        for side in ('right', 'left'):
            case.update({f'{side}_{joint}': rng.uniform(0.0, 80.0) for joint in (
                'shoulder_flexion', 'shoulder_abduction', 'elbow_flexion', 'knee_flexion')})
            case.update({f'{side}_{joint}': rng.uniform(-30.0, 30.0) for joint in (
                'shoulder_rotation', 'forearm_pronation', 'wrist_flexion', 'wrist_deviation')})
        points, frames = keypoints(name, case, heading_deg=rng.uniform(-180.0, 180.0))
        geometry, determined = geometry_from_keypoints(points, name)
        np.testing.assert_allclose(geometry.trunk_frame[0], frames['trunk'], atol=1e-12)
        np.testing.assert_allclose(geometry.pelvis_frame[0], frames['pelvis'], atol=1e-12)
        if geometry.head_frame is not None:
            np.testing.assert_allclose(geometry.head_frame[0], frames['head'], atol=1e-12)
        else:
            np.testing.assert_allclose(geometry.head_axis[0], frames['head'][:, 2], atol=1e-12)
        for side in ('right', 'left'):
            limbs = getattr(geometry, side)
            for segment in ('upper_arm', 'forearm', 'thigh', 'shank'):
                np.testing.assert_allclose(getattr(limbs, f'{segment}_axis')[0],
                                           frames[f'{side}_{segment}_axis'], atol=1e-12)
            assert (limbs.hand_frame is not None) == (name in ('mediapipe33', 'kinect32'))
            if limbs.hand_frame is not None:
                np.testing.assert_allclose(limbs.forearm_frame[0], frames[f'{side}_forearm'],
                                           atol=1e-12)
                np.testing.assert_allclose(limbs.hand_frame[0], frames[f'{side}_hand'],
                                           atol=1e-12)
    assert [CANONICAL_JOINTS[i] for i in np.flatnonzero(~determined)] == list(UNDETERMINED[name])


@pytest.mark.parametrize('name', sorted(LAYOUTS))
def test_angles_of_known_postures(name):
    """The canonical angles are the postures' at any heading; undetermined joints are 0."""
    cases = CASES + (HAND_CASES if not UNDETERMINED[name] else [])
    if name == 'xsens23':
        cases = [c for c in cases if 'neck_rotation' not in c]
    headings = np.linspace(-170.0, 170.0, len(cases))
    points = np.stack([keypoints(name, case, heading)[0] for case, heading in
                       zip(cases, headings)])
    angles = keypoint_angles_deg(points, options(name))
    want = np.stack([expected(case) for case in cases])
    for index in (JOINT_INDEX[j] for j in UNDETERMINED[name]):
        want[:, index] = 0.0
    np.testing.assert_allclose(angles, want, atol=1e-6)


def test_batched_equals_one_frame_at_a_time():
    rng = np.random.default_rng(3)
    cases = [{'right_elbow_flexion': rng.uniform(10, 120), 'trunk_flexion': rng.uniform(-10, 60),
              'left_shoulder_abduction': rng.uniform(0, 90),
              'right_forearm_pronation': rng.uniform(-50, 50)} for _ in range(12)]
    points = np.stack([keypoints('mediapipe33', c, rng.uniform(-180, 180))[0] for c in cases])
    batch = keypoint_angles_deg(points, options('mediapipe33'))
    single = np.concatenate([keypoint_angles_deg(p, options('mediapipe33')) for p in points])
    np.testing.assert_array_equal(batch, single)


@pytest.mark.parametrize('up_axis', sorted(UP_AXES))
def test_native_axes_by_up_axis(up_axis):
    """Keypoints given in a tracker's own axes (e.g. MediaPipe, y down) read with up_axis."""
    case = HAND_CASES[-1] | {'trunk_flexion': 25.0, 'neck_flexion': 15.0}
    points, _ = keypoints('mediapipe33', case, heading_deg=70.0)
    native = points @ UP_AXES[up_axis]  # the inverse rotation: native axes
    angles = keypoint_angles_deg(native, options('mediapipe33', up_axis=up_axis))
    np.testing.assert_allclose(angles[0], expected(case), atol=1e-6)
    for matrix in UP_AXES.values():
        np.testing.assert_allclose(np.linalg.det(matrix), 1.0)


def test_undetermined_joints_need_neutral():
    points, _ = keypoints('coco17', {'right_elbow_flexion': 50.0})
    with pytest.raises(JointError, match='coco17 cannot determine.*right_forearm_pronation'):
        keypoint_angles_deg(points, KeypointOptions('coco17'))
    with pytest.raises(JointError, match="cannot determine \\['neck_rotation'\\]"):
        keypoint_angles_deg(keypoints('xsens23', {})[0],
                            KeypointOptions('xsens23', neutral=HAND_JOINTS))
    assert KeypointOptions('coco17', neutral=HAND_JOINTS[:3]).undetermined == HAND_JOINTS[3:]
    angles = keypoint_angles_deg(keypoints('mediapipe33', HAND_CASES[0])[0], KeypointOptions(
        'mediapipe33', neutral=('right_elbow_flexion',)))
    assert angles[0, JOINT_INDEX['right_elbow_flexion']] == 0.0
    assert angles[0, JOINT_INDEX['left_elbow_flexion']] == pytest.approx(80.0)


def test_bad_configuration():
    with pytest.raises(ConfigError, match="unknown keypoint layout 'openpose'"):
        KeypointOptions('openpose')
    with pytest.raises(ConfigError, match='unknown up_axis'):
        KeypointOptions('coco17', up_axis='w', neutral=HAND_JOINTS)
    with pytest.raises(JointError, match='unknown joints named neutral'):
        KeypointOptions('coco17', neutral=('elbow',))


def _frames(name, n=4):
    return np.stack([keypoints(name, {'right_elbow_flexion': 20.0 * i}, 30.0 * i)[0]
                     for i in range(n)])


def test_bad_keypoints_name_the_problem():
    mp = LAYOUTS['mediapipe33']
    points = _frames('mediapipe33')
    with pytest.raises(KeypointError, match='mediapipe33 has 33 landmarks') as error:
        keypoint_angles_deg(points[:, :32], options('mediapipe33'))
    assert error.value.kind == 'count'
    bad = points.copy()
    bad[2, mp.index('left_elbow'), 1] = np.nan
    with pytest.raises(KeypointError, match="frame 2: landmark 'left_elbow' is NaN") as error:
        keypoint_angles_deg(bad, options('mediapipe33'))
    assert (error.value.kind, error.value.frame) == ('nan', 2)
    bad = points.copy()
    bad[3, mp.index('right_wrist')] = bad[3, mp.index('right_elbow')]
    with pytest.raises(KeypointError, match="frame 3: right forearm: landmarks 'right_elbow' "
                       "and 'right_wrist' coincide") as error:
        keypoint_angles_deg(bad, options('mediapipe33'))
    assert error.value.kind == 'coincident'
    bad = points.copy()
    # The shoulders on the line through the hips' centre: the trunk has no left axis.
    shoulder, step = bad[1, mp.index('right_shoulder')], np.array([0.0, 0.0, 0.3])
    bad[1, mp.index('left_shoulder')] = shoulder + step
    bad[1, mp.index('right_hip')] = shoulder - step
    bad[1, mp.index('left_hip')] = shoulder - 2 * step
    with pytest.raises(KeypointError, match='frame 1: trunk frame: the shoulders') as error:
        keypoint_angles_deg(bad, options('mediapipe33'))
    assert error.value.kind == 'degenerate'


def test_unused_and_neutral_landmarks_may_be_nan():
    mp = LAYOUTS['mediapipe33']
    points = _frames('mediapipe33')
    good = keypoint_angles_deg(points, options('mediapipe33'))
    points[:, [mp.index(n) for n in ('left_heel', 'mouth_left', 'right_thumb')]] = np.nan
    np.testing.assert_array_equal(keypoint_angles_deg(points, options('mediapipe33')), good)
    points[:, [mp.index(n) for n in ('left_index', 'left_pinky')]] = np.nan
    left_hand = tuple(j for j in HAND_JOINTS if j.startswith('left')) + ('neck_rotation',)
    angles = keypoint_angles_deg(points, KeypointOptions('mediapipe33', neutral=left_hand))
    keep = [i for i, n in enumerate(CANONICAL_JOINTS) if n not in left_hand]
    np.testing.assert_allclose(angles[:, keep], good[:, keep], atol=1e-9)
    assert not plan_for('mediapipe33', left_hand).determined[JOINT_INDEX['neck_rotation']]


def _write_csv(path, name, points, *, extra=None, times=True, ids=True):
    landmarks = LAYOUTS[name].landmarks
    header = (['id'] if ids else []) + (['time_s'] if times else []) + [
        f'{n}_{a}' for n in landmarks for a in 'xyz']
    with open(path, 'w', newline='') as stream:
        writer = csv.writer(stream)
        writer.writerow(header + list(extra or {}))
        for i, frame in enumerate(points):
            cells = ([f'f{i}'] if ids else []) + ([f'{0.05 * i}'] if times else [])
            writer.writerow(cells + [repr(float(v)) for v in frame.ravel()]
                            + list((extra or {}).values()))
    return path


def test_keypoint_file_reads_as_recording_chunks(tmp_path):
    points = np.concatenate([_frames('coco17', 5)] * 3)
    path = _write_csv(tmp_path / 'kp.csv', 'coco17', points)
    want = keypoint_angles_deg(points, options('coco17'))
    chunks = list(iter_recording(path, SourceOptions(chunk_size=4, keypoints_layout='coco17',
                                                     neutral=HAND_JOINTS)))
    assert [c.start for c in chunks] == [0, 4, 8, 12]
    np.testing.assert_allclose(np.concatenate([c.angles_deg for c in chunks]), want,
                               atol=1e-9)
    np.testing.assert_allclose(np.concatenate([c.time_s for c in chunks]),
                               0.05 * np.arange(15))
    table = read_keypoint_file(path, options('coco17'))
    assert table.ids == tuple(f'f{i}' for i in range(15))
    assert table.rows.tolist() == list(range(1, 16))


def test_keypoint_file_errors_name_file_row_and_column(tmp_path):
    points = _frames('coco17', 3)
    opts = options('coco17')

    def error_of(path):
        with pytest.raises(InputFileError) as error:
            list(iter_keypoint_rows(path, opts))
        return error.value

    path = _write_csv(tmp_path / 'unknown.csv', 'coco17', points, extra={'wrist_q': '1'})
    error = error_of(path)
    assert (error.row, error.column) == (0, 'wrist_q') and 'unknown column' in str(error)
    text = (tmp_path / 'unknown.csv').read_text().replace(',left_knee_y', ',left_knee_q')
    (tmp_path / 'missing.csv').write_text(text)
    error = error_of(tmp_path / 'missing.csv')
    assert 'unknown column' in str(error) and error.column == 'left_knee_q'
    lines = _write_csv(tmp_path / 'ok.csv', 'coco17', points).read_text().splitlines()
    header = lines[0].split(',')
    drop = header.index('left_knee_y')
    (tmp_path / 'missing.csv').write_text('\n'.join(
        ','.join(c for i, c in enumerate(line.split(',')) if i != drop) for line in lines))
    error = error_of(tmp_path / 'missing.csv')
    assert (error.row, error.column) == (0, 'left_knee_y') and 'missing column' in str(error)
    for cell, reason in (('abc', "not a number: 'abc'"), ('', 'empty, NaN or infinite'),
                         ('nan', 'empty, NaN or infinite')):
        cells = lines[2].split(',')
        cells[header.index('right_elbow_z')] = cell
        (tmp_path / 'bad.csv').write_text('\n'.join(lines[:2] + [','.join(cells)] + lines[3:]))
        error = error_of(tmp_path / 'bad.csv')
        assert (error.row, error.column) == (2, 'right_elbow_z') and reason in str(error)
        assert str(tmp_path / 'bad.csv') in str(error)
    cells = lines[3].split(',')
    for axis in 'xyz':
        cells[header.index(f'left_knee_{axis}')] = cells[header.index(f'left_ankle_{axis}')]
    (tmp_path / 'coincident.csv').write_text('\n'.join(lines[:3] + [','.join(cells)]))
    error = error_of(tmp_path / 'coincident.csv')
    assert error.row == 3 and "left shank: landmarks 'left_knee' and 'left_ankle'" in str(error)
    (tmp_path / 'short.csv').write_text('\n'.join(lines[:2] + [lines[2].rsplit(',', 2)[0]]))
    error = error_of(tmp_path / 'short.csv')
    assert error.row == 2 and 'cells, the header has' in str(error)
    (tmp_path / 'header.csv').write_text(lines[0] + '\n')
    assert 'no frames' in str(error_of(tmp_path / 'header.csv'))
    (tmp_path / 'empty.csv').write_text('')
    assert 'empty file' in str(error_of(tmp_path / 'empty.csv'))


def test_assess_reads_keypoints_with_angles(tmp_path, monkeypatch):
    cases = [{'trunk_flexion': 40.0, 'right_elbow_flexion': 30.0}, {'left_knee_flexion': 70.0}]
    points = np.stack([keypoints('h36m17', c, 100.0)[0] for c in cases])
    path = _write_csv(tmp_path / 'h36m.csv', 'h36m17', points, times=False)
    out = io.StringIO()
    monkeypatch.setattr(sys, 'stdout', out)
    status = cli.main(['assess', str(path), '--keypoints', 'h36m17', '--angles', '--format',
                       'json', '--no-surrogates', '--neutral', ','.join(HAND_JOINTS)])
    assert status == 0
    postures = json.loads(out.getvalue())['postures']
    assert [p['id'] for p in postures] == ['f0', 'f1']
    assert postures[0]['trunk_flexion'] == pytest.approx(40.0)
    assert postures[0]['right_elbow_flexion'] == pytest.approx(30.0)
    assert postures[1]['left_knee_flexion'] == pytest.approx(70.0)
    assert postures[0]['rula'] >= postures[1]['rula']
    assert cli.main(['assess', str(path), '--keypoints', 'h36m17', '--no-surrogates']) == 2
