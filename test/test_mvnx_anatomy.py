"""The MVN body adapter: anatomical angles of kicking-003 vs its segment geometry, known poses.

The segment geometry is read here with ElementTree, apart from the readers, and the expected
angles are computed from it independently of :mod:`dula_deba_ros.inputs.anatomy`.
"""
from xml.etree import ElementTree

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from test_mvnx import KICKING, NEUTRAL_POSITIONS, NS

from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS, JOINT_INDEX, RangeOfMotion
from dula_deba_ros.ergonomics.rula import rula
from dula_deba_ros.exceptions import ConfigError, JointError
from dula_deba_ros.inputs import mvn_body
from dula_deba_ros.inputs.mvnx.reader import read_mvnx

# What docs/figures.md reports for the Euler mapping of <jointAngle> (before this adapter).
OLD_FRAMES_OUTSIDE = 441


@pytest.fixture(scope='module')
def kicking():
    return read_mvnx(KICKING)


@pytest.fixture(scope='module')
def segments():
    """Label to (positions (n, 3), Rotation (n,)) of the data frames, read with ElementTree."""
    root = ElementTree.parse(KICKING).getroot()
    labels = [s.get('label') for s in root.iter(NS + 'segment')]
    frames = [f for f in root.iter(NS + 'frame') if f.get('type') == 'normal']
    positions = np.array([f.find(NS + 'position').text.split() for f in frames], float)
    quats = np.array([f.find(NS + 'orientation').text.split() for f in frames], float)
    positions = positions.reshape(len(frames), len(labels), 3)
    quats = quats.reshape(len(frames), len(labels), 4)
    return {label: (positions[:, i], Rotation.from_quat(quats[:, i], scalar_first=True))
            for i, label in enumerate(labels)}


def included_deg(a, b):
    cos = (a * b).sum(axis=1) / np.linalg.norm(a, axis=1) / np.linalg.norm(b, axis=1)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


@pytest.mark.parametrize('side', ['Right', 'Left'])
def test_elbow_and_knee_are_the_angles_between_the_segments(kicking, segments, side):
    """p95 within 2 degrees (here: to rounding) of the segment vectors' included angles."""
    def origin(name):
        return segments[side + name][0]

    elbow = included_deg(origin('ForeArm') - origin('UpperArm'),
                         origin('Hand') - origin('ForeArm'))
    knee = included_deg(origin('LowerLeg') - origin('UpperLeg'),
                        origin('Foot') - origin('LowerLeg'))
    for joint, expected in (('elbow_flexion', elbow), ('knee_flexion', knee)):
        got = kicking.angles_deg[:, JOINT_INDEX[f'{side.lower()}_{joint}']]
        assert np.percentile(np.abs(got - expected), 95) < 2.0, joint
        assert np.abs(got - expected).max() < 0.01, joint
    assert elbow.max() > 110  # the recording flexes the elbows: the test can tell


def test_forearm_across_the_body_scores_across_the_midline(kicking, segments):
    """Frame 250: the right forearm points to the left in T8's frame; RULA adds the +1."""
    frame = 250
    forearm = segments['RightHand'][0][frame] - segments['RightForeArm'][0][frame]
    in_trunk = segments['T8'][1][frame].inv().apply(forearm)
    assert in_trunk[1] > 0.5 * np.linalg.norm(in_trunk)  # toward +y, the trunk's left
    angles = kicking.angles_deg
    assert abs(angles[frame, JOINT_INDEX['right_shoulder_rotation']]) > 45
    elbow = angles[frame, JOINT_INDEX['right_elbow_flexion']]
    band = 1 if 60 <= elbow <= 100 else 2
    scores = rula(angles)
    assert scores.right.lower_arm[frame] == band + 1
    # Straight-armed standing frames: no adjustment.
    assert np.all(scores.right.lower_arm[:5] == 2)


def test_fewer_frames_outside_the_ranges_of_motion(kicking):
    """The Euler mapping put 441 of 540 frames outside (elbow > 150, ...); now no elbow is."""
    mask = RangeOfMotion.default().violations(kicking.angles_deg)
    assert np.count_nonzero(mask.any(axis=1)) < OLD_FRAMES_OUTSIDE
    elbows = [JOINT_INDEX['right_elbow_flexion'], JOINT_INDEX['left_elbow_flexion']]
    assert not mask[:, elbows].any()


