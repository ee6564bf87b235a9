"""MVNX reader: the real kicking recording, a synthetic version 4 file, and bad files."""
import pathlib
import re
import tracemalloc
from xml.etree import ElementTree

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dula_deba_ros.ergonomics.joints import DEFAULT_RANGE_OF_MOTION_DEG, JOINT_INDEX, RangeOfMotion
from dula_deba_ros.exceptions import ConfigError, InputFileError
from dula_deba_ros.inputs.mvnx.reader import iter_mvnx_frames, read_mvnx

REPO_ROOT = pathlib.Path(__file__).resolve().parents[1]
KICKING = REPO_ROOT / '..' / 'shared' / 'data' / 'xsens' / 'kicking-003.mvnx'
NS = '{http://www.xsens.com/mvn/mvnx}'

SEGMENTS = (
    'Pelvis', 'L5', 'L3', 'T12', 'T8', 'Neck', 'Head', 'RightShoulder', 'RightUpperArm',
    'RightForeArm', 'RightHand', 'LeftShoulder', 'LeftUpperArm', 'LeftForeArm', 'LeftHand',
    'RightUpperLeg', 'RightLowerLeg', 'RightFoot', 'RightToe', 'LeftUpperLeg', 'LeftLowerLeg',
    'LeftFoot', 'LeftToe')
JOINTS_V4 = (
    'jL5S1', 'jL4L3', 'jL1T12', 'jT9T8', 'jT1C7', 'jC1Head', 'jRightT4Shoulder',
    'jRightShoulder', 'jRightElbow', 'jRightWrist', 'jLeftT4Shoulder', 'jLeftShoulder',
    'jLeftElbow', 'jLeftWrist', 'jRightHip', 'jRightKnee', 'jRightAnkle', 'jRightBallFoot',
    'jLeftHip', 'jLeftKnee', 'jLeftAnkle', 'jLeftBallFoot')
# Segment origins of a body standing in the neutral posture (metres, MVN order): limbs hang.
NEUTRAL_POSITIONS = {
    'Pelvis': (0, 0, 0.9), 'L5': (0, 0, 1.0), 'L3': (0, 0, 1.1), 'T12': (0, 0, 1.2),
    'T8': (0, 0, 1.3), 'Neck': (0, 0, 1.45), 'Head': (0, 0, 1.55),
    'RightShoulder': (0, -0.03, 1.4), 'RightUpperArm': (0, -0.18, 1.4),
    'RightForeArm': (0, -0.18, 1.1), 'RightHand': (0, -0.18, 0.85),
    'LeftShoulder': (0, 0.03, 1.4), 'LeftUpperArm': (0, 0.18, 1.4),
    'LeftForeArm': (0, 0.18, 1.1), 'LeftHand': (0, 0.18, 0.85),
    'RightUpperLeg': (0, -0.08, 0.9), 'RightLowerLeg': (0, -0.08, 0.5),
    'RightFoot': (0, -0.08, 0.1), 'RightToe': (0.14, -0.08, 0.0),
    'LeftUpperLeg': (0, 0.08, 0.9), 'LeftLowerLeg': (0, 0.08, 0.5),
    'LeftFoot': (0, 0.08, 0.1), 'LeftToe': (0.14, 0.08, 0.0)}
# MVN's forearm and hand frames are the palm forward at identity (mvn_body.SEGMENT_OFFSETS):
# these quarter turns about z are the neutral posture's palms facing the thighs.
NEUTRAL_QUATS = {'RightForeArm': (0.5 ** 0.5, 0, 0, 0.5 ** 0.5),
                 'RightHand': (0.5 ** 0.5, 0, 0, 0.5 ** 0.5),
                 'LeftForeArm': (0.5 ** 0.5, 0, 0, -(0.5 ** 0.5)),
                 'LeftHand': (0.5 ** 0.5, 0, 0, -(0.5 ** 0.5))}


@pytest.fixture(scope='module')
def kicking():
    """The real recording, read once with the default references."""
    return read_mvnx(KICKING)