def test_segment_labels_and_ids():
    """MVN order, ids 1..23; the file's <segments> list them alike."""
    assert mvn_body.N_SEGMENTS == 23 and len(set(mvn_body.SEGMENTS)) == 23
    assert mvn_body.SEGMENT_INDEX['Pelvis'] == 0 and mvn_body.SEGMENT_INDEX['T8'] == 4
    assert mvn_body.SEGMENT_INDEX['RightForeArm'] == 9 and mvn_body.SEGMENT_INDEX['LeftToe'] == 22
    root = ElementTree.parse(KICKING).getroot()
    assert tuple(s.get('label') for s in root.iter(NS + 'segment')) == mvn_body.SEGMENTS
    assert [int(s.get('id')) for s in root.iter(NS + 'segment')] == list(range(1, 24))


# A neutral body (MVN order): origins of hanging limbs; forearm and hand frames a quarter turn
# from MVN's identity (palm forward) to the palms facing the thighs.
STANDING = NEUTRAL_POSITIONS
PALM_IN = {'Right': Rotation.from_euler('z', 90, degrees=True),
           'Left': Rotation.from_euler('z', -90, degrees=True)}


class Body:
    """Segment poses built by turning chains of segments (anatomical rotations, global)."""

    def __init__(self):
        """Start from the neutral posture, every frame the identity."""
        self.position = {k: np.array(v, float) for k, v in STANDING.items()}
        self.rotation = {k: Rotation.identity() for k in STANDING}

    def turn(self, labels, pivot, rotation):
        """Turn segments ``labels`` (frames and origins) by ``rotation`` about ``pivot``."""
        centre = self.position[pivot].copy()
        for label in labels:
            self.position[label] = centre + rotation.apply(self.position[label] - centre)
            self.rotation[label] = rotation * self.rotation[label]

    def twist_sensor(self, label, rotation):
        """Turn one segment's frame only (a sensor slipped on the skin); origins stay."""
        self.rotation[label] = rotation * self.rotation[label]

    def arrays(self):
        """(positions (1, 23, 3), quaternions (1, 23, 4)) in MVN's conventions."""
        quats = []
        for label in mvn_body.SEGMENTS:
            rotation = self.rotation[label]
            side = 'Right' if label.startswith('Right') else 'Left'
            if label.endswith(('ForeArm', 'Hand')):
                rotation = rotation * PALM_IN[side]
            quats.append(rotation.as_quat(scalar_first=True))
        return (np.array([self.position[s] for s in mvn_body.SEGMENTS])[None],
                np.array(quats)[None])

    def angles(self, **kwargs):
        """Canonical joint name to its angle (degrees), through :mod:`mvn_body`."""
        return dict(zip(CANONICAL_JOINTS, mvn_body.canonical_from_segments(
            *self.arrays(), **kwargs)[0]))


def arm(side, *parts):
    return tuple(f'{side}{p}' for p in parts)


def assert_angles(got, expected, atol=1e-6):
    for joint in CANONICAL_JOINTS:
        assert got[joint] == pytest.approx(expected.get(joint, 0.0), abs=atol), joint


def test_neutral_posture_gives_zeros():
    assert_angles(Body().angles(), {})
    body = Body()  # a heading of the whole body changes nothing
    body.turn(tuple(STANDING), 'Pelvis', Rotation.from_euler('z', 130, degrees=True))
    assert_angles(body.angles(), {})


@pytest.mark.parametrize('side, sign', [('Right', 1.0), ('Left', -1.0)])
def test_twisted_upper_arm_sensor_with_a_flexed_elbow(side, sign):
    """Elbow at 90 forward: rotation and pronation from the arm's plane, not the sensor's twist."""
    body = Body()
    body.turn(arm(side, 'Hand', 'ForeArm'), side + 'ForeArm',
              Rotation.from_euler('y', -90, degrees=True))
    body.twist_sensor(side + 'UpperArm', Rotation.from_euler('z', sign * 40, degrees=True))
    s = side.lower()
    assert_angles(body.angles(), {f'{s}_elbow_flexion': 90})
    # Internal rotation of the humerus: the forearm swings toward the trunk.
    body = Body()
    body.turn(arm(side, 'Hand', 'ForeArm'), side + 'ForeArm',
              Rotation.from_euler('y', -90, degrees=True))
    body.turn(arm(side, 'Hand', 'ForeArm', 'UpperArm'), side + 'UpperArm',
              Rotation.from_euler('z', sign * 30, degrees=True))
    assert_angles(body.angles(), {f'{s}_elbow_flexion': 90, f'{s}_shoulder_rotation': 30})