def quat_mul(a, b):
    """Hamilton product of quaternions (w, x, y, z)."""
    w1, v1, w2, v2 = a[0], np.asarray(a[1:]), b[0], np.asarray(b[1:])
    return np.concatenate([[w1 * w2 - v1 @ v2], w1 * v2 + w2 * v1 + np.cross(v1, v2)])


def axis_quat(axis, angle_deg):
    """Quaternion (w, x, y, z) of a rotation about a unit axis."""
    half = np.deg2rad(angle_deg) / 2
    return np.concatenate([[np.cos(half)], np.sin(half) * np.asarray(axis, float)])


def frame_xml(quats=None, positions=None, *, time='0', position_text=None, orientation=True,
              joints=JOINTS_V4):
    """One version-4 data frame: segment label to quaternion and to origin, else neutral."""
    quats = {**NEUTRAL_QUATS, **(quats or {})}
    positions = {**NEUTRAL_POSITIONS, **(positions or {})}
    if position_text is None:
        position_text = ' '.join(f'{v:.9f}' for s in SEGMENTS for v in positions[s])
    parts = [f'<frame time="{time}" index="0" tc="" ms="1000" type="normal">']
    if orientation:
        parts.append('<orientation>' + ' '.join(
            f'{v:.12f}' for s in SEGMENTS for v in quats.get(s, (1, 0, 0, 0))) + '</orientation>')
    parts += [f'<position>{position_text}</position>',
              '<jointAngle>' + ' '.join(['0'] * 3 * len(joints)) + '</jointAngle>',
              '<jointAngleErgo>0 0 0</jointAngleErgo>',
              '<footContacts>1 1 1 1</footContacts></frame>']
    return ''.join(parts)


def write_mvnx(path, frames, *, joints=JOINTS_V4, namespace=True, with_joints=True,
               segments=SEGMENTS):
    """Write a version-4 MVNX file: three calibration frames, then ``frames`` (XML strings)."""
    xmlns = ' xmlns="http://www.xsens.com/mvn/mvnx"' if namespace else ''
    segments = ''.join(f'<segment label="{s}" id="{i + 1}"/>' for i, s in enumerate(segments))
    joint_list = ''.join(f'<joint label="{j}"><connector1/></joint>' for j in joints)
    calibration = ''.join(f'<frame time="0" index="" tc="" ms="" type="{kind}">'
                          f'<orientation>1 0 0 0</orientation></frame>'
                          for kind in ('identity', 'tpose', 'tpose-isb'))
    path.write_text(
        f'<?xml version="1.0" encoding="UTF-8"?>\n<mvnx version="4"{xmlns}>\n'
        '<mvn version="2022.0.0" build="1"/><comment/>\n'
        '<subject label="synthetic" frameRate="60" segmentCount="23" configuration="FullBody">\n'
        f'<segments>{segments}</segments>\n'
        + (f'<joints>{joint_list}</joints>\n' if with_joints else '')
        + '<ergonomicJointAngles><ergonomicJointAngle label="T8_Head"/></ergonomicJointAngles>\n'
        f'<frames segmentCount="23" jointCount="{len(joints)}">{calibration}\n'
        + '\n'.join(frames) + '\n</frames></subject><securityCode code="0"/></mvnx>\n',
        encoding='utf-8')
    return path


def test_reads_the_real_recording(kicking):
    """540 data frames at 240 Hz; the 2 calibration frames of the 542 are skipped."""
    data = KICKING.read_bytes()
    assert len(re.findall(rb'<frame ', data)) == 542
    n_normal = len(re.findall(rb'<frame [^>]*type="normal"', data))
    assert n_normal == 540
    assert kicking.angles_deg.shape == (n_normal, 22)
    assert kicking.segment_positions_m.shape == (n_normal, 23, 3)
    assert kicking.segment_quats_wxyz.shape == (n_normal, 23, 4)
    header = kicking.header
    assert header.frame_rate_hz == 240.0 and header.version == '3'
    assert header.subject == 'My MVN System'
    assert header.joint_names[0] == 'jL5S1' and header.joint_names[6] == 'jRightC7Shoulder'
    np.testing.assert_array_equal(kicking.frame_index, np.arange(n_normal))
    assert kicking.time_s[0] == 0.0 and np.all(np.diff(kicking.time_s) > 0)
    # ``time`` is whole milliseconds of a 240 Hz clock.
    np.testing.assert_allclose(kicking.time_s, np.arange(n_normal) / 240.0, atol=1e-3)
    assert header.source.endswith('kicking-003.mvnx') and kicking.start == 0


def test_kicking_knee_flexes_and_standing_is_neutral(kicking):
    """The right (kicking) knee flexes past 60 degrees; the first 0.1 s, standing, is neutral.

    The relaxed arms hang 10-18 degrees flexed at the elbow (the segments' included angle).
    """
    a = kicking.angles_deg
    assert a[:, JOINT_INDEX['right_knee_flexion']].max() > 60
    assert a[:, JOINT_INDEX['left_knee_flexion']].max() < 60
    standing = a[:24]
    limits = {'trunk_flexion': 10, 'trunk_lateral_bend': 10, 'neck_flexion': 15}
    for side in ('right', 'left'):
        limits.update({f'{side}_{j}': 15 for j in (
            'shoulder_flexion', 'shoulder_abduction', 'elbow_flexion', 'forearm_pronation',
            'wrist_flexion', 'wrist_deviation', 'knee_flexion')})
        limits[f'{side}_elbow_flexion'] = 20
    for joint, limit in limits.items():
        assert np.abs(standing[:, JOINT_INDEX[joint]]).max() < limit, joint


def test_pelvis_reference_misses_the_pelvis_tilt(kicking):
    """Trunk vs pelvis reads ~12 degrees when standing, vs ~2 vertical; the twist is shared."""
    pelvis = read_mvnx(KICKING, trunk_reference='pelvis')
    flexion = JOINT_INDEX['trunk_flexion']
    assert pelvis.angles_deg[:24, flexion].mean() > kicking.angles_deg[:24, flexion].mean() + 5
    rotation = JOINT_INDEX['trunk_rotation']
    np.testing.assert_array_equal(pelvis.angles_deg[:, rotation], kicking.angles_deg[:, rotation])


def test_shoulder_segment_reference_changes_only_the_shoulders(kicking):
    """Against MVN's shoulder segment the shoulder angles move (it sits abducted), no others."""
    segment = read_mvnx(KICKING, shoulder_reference='shoulder_segment')
    shoulders = [JOINT_INDEX[f'{side}_shoulder_{name}'] for side in ('right', 'left')
                 for name in ('flexion', 'abduction', 'rotation')]
    others = [i for i in range(22) if i not in shoulders]
    np.testing.assert_array_equal(segment.angles_deg[:, others], kicking.angles_deg[:, others])
    change = np.abs(segment.angles_deg[:, shoulders] - kicking.angles_deg[:, shoulders])
    assert change[:, [1, 4]].mean() > 3  # abduction vs the shoulder segment, not vs T8


def segment_orientations(path, names):
    """Global orientations of segments, one scipy Rotation (n_frames,) per name."""
    root = ElementTree.parse(path).getroot()
    labels = [s.get('label') for s in root.iter(NS + 'segment')]
    quats = np.array([f.find(NS + 'orientation').text.split() for f in root.iter(NS + 'frame')
                      if f.get('type') == 'normal'], dtype=float).reshape(-1, len(labels), 4)
    return {n: Rotation.from_quat(quats[:, labels.index(n)], scalar_first=True) for n in names}