@pytest.mark.parametrize('side, sign', [('Right', 1.0), ('Left', -1.0)])
def test_pronated_and_deviated_wrists(side, sign):
    """Forearm turned about its long axis, hand bent in the forearm's frame: per side, signed."""
    s = side.lower()
    body = Body()
    body.turn(arm(side, 'Hand', 'ForeArm'), side + 'ForeArm',
              Rotation.from_euler('z', sign * 50, degrees=True))
    assert_angles(body.angles(), {f'{s}_forearm_pronation': 50})
    body = Body()
    body.turn(arm(side, 'Hand'), side + 'Hand', Rotation.from_euler('y', 25, degrees=True))
    assert_angles(body.angles(), {f'{s}_wrist_deviation': 25})  # toward the little finger
    body = Body()
    body.turn(arm(side, 'Hand'), side + 'Hand', Rotation.from_euler('x', sign * 40, degrees=True))
    assert_angles(body.angles(), {f'{s}_wrist_flexion': 40})  # toward the palm
    # Pronated, then flexed in the forearm's own frame: the same wrist angle.
    body.turn(arm(side, 'Hand', 'ForeArm'), side + 'ForeArm',
              Rotation.from_euler('z', sign * 60, degrees=True))
    assert_angles(body.angles(), {f'{s}_wrist_flexion': 40, f'{s}_forearm_pronation': 60})


def test_trunk_neck_knee_and_shoulder_flexion():
    body = Body()
    upper = ('T8', 'Neck', 'Head') + arm('Right', 'Shoulder', 'UpperArm', 'ForeArm', 'Hand') + arm(
        'Left', 'Shoulder', 'UpperArm', 'ForeArm', 'Hand')
    body.turn(upper, 'T8', Rotation.from_euler('y', 20, degrees=True))
    body.turn(('Head',), 'Head', Rotation.from_euler('y', 15, degrees=True))
    body.turn(arm('Right', 'LowerLeg', 'Foot', 'Toe'), 'RightLowerLeg',
              Rotation.from_euler('y', 60, degrees=True))  # the shank swings back
    assert_angles(body.angles(), {'trunk_flexion': 20, 'neck_flexion': 15,
                                  'right_knee_flexion': 60}, atol=1e-6)
    body = Body()
    body.turn(arm('Left', 'UpperArm', 'ForeArm', 'Hand'), 'LeftUpperArm',
              Rotation.from_euler('y', -70, degrees=True))
    assert_angles(body.angles(), {'left_shoulder_flexion': 70})


def test_bad_segments_give_nan_rows_and_say_which():
    positions, quats = Body().arrays()
    positions, quats = np.repeat(positions, 4, axis=0), np.repeat(quats, 4, axis=0)
    quats[1, mvn_body.SEGMENT_INDEX['T8']] = 0.0
    quats[2, mvn_body.SEGMENT_INDEX['LeftHand'], 0] = np.nan
    positions[3, mvn_body.SEGMENT_INDEX['RightFoot']] = positions[
        3, mvn_body.SEGMENT_INDEX['RightLowerLeg']]
    quats[0, mvn_body.SEGMENT_INDEX['L5']] = 0.0  # unused by the mapping: no harm
    angles = mvn_body.canonical_from_segments(positions, quats)
    assert np.isfinite(angles[0]).all() and np.isnan(angles[1:]).all()
    assert mvn_body.describe_bad(positions, quats, 1) == 'segment T8 (id 5): zero-norm quaternion'
    assert 'LeftHand (id 15): non-finite quaternion' in mvn_body.describe_bad(positions, quats, 2)
    assert 'RightLowerLeg (id 17): origin coincides' in mvn_body.describe_bad(positions, quats, 3)
    with pytest.raises(JointError, match=r'positions have shape \(4, 22, 3\)'):
        mvn_body.canonical_from_segments(positions[:, :22], quats)
    with pytest.raises(JointError, match=r'quaternions have shape \(4, 23, 3\)'):
        mvn_body.canonical_from_segments(positions, quats[..., :3])
    with pytest.raises(ConfigError, match='shoulder_reference'):
        mvn_body.canonical_from_segments(positions, quats, shoulder_reference='x')
    assert mvn_body.canonical_from_segments(positions[:0], quats[:0]).shape == (0, 22)


def test_a_non_finite_origin_names_its_own_segment():
    """A hand's origin NaN spoils the forearm's long axis: the hand is named, not the forearm."""
    positions, quats = Body().arrays()
    positions, quats = np.repeat(positions, 2, axis=0), np.repeat(quats, 2, axis=0)
    positions[1, mvn_body.SEGMENT_INDEX['RightHand'], 2] = np.inf
    angles = mvn_body.canonical_from_segments(positions, quats)
    assert np.isfinite(angles[0]).all() and np.isnan(angles[1]).all()
    assert mvn_body.describe_bad(positions, quats, 0) == ''
    assert mvn_body.describe_bad(positions, quats, 1) == (
        'segment RightHand (id 11): non-finite position')