def test_angles_agree_with_the_segment_orientations(kicking):
    """Humerus swing vs T8 (ISB Z-X-Y of the orientations) and T8 vs gravity, from scipy.

    The swing (flexion, abduction) of a Z-X-Y decomposition is where the segment's long axis
    points, so the orientations and the origins (forearm - upper arm) agree on it.
    """
    rot = segment_orientations(KICKING, ('T8', 'RightUpperArm', 'LeftUpperArm'))
    # Segment axes (x forward, y left, z up) to ISB axes (x forward, y up, z right).
    to_isb = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])
    for side, mirror in (('right', np.eye(3)), ('left', np.diag([1.0, 1, -1]))):
        relative = (rot['T8'].inv() * rot[f'{side.capitalize()}UpperArm']).as_matrix()
        isb = mirror @ to_isb @ relative @ to_isb.T @ mirror
        z, x, _ = Rotation.from_matrix(isb).as_euler('ZXY', degrees=True).T
        for name, value in {'flexion': z, 'abduction': -x}.items():
            np.testing.assert_allclose(
                kicking.angles_deg[:, JOINT_INDEX[f'{side}_shoulder_{name}']], value, atol=0.05)
    up_in_t8 = rot['T8'].inv().apply([0.0, 0.0, 1.0])
    up_x, up_y, up_z = up_in_t8.T
    forward_tilt = np.degrees(np.arctan2(-up_x, np.hypot(up_y, up_z)))
    np.testing.assert_allclose(kicking.angles_deg[:, JOINT_INDEX['trunk_flexion']], forward_tilt,
                               atol=1e-6)


def rotated_chain(positions, labels, pivot, quat):
    """``positions`` with the origins of ``labels`` turned by ``quat`` about ``pivot``'s."""
    turn = Rotation.from_quat(quat, scalar_first=True)
    centre = np.asarray(positions[pivot], float)
    out = dict(positions)
    for label in labels:
        out[label] = tuple(centre + turn.apply(np.asarray(positions[label], float) - centre))
    return out


def test_synthetic_version_4_maps_known_poses(tmp_path):
    """Known segment poses through the file: trunk tilt, a flexed knee and elbow, a turned head."""
    heading = axis_quat([0, 0, 1], 70)
    pitched = quat_mul(heading, axis_quat([0, 1, 0], 30))
    rolled = quat_mul(heading, axis_quat([1, 0, 0], 20))
    knee = axis_quat([0, 1, 0], 45)  # the shank swings back
    legs = rotated_chain(NEUTRAL_POSITIONS, ('RightFoot', 'RightToe'), 'RightLowerLeg', knee)
    elbow = axis_quat([0, 1, 0], -80)  # the forearm swings forward and up
    arm = rotated_chain(legs, ('RightHand',), 'RightForeArm', elbow)
    quats = {'RightLowerLeg': knee, 'RightFoot': knee,
             'RightForeArm': quat_mul(elbow, NEUTRAL_QUATS['RightForeArm']),
             'RightHand': quat_mul(elbow, NEUTRAL_QUATS['RightHand']),
             'Head': axis_quat([0, 0, 1], 20)}
    path = write_mvnx(tmp_path / 'v4.mvnx', [
        frame_xml(time='0'), frame_xml(quats, arm, time='17'),
        frame_xml({'T8': pitched, 'Pelvis': heading}, time='33'),
        frame_xml({'T8': rolled, 'Pelvis': heading}, time='50'),
        frame_xml({'T8': axis_quat([0, 0, 1], 30)}, time='67')])
    rec = read_mvnx(path)
    header = rec.header
    assert header.version == '4' and header.frame_rate_hz == 60.0
    assert header.subject == 'synthetic' and header.joint_names == JOINTS_V4
    np.testing.assert_allclose(rec.time_s, [0.0, 0.017, 0.033, 0.05, 0.067])
    np.testing.assert_allclose(rec.angles_deg[0], 0.0, atol=1e-6)
    expected = {'right_knee_flexion': 45, 'right_elbow_flexion': 80, 'neck_rotation': 20,
                'right_forearm_pronation': 0, 'right_wrist_flexion': 0,
                'right_shoulder_rotation': 0, 'left_knee_flexion': 0}
    for joint, value in expected.items():
        assert rec.angles_deg[1, JOINT_INDEX[joint]] == pytest.approx(value, abs=1e-6), joint
    assert rec.angles_deg[2, JOINT_INDEX['trunk_flexion']] == pytest.approx(30, abs=1e-6)
    assert rec.angles_deg[2, JOINT_INDEX['trunk_lateral_bend']] == pytest.approx(0, abs=1e-6)
    assert rec.angles_deg[3, JOINT_INDEX['trunk_lateral_bend']] == pytest.approx(20, abs=1e-6)
    assert rec.angles_deg[3, JOINT_INDEX['trunk_flexion']] == pytest.approx(0, abs=1e-6)
    pelvis = read_mvnx(path, trunk_reference='pelvis')
    # The pelvis turned to the same heading: vs the pelvis too the trunk is pitched, not twisted.
    assert pelvis.angles_deg[2, JOINT_INDEX['trunk_flexion']] == pytest.approx(30, abs=1e-6)
    assert rec.angles_deg[2, JOINT_INDEX['trunk_rotation']] == pytest.approx(0, abs=1e-6)
    # Turned to the left vs the pelvis: a trunk twist, + to the left.
    assert rec.angles_deg[4, JOINT_INDEX['trunk_rotation']] == pytest.approx(30, abs=1e-6)
    assert rec.angles_deg[4, JOINT_INDEX['trunk_flexion']] == pytest.approx(0, abs=1e-6)


def test_without_namespace_and_with_ms_times(tmp_path):
    """A namespace-less file reads alike; without ``time``, ``ms`` gives the clock."""
    knee = axis_quat([0, 1, 0], 30)
    legs = rotated_chain(NEUTRAL_POSITIONS, ('RightFoot', 'RightToe'), 'RightLowerLeg', knee)
    frames = [frame_xml(time='0'), frame_xml({'RightLowerLeg': knee}, legs, time='0')]
    frames = [f.replace('time="0" ', '').replace('ms="1000"', f'ms="{1000 + 16 * i}"')
              for i, f in enumerate(frames)]
    rec = read_mvnx(write_mvnx(tmp_path / 'plain.mvnx', frames, namespace=False))
    np.testing.assert_allclose(rec.time_s, [0.0, 0.016])
    assert rec.angles_deg[1, JOINT_INDEX['right_knee_flexion']] == pytest.approx(30)


def test_streaming_chunks_equal_the_whole_read(kicking):
    """Chunks of 100 frames, in order, concatenate to what read_mvnx returns."""
    chunks = list(iter_mvnx_frames(KICKING, chunk_size=100))
    assert [len(c.time_s) for c in chunks] == [100] * 5 + [40]
    assert [c.start for c in chunks] == [0, 100, 200, 300, 400, 500]
    np.testing.assert_array_equal(np.concatenate([c.angles_deg for c in chunks]),
                                  kicking.angles_deg)


def test_streaming_memory_does_not_grow_with_length(tmp_path):
    """Peak memory while streaming a file stays flat with its length, far below its size."""
    peaks, sizes = [], []
    for frames in (800, 3200):
        path = write_mvnx(tmp_path / f'long{frames}.mvnx',
                          [frame_xml(time=str(i)) for i in range(frames)])
        list(iter_mvnx_frames(path, chunk_size=50))  # imports and caches: not the streaming's
        tracemalloc.start()
        try:
            n_frames = sum(len(c.time_s) for c in iter_mvnx_frames(path, chunk_size=50))
            _, peak = tracemalloc.get_traced_memory()
        finally:
            tracemalloc.stop()
        assert n_frames == frames
        peaks.append(peak)
        sizes.append(path.stat().st_size)
    # The read buffer is a 16th of the file up to 4 MB; the rest is one chunk's. Kept frames
    # would take more than the file (1.4 times its size).
    assert peaks[1] < sizes[1] / 5, (peaks, sizes)
    assert peaks[1] - peaks[0] < (sizes[1] - sizes[0]) / 5, (peaks, sizes)


def test_outside_range_of_motion_is_reported_not_clipped(kicking):
    """Real data exceeds the default ranges: the reader keeps it, the range says where."""
    mask = RangeOfMotion.default().violations(kicking.angles_deg)
    wrist = kicking.angles_deg[:, JOINT_INDEX['right_wrist_deviation']]
    lower, upper = DEFAULT_RANGE_OF_MOTION_DEG['right_wrist_deviation']
    assert wrist.min() < lower
    assert mask[:, JOINT_INDEX['right_wrist_deviation']].sum() == np.count_nonzero(
        (wrist > upper) | (wrist < lower))
    assert mask.shape == kicking.angles_deg.shape


def test_truncated_file_names_the_line_and_keeps_earlier_frames(tmp_path):
    """Half of the real file: the frames before the cut are yielded, then the error."""
    data = KICKING.read_bytes()
    path = tmp_path / 'half.mvnx'
    path.write_bytes(data[:len(data) // 2])
    with pytest.raises(InputFileError, match=r'half\.mvnx: truncated XML at line \d+'):
        read_mvnx(path)
    seen = []
    with pytest.raises(InputFileError, match='truncated'):
        for chunk in iter_mvnx_frames(path, chunk_size=100):
            seen.append(chunk)
    assert sum(len(c.time_s) for c in seen) > 200


@pytest.mark.parametrize('frames, kwargs, message', [
    ([frame_xml(), frame_xml(position_text=' '.join(['0'] * 63))], {},
     r'frame 1: <position> has 63 values, expected 69'),
    ([frame_xml(position_text='abc' + ' 0' * 68)], {}, r"frame 0: <position> value 'abc' is not"),
    ([frame_xml(), frame_xml().replace('<position>', '<positionX>').replace(
        '</position>', '</positionX>')], {}, r'frame 1: missing <position>'),
    ([frame_xml(orientation=False)], {}, r'frame 0: missing <orientation>'),
    ([frame_xml(position_text='nan' + ' 0' * 68)], {}, r'frame 0: <position> has a non-finite'),
    ([frame_xml()], {'segments': SEGMENTS[:16] + SEGMENTS[17:]},
     r"<segments> lacks \['RightLowerLeg'\]"),
    ([frame_xml().replace('</frame>', '</framez>')], {}, r'malformed XML at line \d+'),
])
def test_malformed_files_name_the_frame_or_element(tmp_path, frames, kwargs, message):
    """Each bad file gets an InputFileError naming the file and the frame or element."""
    path = write_mvnx(tmp_path / 'bad.mvnx', frames, **kwargs)
    with pytest.raises(InputFileError, match=r'bad\.mvnx: ' + message):
        read_mvnx(path)


def test_other_bad_inputs(tmp_path):
    """Missing file, wrong root, no data frames, bad options, unusable segment poses."""
    with pytest.raises(InputFileError, match='cannot open'):
        read_mvnx(tmp_path / 'nope.mvnx')
    (tmp_path / 'x.mvnx').write_text('<bvh><frames/></bvh>')
    with pytest.raises(InputFileError, match='root element is <bvh>, expected <mvnx>'):
        read_mvnx(tmp_path / 'x.mvnx')
    with pytest.raises(InputFileError, match='no data frames'):
        read_mvnx(write_mvnx(tmp_path / 'empty.mvnx', []))
    with pytest.raises(ConfigError, match='trunk_reference'):
        read_mvnx(KICKING, trunk_reference='sternum')
    with pytest.raises(ConfigError, match='shoulder_reference'):
        read_mvnx(KICKING, shoulder_reference='clavicle')
    # A zeroed quaternion, coincident origins: the frames before are yielded, then the error.
    bad = [frame_xml(time='0'), frame_xml(time='1'), frame_xml({'RightForeArm': (0, 0, 0, 0)},
                                                               time='2')]
    seen = []
    with pytest.raises(InputFileError, match=r'zero\.mvnx: data frame 2: segment RightForeArm '
                       r'\(id 10\): zero-norm quaternion'):
        seen.extend(iter_mvnx_frames(write_mvnx(tmp_path / 'zero.mvnx', bad), chunk_size=8))
    assert [len(c.time_s) for c in seen] == [2]
    same = [frame_xml(positions={'RightHand': NEUTRAL_POSITIONS['RightForeArm']})]
    with pytest.raises(InputFileError, match=r'data frame 0: segment RightForeArm \(id 10\): '
                       'origin coincides'):
        read_mvnx(write_mvnx(tmp_path / 'same.mvnx', same))
